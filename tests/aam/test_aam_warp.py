import cv2
import numpy as np
import pytest

from talkinghead.aam import (
    IBUG68,
    PiecewiseAffineWarp,
    Similarity,
    barycentric_coords,
    raster_index_map,
    triangle_affines,
    triangle_index_map,
    triangulate,
    warp_maps,
)
from talkinghead.aam.warp import affine_lut, apply_affine_lut, warp_map_xy
from talkinghead.errors import AAMError

SQUARE = np.array([[2.0, 2.0], [20.0, 2.0], [20.0, 15.0], [2.0, 15.0]])
SQUARE_TRI = np.array([[0, 1, 2], [0, 2, 3]])


def test_triangle_index_map_covers_exactly_the_mesh():
    tmap = triangle_index_map(SQUARE, SQUARE_TRI, (20, 25))
    inside = np.zeros((20, 25), bool)
    inside[2:16, 2:21] = True
    np.testing.assert_array_equal(tmap >= 0, inside)
    assert set(np.unique(tmap[inside])) == {0, 1}
    # a mesh partly outside the image: no exception, just clipped
    t2 = triangle_index_map(SQUARE - 10, SQUARE_TRI, (20, 25))
    assert (t2 >= 0).sum() == 6 * 11


def test_barycentric_coords_reproduce_points(rng, grid_bbaf2n):
    _, lm = grid_bbaf2n
    shape = lm[0, IBUG68.lower_face]
    tri = triangulate(shape)
    tmap = triangle_index_map(shape, tri, (288, 360))
    ys, xs = np.nonzero(tmap >= 0)
    pts = np.stack([xs, ys], 1).astype(float)
    lam = barycentric_coords(pts, shape, tri, tmap[ys, xs])
    np.testing.assert_allclose(lam.sum(1), 1.0, atol=1e-12)
    assert lam.min() >= -1e-9
    np.testing.assert_allclose((lam[:, :, None] * shape[tri[tmap[ys, xs]]]).sum(1), pts, atol=1e-9)
    assert np.isnan(barycentric_coords(pts[:2], shape, tri, [-1, -1])).all()


@pytest.fixture(scope="module")
def frame_mesh(grid_bbaf2n):
    frames, lm = grid_bbaf2n
    shape = lm[40, IBUG68.lower_face]
    return frames[40], shape, triangulate(shape)


def test_identity_warp_is_exact(frame_mesh):
    img, shape, tri = frame_mesh
    w = PiecewiseAffineWarp(shape, tri, img.shape[:2])
    out, mask = w.warp(img, shape)
    np.testing.assert_array_equal(out[mask], img[mask])
    assert (out[~mask] == 0).all()
    np.testing.assert_allclose(w.source_coords(shape), w.pixels_, atol=1e-3)


def test_global_affine_warp_equals_cv2_warpaffine(frame_mesh):
    img, shape, tri = frame_mesh
    ref = (shape - shape.min(0)) * 1.3 + 5  # a reference mesh in its own frame
    w = PiecewiseAffineWarp(ref, tri)
    a = Similarity(1 / 1.3, 0.15, (0.0, 0.0))
    a = Similarity(a.scale, a.angle, tuple(shape.mean(0) - a.apply(ref.mean(0))))  # ref -> frame
    out, mask = w.warp(img, a.apply(ref))
    expect = cv2.warpAffine(img, a.matrix, (w.size[1], w.size[0]), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    diff = np.abs(out[mask].astype(int) - expect[mask].astype(int))
    assert diff.max() <= 2 and diff.mean() < 0.3  # both quantise positions to 1/32 px


def test_warp_then_inverse_warp_round_trip(frame_mesh):
    img, shape, tri = frame_mesh
    ref = (shape - shape.min(0)) * 1.5 + 3  # upsampled reference: little is lost going there
    w = PiecewiseAffineWarp(ref, tri)
    tex_img, _ = w.warp(img, shape)
    mx, my, mask = warp_maps(ref, shape, tri, img.shape[:2])
    back = cv2.remap(tex_img, mx, my, cv2.INTER_LINEAR)
    core = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    err = np.abs(back[core].astype(float) - img[core].astype(float))
    assert core.sum() > 4000
    assert err.mean() < 2.0 and np.percentile(err, 99) < 12
    # the maps of the cached warp agree with the pure function
    fx, fy = w.maps(shape)
    gx, gy, gmask = warp_maps(shape, ref, tri, w.size)
    both = w.mask_ & gmask
    assert both.sum() > 0.97 * w.mask_.sum()
    np.testing.assert_allclose(fx[both], gx[both], atol=1e-3)
    np.testing.assert_allclose(fy[both], gy[both], atol=1e-3)


def test_pixels_outside_the_mesh_are_masked_not_errors(frame_mesh):
    img, shape, tri = frame_mesh
    mx, my, mask = warp_maps(shape, shape + 500, tri, img.shape[:2])  # destination off the image
    assert not mask.any() and (mx == -1).all()
    with pytest.raises(AAMError, match="shape must be"):
        PiecewiseAffineWarp(shape, tri).sample(img, shape[:10])


def test_sample_batch_equals_per_frame_sample(grid_bbaf2n):
    frames, lm = grid_bbaf2n
    low = IBUG68.lower_face
    w = PiecewiseAffineWarp(lm[0, low] * 1.0, triangulate(lm[0, low]), (288, 360))
    batch = w.sample_batch(frames[10:15], lm[10:15, low])
    assert batch.shape == (5, w.n_pixels, 3)
    for i in range(5):
        single = w.sample(frames[10 + i], lm[10 + i, low])
        assert np.abs(batch[i].astype(int) - single.astype(int)).max() <= 1  # float32 sums in another order
    with pytest.raises(AAMError, match="shapes must be"):
        w.sample_batch(frames[:2], lm[:3, low])


def test_fast_raster_warp_maps_agree_with_exact(frame_mesh):
    img, shape, tri = frame_mesh
    exact = triangle_index_map(shape, tri, img.shape[:2]) >= 0
    fast = raster_index_map(shape, tri, img.shape[:2]) >= 0
    assert (fast | exact).sum() == fast.sum()  # the raster covers every exact pixel ...
    grown = cv2.dilate(exact.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert not (fast & ~grown).any()  # ... and at most one pixel more
    # affine maps send dst vertices to src vertices
    src = Similarity(1.4, 0.2, (30.0, -10.0)).apply(shape)
    a = triangle_affines(src, shape, tri)
    v = np.concatenate([shape[tri], np.ones(tri.shape + (1,))], axis=2)
    np.testing.assert_allclose(np.einsum("mij,mkj->mki", a, v), src[tri], atol=1e-9)
    # a similarity-related pair (no folds): fast and exact maps agree wherever both are defined
    fx, fy, fm = warp_maps(src, shape, tri, img.shape[:2])
    ex, ey, em = warp_maps(src, shape, tri, img.shape[:2], exact=True)
    np.testing.assert_array_equal(em, exact)
    assert (fm & em).sum() == em.sum()
    np.testing.assert_allclose(fx[em], ex[em], atol=2e-3)
    np.testing.assert_allclose(fy[em], ey[em], atol=2e-3)
    # ... and equal the global similarity itself
    inv = Similarity(1.4, 0.2, (30.0, -10.0))
    ys, xs = np.nonzero(em)
    np.testing.assert_allclose(np.stack([ex[em], ey[em]], 1), inv.apply(np.stack([xs, ys], 1)), atol=2e-3)


def test_dense_warp_map_equals_barycentric_interpolation(rng, frame_mesh):
    """warp_map_xy (per-triangle affine LUT evaluated densely) == sum_k lambda_k src_k at every exact pixel."""
    img, shape, tri = frame_mesh
    src = shape + rng.normal(0.0, 1.5, shape.shape)   # a non-affine deformation of the mesh
    xy, mask = warp_map_xy(src, shape, tri, img.shape[:2], exact=True)
    ys, xs = np.nonzero(mask)
    ti = triangle_index_map(shape, tri, img.shape[:2])[ys, xs]
    lam = barycentric_coords(np.stack([xs, ys], 1).astype(float), shape, tri, ti)
    expected = np.einsum("pk,pkd->pd", lam, src[tri[ti]])
    np.testing.assert_allclose(xy[ys, xs], expected, atol=2e-3)
    assert (xy[~mask] == -1).all()
    # warp_maps is the same map split into two channels
    mx, my, m2 = warp_maps(src, shape, tri, img.shape[:2], exact=True)
    np.testing.assert_array_equal(m2, mask)
    np.testing.assert_array_equal(np.stack([mx, my], -1), xy)
    # crop=False (evaluate the whole image, no bounding box) gives the same map
    xy_full, mask_full = warp_map_xy(src, shape, tri, img.shape[:2], exact=True, crop=False)
    np.testing.assert_array_equal(mask_full, mask)
    np.testing.assert_allclose(xy_full, xy, atol=1e-3)
    # outside pixels point at (-1, -1): a constant-border remap reads exactly the border value there
    out = cv2.remap(np.full(img.shape[:2], 7.0, np.float32), xy, None, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    assert (out[~mask] == 0).all() and (out[mask] > 0).any()


def test_affine_lut_outside_row_and_degenerate_triangles():
    a = np.array([[[1.0, 0.0, 5.0], [0.0, 1.0, -2.0]], [[np.nan] * 3] * 2])
    lut = affine_lut(a)
    assert lut.shape == (3, 6) and lut.dtype == np.float32
    np.testing.assert_array_equal(lut[1], [0, 0, -1, 0, 0, -1])   # NaN map -> outside
    tmap = np.array([[0, -1], [1, 0]])
    xy = apply_affine_lut(tmap, lut)
    np.testing.assert_array_equal(xy[0, 0], [5.0, -2.0])          # pixel (x=0, y=0) -> (5, -2)
    np.testing.assert_array_equal(xy[1, 1], [6.0, -1.0])          # pixel (x=1, y=1) -> (6, -1)
    np.testing.assert_array_equal(xy[0, 1], [-1.0, -1.0])
    np.testing.assert_array_equal(xy[1, 0], [-1.0, -1.0])


def test_uint8_and_int32_triangle_indices_give_the_same_map(frame_mesh):
    """The default (raster, < 255 triangles: uint8 indices + 256-row table) equals the int32 path."""
    img, shape, tri = frame_mesh
    src = Similarity(1.2, -0.1, (5.0, 3.0)).apply(shape)
    xy, mask = warp_map_xy(src, shape, tri, img.shape[:2])
    t32 = raster_index_map(shape, tri, img.shape[:2])
    np.testing.assert_array_equal(mask, t32 >= 0)
    ref = apply_affine_lut(t32, affine_lut(triangle_affines(src, shape, tri)))
    np.testing.assert_allclose(xy, ref, atol=2e-3)  # float32: box vs image pixel coordinates
    with pytest.raises(AAMError, match="more than"):
        affine_lut(triangle_affines(src, shape, tri), len(tri))


def test_closing_mouth_slivers_never_read_far_outside_the_source():
    """Closed lips squeeze the inner-mouth triangles to slivers; a pixel the rasteriser gives
    to a sliver is extrapolated by its (huge) affine map.  Drawn thinnest first, slivers lose
    those pixels to their well-shaped neighbours (aam.warp.draw_order)."""
    from talkinghead.aam.warp import draw_order, warp_map_xy

    src = np.array([[0, 0], [40, 0], [40, 20], [0, 20], [10, 10], [20, 4], [30, 10], [20, 16]], float)
    tri = np.array([[0, 1, 5], [0, 5, 4], [1, 6, 5], [1, 2, 6], [2, 7, 6], [2, 3, 7], [3, 4, 7], [0, 4, 3],
                    [4, 5, 7], [5, 6, 7]])
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(60):
        dst = src.copy()
        y = 10 + rng.uniform(-0.5, 0.5)
        dst[[4, 6], 1] = y
        dst[5, 1], dst[7, 1] = y - 0.01, y + 0.01          # the opening closed to 0.02 px
        xy, mask = warp_map_xy(src, dst + 4 + rng.uniform(0, 1, 2), tri, (32, 52))
        pts = xy[mask]
        worst = max(worst, float(-pts.min()), float((pts - [40, 20]).max()))
        order = draw_order(dst, tri)
        assert set(order[:2].tolist()) == {8, 9}            # the two slivers come first
    assert worst < 1.0    # at most the rasteriser's one-pixel rim (index order: > 300 px here)
