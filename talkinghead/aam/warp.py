"""Piecewise-affine warps between triangulated landmark meshes.

A mesh is a shape ``(N, 2)`` (x, y) plus triangles ``(M, 3)`` of point indices.
Inside triangle ``(a, b, c)`` a pixel ``p`` has barycentric coordinates
``λ = (λ_a, λ_b, λ_c)``, ``p = λ_a v_a + λ_b v_b + λ_c v_c``, ``Σλ = 1``; the
piecewise-affine warp to another shape ``S'`` with the same triangles sends
``p`` to ``λ_a v'_a + λ_b v'_b + λ_c v'_c`` (Cootes & Taylor, "Statistical
models of appearance", Sec. 7; Matthews & Baker 2004, Sec. 2).

Pixel ``(col, row)`` has its centre at ``(x, y) = (col, row)`` — the convention
of ``cv2.remap``.  A pixel belongs to the first triangle that contains its
centre (with a 1e-9 tolerance on λ), so every interior pixel is covered exactly
once.  Pixels outside the mesh are reported by a mask (or index -1), never by
an exception.

Pure functions (used per frame by the renderer, whose destination meshes change
every frame): :func:`triangulate`, :func:`triangle_index_map`,
:func:`barycentric_coords`, :func:`warp_map_xy` / :func:`warp_maps`.  :class:`PiecewiseAffineWarp`
caches everything for one fixed reference mesh (the AAM mean shape), so that a
new shape costs one small matrix product plus one ``cv2.remap``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from talkinghead.errors import AAMError

__all__ = [
    "triangulate",
    "triangle_index_map",
    "raster_index_map",
    "triangle_affines",
    "barycentric_coords",
    "barycentric_weights_matrix",
    "homogeneous_grid",
    "affine_lut",
    "apply_affine_lut",
    "warp_map_xy",
    "warp_maps",
    "PiecewiseAffineWarp",
]

_EPS = 1e-9
_REMAP_COLS = 1024  # cv2.remap needs every map dimension < 32767; P pixels are laid out in rows of this width


def triangulate(points) -> np.ndarray:
    """Delaunay triangulation (scipy Qhull) of ``points (N, 2)`` -> ``(M, 3)`` int64, zero-area triangles dropped."""
    from scipy.spatial import Delaunay  # scipy is a core dependency

    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
        raise AAMError(f"triangulate needs (N >= 3, 2) points, got {pts.shape}")
    tri = Delaunay(pts).simplices.astype(np.int64)
    area = _signed_areas(pts, tri)
    return tri[np.abs(area) > 1e-9]


def _signed_areas(shape: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    a, b, c = shape[triangles[:, 0]], shape[triangles[:, 1]], shape[triangles[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))


def _check_mesh(shape, triangles) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(shape, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    if s.ndim != 2 or s.shape[1] != 2:
        raise AAMError(f"a mesh shape must be (N, 2), got {s.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or (t.size and (t.min() < 0 or t.max() >= len(s))):
        raise AAMError(f"triangles must be (M, 3) indices into {len(s)} points, got {t.shape}")
    return s, t


def _bary_in_triangle(px: np.ndarray, py: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Barycentric coordinates ``(..., 3)`` of points (px, py) in one triangle ``v (3, 2)``."""
    (x0, y0), (x1, y1), (x2, y2) = v
    det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    if abs(det) < 1e-12:
        return np.full(px.shape + (3,), -1.0)
    l1 = ((px - x0) * (y2 - y0) - (x2 - x0) * (py - y0)) / det
    l2 = ((x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)) / det
    return np.stack([1.0 - l1 - l2, l1, l2], axis=-1)


def triangle_index_map(shape, triangles, size) -> np.ndarray:
    """For each pixel of an image of ``size = (H, W)``, the index of the triangle containing
    its centre -> ``(H, W)`` int32, ``-1`` outside the mesh.

    Each triangle is rasterised over its bounding box by the sign of its barycentric
    coordinates; a pixel already claimed by an earlier triangle keeps it.
    """
    s, tri = _check_mesh(shape, triangles)
    h, w = int(size[0]), int(size[1])
    out = np.full((h, w), -1, np.int32)
    for m, idx in enumerate(tri):
        v = s[idx]
        x0, y0 = max(math.ceil(v[:, 0].min() - _EPS), 0), max(math.ceil(v[:, 1].min() - _EPS), 0)
        x1, y1 = min(math.floor(v[:, 0].max() + _EPS), w - 1), min(math.floor(v[:, 1].max() + _EPS), h - 1)
        if x1 < x0 or y1 < y0:
            continue
        yy, xx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
        lam = _bary_in_triangle(xx.astype(np.float64), yy.astype(np.float64), v)
        inside = (lam >= -_EPS).all(axis=-1)
        region = out[y0:y1 + 1, x0:x1 + 1]
        region[inside & (region < 0)] = m
    return out


def raster_index_map(shape, triangles, size, shift: int = 4) -> np.ndarray:
    """Fast version of :func:`triangle_index_map` by ``cv2.fillConvexPoly`` (vertices at
    1/2^shift px) -> ``(H, W)`` int32, -1 outside.

    OpenCV's rasteriser includes the pixels its edge lines touch, so the mask can be up to
    about one pixel larger than the exact one along the mesh border, and a pixel on a shared
    edge goes to the triangle drawn last: triangles are drawn thinnest first
    (:func:`draw_order`), so that pixel goes to the better-shaped one.  Degenerate (zero-area)
    triangles are skipped.
    """
    s, tri = _check_mesh(shape, triangles)
    return _raster(s, tri, int(size[0]), int(size[1]), shift)


def _raster(s: np.ndarray, tri: np.ndarray, h: int, w: int, shift: int = 4, dtype=np.int32) -> np.ndarray:
    """:func:`raster_index_map` on an already checked mesh; ``dtype=np.uint8`` (fewer bytes to
    fill and gather; needs fewer than 255 triangles) marks outside pixels 255 instead of -1."""
    out = np.full((h, w), -1 if dtype == np.int32 else np.iinfo(dtype).max, dtype)
    polys = np.rint(s[tri] * (1 << shift)).astype(np.int32)              # (M, 3, 2) fixed point
    for m in draw_order(s, tri).tolist():
        cv2.fillConvexPoly(out, polys[m], m, lineType=cv2.LINE_8, shift=shift)
    return out


def draw_order(shape: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Indices of the non-degenerate triangles of a mesh, thinnest first -> ``(M',)`` int.

    Thinness is ``|area| / (longest edge)²`` (twice the height over the base, up to a
    constant).  The rasteriser takes the pixels an edge line touches, up to a pixel outside
    the exact triangle, and there the map extrapolates the triangle's affine map.  For a
    sliver — closed lips squeeze the inner-mouth triangles to a line — that affine map blows
    the sliver's width up to the source triangle's, so an extrapolated pixel reads the source
    image pixels away (the dark seam with bright specks along closed lips).  Drawn first, a
    sliver keeps only the pixels no well-shaped neighbour touches.
    """
    area = np.abs(_signed_areas(shape, triangles))
    v = shape[triangles]                                                  # (M, 3, 2)
    edge2 = ((v - np.roll(v, 1, axis=1)) ** 2).sum(axis=-1).max(axis=1)   # (M,) longest edge²
    thin = area / np.maximum(edge2, 1e-300)
    keep = np.flatnonzero(area > 1e-9)
    return keep[np.argsort(thin[keep], kind="stable")]


def triangle_affines(src_shape, dst_shape, triangles) -> np.ndarray:
    """Per triangle the affine map ``A (2, 3)`` taking its ``dst`` vertices to its ``src`` ones
    -> ``(M, 2, 3)``; NaN for triangles degenerate in ``dst``.  ``A [x, y, 1]ᵀ`` is the
    piecewise-affine warp ``dst -> src`` inside that triangle."""
    src, tri = _check_mesh(src_shape, triangles)
    dst, _ = _check_mesh(dst_shape, triangles)
    return _affines(src, dst, tri)


def _affines(src: np.ndarray, dst: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """:func:`triangle_affines` on already checked meshes."""
    d = np.concatenate([dst[tri], np.ones(tri.shape + (1,))], axis=2)     # (M, 3, 3) rows [x y 1]
    ok = np.abs(np.linalg.det(d)) > 1e-9
    a = np.full((len(tri), 2, 3), np.nan)
    if ok.any():
        a[ok] = np.linalg.solve(d[ok], src[tri[ok]]).transpose(0, 2, 1)   # [x y 1] Aᵀ = s
    return a


def barycentric_coords(points, shape, triangles, tri_index) -> np.ndarray:
    """Barycentric coordinates ``(P, 3)`` of ``points (P, 2)`` in their triangles ``tri_index (P,)``
    of the mesh ``(shape (N, 2), triangles (M, 3))``; rows with ``tri_index < 0`` are NaN."""
    s, tri = _check_mesh(shape, triangles)
    p = np.asarray(points, dtype=np.float64)
    ti = np.asarray(tri_index, dtype=np.int64)
    out = np.full((len(p), 3), np.nan)
    ok = ti >= 0
    v = s[tri[ti[ok]]]                          # (P', 3, 2)
    e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    r = p[ok] - v[:, 0]
    det = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    l1 = (r[:, 0] * e2[:, 1] - e2[:, 0] * r[:, 1]) / det
    l2 = (e1[:, 0] * r[:, 1] - r[:, 0] * e1[:, 1]) / det
    out[ok] = np.stack([1.0 - l1 - l2, l1, l2], axis=1)
    return out


def barycentric_weights_matrix(bary, tri_index, triangles, n_points: int) -> np.ndarray:
    """The ``(P, N)`` matrix ``W`` with ``W @ shape = warped pixel positions``: row ``p`` holds
    pixel ``p``'s three barycentric weights in the columns of its triangle's vertices."""
    tri = np.asarray(triangles, dtype=np.int64)
    ti = np.asarray(tri_index, dtype=np.int64)
    w = np.zeros((len(ti), n_points), np.float64)
    rows = np.repeat(np.arange(len(ti)), 3)
    np.add.at(w, (rows, tri[ti].ravel()), np.asarray(bary, dtype=np.float64).ravel())
    return w


def _mesh_box(dst: np.ndarray, h: int, w: int) -> tuple[int, int, int, int] | None:
    """Inclusive pixel box ``(x0, y0, x1, y1)`` around the mesh ``dst (N, 2)`` plus one pixel,
    clipped to an ``(h, w)`` image; ``None`` when it misses the image."""
    x0, y0 = (max(int(np.floor(v)) - 1, 0) for v in dst.min(axis=0))
    x1, y1 = min(int(np.ceil(dst[:, 0].max())) + 1, w - 1), min(int(np.ceil(dst[:, 1].max())) + 1, h - 1)
    return None if x1 < x0 or y1 < y0 else (x0, y0, x1, y1)


_GRID = np.zeros((0, 0, 6), np.float32)


def homogeneous_grid(h: int, w: int) -> np.ndarray:
    """The pixel centres of an ``(h, w)`` image in homogeneous form, twice:
    ``(h, w, 6)`` float32 with ``[x, y, 1, x, y, 1]`` at pixel ``(row y, col x)``.

    A read-only view of one module-level array that grows to the largest size asked for, so
    the per-frame warps of a video do not rebuild it.
    """
    global _GRID
    if _GRID.shape[0] < h or _GRID.shape[1] < w:
        hh, ww = max(h, _GRID.shape[0]), max(w, _GRID.shape[1])
        g = np.empty((hh, ww, 6), np.float32)
        g[..., 0] = np.arange(ww, dtype=np.float32)
        g[..., 1] = np.arange(hh, dtype=np.float32)[:, None]
        g[..., 2] = 1.0
        g[..., 3:] = g[..., :3]
        g.flags.writeable = False
        _GRID = g
    return _GRID[:h, :w]


def affine_lut(affines, n_rows: int | None = None) -> np.ndarray:
    """Per-triangle affine maps ``(M, 2, 3)`` as a lookup table ``(n_rows, 6)`` float32 (default
    ``n_rows = M + 1``): row ``m < M`` = ``[a00 a01 a02 a10 a11 a12]`` of triangle ``m``; rows
    ``M ..`` are "outside the mesh", ``[0 0 -1 0 0 -1]``, sending every pixel to ``(-1, -1)``, which
    ``cv2.remap`` with a constant border reads as the border value.  Index ``-1`` (and, with
    ``n_rows = 256``, the uint8 index 255) wraps to the last, outside row.  NaN maps (degenerate
    triangles) also become outside rows."""
    a = np.asarray(affines, dtype=np.float64).reshape(-1, 6)
    n_rows = len(a) + 1 if n_rows is None else int(n_rows)
    if n_rows <= len(a):
        raise AAMError(f"a lookup table for {len(a)} triangles needs more than {len(a)} rows, got {n_rows}")
    lut = np.empty((n_rows, 6), np.float32)
    lut[:] = (0.0, 0.0, -1.0, 0.0, 0.0, -1.0)
    ok = np.isfinite(a).all(axis=1)
    lut[: len(a)][ok] = a[ok]
    return lut


def apply_affine_lut(tri_index, lut) -> np.ndarray:
    """Evaluate the piecewise-affine map at every pixel centre: ``tri_index (h, w)`` int (-1
    outside; or uint8, 255 outside, with a 256-row table) and ``lut (n_rows, 6)``
    (:func:`affine_lut`) -> ``(h, w, 2)`` float32 positions
    ``A_m [x, y, 1]ᵀ`` with ``m = tri_index[y, x]`` — a ``cv2.remap`` map (``(-1, -1)`` outside).

    Dense over the box: one gather of the 6 coefficients per pixel (``np.take``, where index
    -1 wraps to the outside row), one element-wise product with :func:`homogeneous_grid`, and
    one ``cv2.transform`` summing each triple — no per-pixel Python and no masked scatter.
    """
    t = np.asarray(tri_index)
    h, w = t.shape
    c = np.take(lut, t, axis=0, mode="wrap")                  # (h, w, 6)
    np.multiply(c, homogeneous_grid(h, w), out=c)             # [a00 x, a01 y, a02, a10 x, a11 y, a12]
    xy = cv2.transform(c.reshape(h, 2 * w, 3), np.ones((1, 3), np.float32))   # sum of each triple
    return xy.reshape(h, w, 2)


def warp_map_xy(src_shape, dst_shape, triangles, size, exact: bool = False,
                crop: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """A two-channel ``cv2.remap`` map that pulls a ``src_shape`` image into ``dst_shape``.

    For each pixel of a destination image of ``size = (H, W)`` inside the destination mesh,
    its position in the source image under the piecewise-affine map ``dst -> src``
    (Cootes & Taylor, Sec. 7: inside each triangle the affine map fixed by its three vertex
    pairs, :func:`triangle_affines`).  Returns ``(xy (H, W, 2) float32, mask (H, W) bool)``;
    ``xy = (-1, -1)`` outside the mesh, so ``cv2.remap(src_img, xy, None, cv2.INTER_LINEAR,
    borderMode=cv2.BORDER_CONSTANT)`` gives the warped image with the border value outside.

    With ``crop`` (default) the work is limited to the mesh's bounding box (plus one pixel)
    and pasted into the ``(H, W)`` result; ``crop=False`` evaluates the whole ``(H, W)`` image
    directly — faster when ``size`` is already a tight box around the mesh (the renderer's face
    patch), since nothing is allocated twice or copied.  By default the mesh is rasterised with
    :func:`raster_index_map` (``cv2.fillConvexPoly``; the mask may exceed the exact one by about
    a pixel along the border, where the map extrapolates the border triangle's affine map);
    ``exact=True`` uses :func:`triangle_index_map` (pixel centres inside the mesh only; slower).
    The maps are evaluated by :func:`apply_affine_lut` in the box's own coordinates.
    """
    src, tri = _check_mesh(src_shape, triangles)
    dst, _ = _check_mesh(dst_shape, triangles)
    if src.shape != dst.shape:
        raise AAMError(f"source and destination shapes differ: {src.shape} vs {dst.shape}")
    h, w = int(size[0]), int(size[1])
    box = _mesh_box(dst, h, w) if crop else (0, 0, w - 1, h - 1)
    if box is None:
        return np.full((h, w, 2), -1.0, np.float32), np.zeros((h, w), bool)
    x0, y0, x1, y1 = box
    local = dst - (x0, y0)
    bh, bw = y1 - y0 + 1, x1 - x0 + 1
    if exact:
        tmap = triangle_index_map(local, tri, (bh, bw))
        lut, outside = affine_lut(_affines(src, local, tri)), -1
    elif len(tri) < 255:   # uint8 triangle indices: fewer bytes to fill and to gather
        tmap = _raster(local, tri, bh, bw, dtype=np.uint8)
        lut, outside = affine_lut(_affines(src, local, tri), 256), 255
    else:
        tmap = _raster(local, tri, bh, bw)
        lut, outside = affine_lut(_affines(src, local, tri)), -1
    xy_box = apply_affine_lut(tmap, lut)
    if (bh, bw) == (h, w):
        return xy_box, tmap != outside
    xy = np.full((h, w, 2), -1.0, np.float32)
    mask = np.zeros((h, w), bool)
    xy[y0:y1 + 1, x0:x1 + 1] = xy_box
    mask[y0:y1 + 1, x0:x1 + 1] = tmap != outside
    return xy, mask


def warp_maps(src_shape, dst_shape, triangles, size, exact: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`warp_map_xy` as separate ``cv2.remap`` maps: ``(map_x, map_y)`` float32 ``(H, W)``
    (``-1`` outside the mesh) and ``mask (H, W)`` bool; ``cv2.remap(src_img, map_x, map_y, ...)``
    gives the warped image, valid where ``mask``."""
    xy, mask = warp_map_xy(src_shape, dst_shape, triangles, size, exact)
    return np.ascontiguousarray(xy[..., 0]), np.ascontiguousarray(xy[..., 1]), mask


class PiecewiseAffineWarp:
    """A piecewise-affine warp from a fixed reference mesh, with everything cached.

    ``reference_shape (N, 2)`` and ``triangles (M, 3)`` define the mesh in a
    reference image of ``size = (H, W)`` (default: just large enough for the
    shape).  At construction, for every reference pixel inside the mesh its
    triangle and barycentric weights are computed once and folded into
    ``weights_ (P, N)``.  For a new shape ``S (N, 2)`` (e.g. landmarks in a video
    frame), ``weights_ @ S`` gives where each reference pixel lies in that frame,
    and one ``cv2.remap`` (bilinear) samples it.

    Attributes: ``mask_ (H, W)`` bool, ``pixels_ (P, 2)`` (x, y) of the masked pixels
    in row-major order (the texture order), ``tri_index_ (P,)``, ``bary_ (P, 3)``,
    ``weights_ (P, N)`` float32, ``n_pixels``.
    """

    def __init__(self, reference_shape, triangles, size=None):
        ref, tri = _check_mesh(reference_shape, triangles)
        if size is None:
            size = (int(math.ceil(ref[:, 1].max())) + 1, int(math.ceil(ref[:, 0].max())) + 1)
        self.reference_shape = ref
        self.triangles = tri
        self.size = (int(size[0]), int(size[1]))
        tmap = triangle_index_map(ref, tri, self.size)
        self.mask_ = tmap >= 0
        ys, xs = np.nonzero(self.mask_)
        if len(ys) == 0:
            raise AAMError("the reference mesh covers no pixel of its image")
        self.pixels_ = np.stack([xs, ys], axis=1).astype(np.float64)
        self.tri_index_ = tmap[ys, xs].astype(np.int64)
        self.bary_ = barycentric_coords(self.pixels_, ref, tri, self.tri_index_)
        self.weights_ = barycentric_weights_matrix(self.bary_, self.tri_index_, tri, len(ref)).astype(np.float32)
        self.n_pixels = len(ys)
        rows = -(-self.n_pixels // _REMAP_COLS)
        self._remap_shape = (rows, _REMAP_COLS) if self.n_pixels > _REMAP_COLS else (1, self.n_pixels)
        n_pad = self._remap_shape[0] * self._remap_shape[1]
        # cached layouts, padded to the remap grid with zero rows (padded pixels sample (0, 0)):
        from scipy.sparse import csr_matrix  # 3 non-zeros per row: the single-frame product is sparse

        w_pad = np.zeros((n_pad, len(ref)), np.float32)
        w_pad[: self.n_pixels] = self.weights_
        self._weights_csr = csr_matrix(w_pad)                  # (P_pad, N), one frame
        self._weights_t = np.ascontiguousarray(w_pad.T)        # (N, P_pad), batches

    def source_coords(self, shape) -> np.ndarray:
        """Positions ``(P, 2)`` float32 of the reference pixels in an image whose landmarks are
        ``shape (N, 2)``: ``weights_ @ shape``."""
        return self._coords_padded(shape)[: self.n_pixels]

    def _coords_padded(self, shape) -> np.ndarray:
        s = np.asarray(shape, dtype=np.float32)
        if s.shape != self.reference_shape.shape:
            raise AAMError(f"shape must be {self.reference_shape.shape}, got {s.shape}")
        return np.asarray(self._weights_csr @ s, dtype=np.float32)   # sparse: 3 non-zeros per row

    def _remap(self, image, xy_padded) -> np.ndarray:
        """Bilinear sample ``image`` at the padded positions ``(P_pad, 2)`` -> ``(P, C)``.

        The positions are laid out as a ``(rows, 1024, 2)`` two-channel map (``cv2.remap``
        limits each map dimension to < 32767)."""
        # remap quantises positions to 1/32 px either way; converting the float map to
        # fixed point first (convertMaps) gives the same result faster
        m1, m2 = cv2.convertMaps(xy_padded.reshape(self._remap_shape + (2,)), None, cv2.CV_16SC2)
        out = cv2.remap(image, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        c = 1 if out.ndim == 2 else out.shape[2]
        return out.reshape(-1, c)[: self.n_pixels]

    def sample_batch(self, images, shapes, out=None) -> np.ndarray:
        """:meth:`sample` for ``B`` RGB images and ``shapes (B, N, 2)`` -> ``(B, P, 3)`` uint8.

        The pixel positions of all B frames come from one dense matrix product
        ``[x_1; y_1; ...; x_B; y_B] (2B, N) @ weights_ᵀ (N, P)``, whose rows are
        contiguous ``cv2.remap`` maps — faster than B separate products.  ``out``: an
        optional reusable uint8 buffer ``(>= B, rows·1024, 3)`` (see :meth:`batch_buffer`);
        the result is then a view of it."""
        s = np.asarray(shapes, dtype=np.float32)
        b = len(s)
        if s.ndim != 3 or s.shape[1:] != self.reference_shape.shape or b != len(images):
            raise AAMError(f"shapes must be ({len(images)}, {len(self.reference_shape)}, 2), got {s.shape}")
        if out is None:
            out = self.batch_buffer(b)
        coords = s.transpose(0, 2, 1).reshape(2 * b, -1) @ self._weights_t    # (2B, P_pad)
        for i, img in enumerate(images):
            img = np.asarray(img)
            if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
                raise AAMError(f"sample_batch needs RGB uint8 images, got {img.dtype} {img.shape}")
            m1, m2 = cv2.convertMaps(coords[2 * i].reshape(self._remap_shape),
                                     coords[2 * i + 1].reshape(self._remap_shape), cv2.CV_16SC2)
            cv2.remap(img, m1, m2, cv2.INTER_LINEAR, dst=out[i].reshape(self._remap_shape + (3,)),
                      borderMode=cv2.BORDER_REPLICATE)
        return out[:b, : self.n_pixels]

    def batch_buffer(self, b: int) -> np.ndarray:
        """A uint8 buffer ``(b, rows·1024, 3)`` for :meth:`sample_batch` ``out=``."""
        return np.empty((b, self._remap_shape[0] * self._remap_shape[1], 3), np.uint8)

    def sample(self, image, shape) -> np.ndarray:
        """The shape-free texture: ``image (H, W, C)`` sampled at the reference pixels mapped into
        the mesh ``shape`` -> ``(P, C)`` (same dtype as the image; bilinear, border replicated)."""
        img = np.asarray(image)
        if img.ndim not in (2, 3):
            raise AAMError(f"image must be (H, W) or (H, W, C), got {img.shape}")
        return self._remap(img, self._coords_padded(shape))

    def to_image(self, texture, background=0) -> np.ndarray:
        """Scatter a texture ``(P, C)`` (or ``(P,)``) into the reference image ``(H, W, C)``; outside the mask = ``background``."""
        tex = np.asarray(texture)
        if tex.shape[0] != self.n_pixels:
            raise AAMError(f"texture has {tex.shape[0]} pixels, the mesh has {self.n_pixels}")
        out = np.full(self.size + tex.shape[1:], background, dtype=tex.dtype)
        out[self.mask_] = tex
        return out

    def warp(self, image, shape) -> tuple[np.ndarray, np.ndarray]:
        """Warp the region of ``image`` inside ``shape`` onto the reference mesh ->
        ``(reference image (H, W, C), mask (H, W))`` (zeros outside the mask)."""
        tex = self.sample(image, shape)
        img = self.to_image(tex if np.asarray(image).ndim == 3 else tex[:, 0])
        return img, self.mask_.copy()

    def maps(self, shape) -> tuple[np.ndarray, np.ndarray]:
        """Full-size ``cv2.remap`` maps ``(H, W)`` float32 for :meth:`warp` (``-1`` outside the mask)."""
        c = self.source_coords(shape)
        mx = np.full(self.size, -1.0, np.float32)
        my = np.full(self.size, -1.0, np.float32)
        mx[self.mask_], my[self.mask_] = c[:, 0], c[:, 1]
        return mx, my
