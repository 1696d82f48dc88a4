"""The warp-based renderer: appearance vectors -> photo-real frames (Sections 2 and 4.1).

For output frame ``t`` with appearance vector ``v_t`` and background frame ``b = indices[t]``:

1. ``v_t -> (s_t, t_t)``: shape in the AAM's normalised frame and texture on the reference
   pixels (Eqs. 7–8, :meth:`talkinghead.aam.AAM.reconstruct`; done here for a whole chunk of
   frames with one matrix product, checked against the per-frame method in the tests);
2. un-normalise the shape with the background frame's head pose:
   ``S_t = T_b⁻¹(s_t)`` where ``T_b = aam.pose(L_b)`` maps frame ``b`` to the normalised frame;
3. warp the texture from the mean shape ``s̄`` (where the texture lives) onto ``S_t``: the
   piecewise-affine map of :func:`talkinghead.aam.warp.warp_map_xy`, evaluated only in the
   bounding box of ``S_t``, and bilinear ``cv2.remap`` of the colours and the blend weights;
4. stitch the patch into background frame ``b`` with a :class:`~talkinghead.render.composite.Compositor`.

The blend weights are computed once, in the reference frame, from the AAM's mesh mask
(:meth:`Compositor.alpha`) and are warped with the texture, so the feathered seam follows the
jaw line frame by frame at no extra cost.  Reference pixels just outside the mesh are filled
with their nearest texture pixel before warping so bilinear sampling at the rim never mixes in
black.  Everything is deterministic: the same inputs give the same frames, bit for bit.
"""

from __future__ import annotations

import logging
from typing import Iterator

import cv2
import numpy as np

from talkinghead.aam.model import MAX_SD, clip_to_model_range  # noqa: F401 (MAX_SD re-exported)
from talkinghead.aam.warp import warp_map_xy
from talkinghead.errors import LandmarkError, RenderError
from talkinghead.render.background import Background
from talkinghead.render.composite import Compositor, patch_box
from talkinghead.threads import blas_threads

logger = logging.getLogger(__name__)


def reconstruct_batch(aam, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 7–8 for many frames at once: ``V (T, n_a)`` -> shapes ``(T, N, 2)`` in the normalised
    frame and textures ``(T, P, 3)`` float32 RGB (unclipped), with one matrix product per term.

    Same result as ``aam.reconstruct(v)`` row by row (to float32 precision).
    """
    b_s, b_t = aam.params_from_appearance(np.asarray(V, dtype=np.float64))
    shapes = aam.mean_shape_.reshape(-1) + b_s @ aam.shape_components_.T
    tex = aam.texture_mean_.astype(np.float32) + b_t.astype(np.float32) @ aam.texture_components_.T
    return shapes.reshape(len(V), -1, 2), tex.reshape(len(V), -1, 3)


def nearest_fill_index(mask: np.ndarray) -> np.ndarray:
    """For every pixel of a reference image, the row index (into the texture ``(P, ...)``, pixels
    in row-major mask order) of the nearest pixel inside ``mask`` ``(H, W)`` -> ``(H, W)`` int64.

    Uses ``cv2.distanceTransformWithLabels`` (exact Euclidean, one label per mask pixel).
    """
    m = np.asarray(mask, bool)
    if not m.any():
        raise RenderError("the AAM mask covers no pixel")
    dist_src = (~m).astype(np.uint8)  # zeros (the seeds) on the mask
    _, labels = cv2.distanceTransformWithLabels(dist_src, cv2.DIST_L2, cv2.DIST_MASK_5, labelType=cv2.DIST_LABEL_PIXEL)
    # labels number the zero pixels of dist_src (our mask pixels) in row-major scan order from 1
    seed_label = labels[m]
    lut = np.empty(seed_label.max() + 1, np.int64)
    lut[seed_label] = np.arange(m.sum())
    return lut[labels]


class Renderer:
    """Render appearance trajectories into a background recording of the speaker.

    Parameters
    ----------
    aam : talkinghead.aam.AAM
        A built (or loaded) lower-face AAM.
    background : Background
        Frames + landmarks of the speaker; its landmark scheme must be the AAM's.
    compositor : Compositor or None
        How to stitch (default ``Compositor("feather")``).
    selection : str
        Background frame selection (:data:`talkinghead.render.background.SELECTIONS`).
    chunk : int
        Frames reconstructed per matrix product.
    margin : int
        Pixels added around the face box before warping.
    blas_threads : int or None
        BLAS threads while a chunk is reconstructed (:func:`talkinghead.threads.blas_threads`:
        threadpoolctl when installed, else OpenBLAS's C API); ``None`` leaves BLAS alone.  Default 1: the per-frame work after each
        chunk is single-threaded, and OpenBLAS's idle workers spin on the cores it needs.  On the
        shared 2-core test machine the loop ran at 340–710 fps with 2 BLAS threads (dropping to
        340–490 whenever another process kept a core busy) and at 530–680 fps with one; with
        little other load 2 threads were ~10 % faster (``talkinghead bench render`` prints
        both).  The frames are the same either way.

    Notes
    -----
    Attributes after construction: ``alpha_ref_ (H_ref, W_ref)`` float32 blend weights in the
    reference frame, ``poses_`` (one :class:`~talkinghead.aam.procrustes.Similarity` per
    background frame).
    """

    def __init__(self, aam, background: Background, compositor: Compositor | None = None,
                 selection: str = "auto", chunk: int = 64, margin: int = 2, blas_threads: int | None = 1):
        if not hasattr(aam, "appearance_components_"):
            raise RenderError("the AAM is not built: call AAM.fit()/build() or AAM.load() first")
        if not isinstance(background, Background):
            raise RenderError(f"background must be a talkinghead.render.Background, got {type(background).__name__}")
        scheme = aam.scheme_
        n_lm = background.landmarks.shape[1]
        if background.scheme is not None and background.scheme != scheme.name:
            raise LandmarkError(
                f"background landmarks use scheme {background.scheme!r} but the AAM was built on {scheme.name!r}",
                background.source)
        if n_lm != scheme.n_points:
            raise LandmarkError(
                f"background landmarks have {n_lm} points per frame but the AAM's scheme {scheme.name!r} has "
                f"{scheme.n_points}", background.source)
        self.aam = aam
        self.background = background
        self.compositor = compositor or Compositor()
        self.selection = selection
        self.chunk = int(chunk)
        self.margin = int(margin)
        self.blas_threads = blas_threads
        mask = aam.warp_.mask_
        self.alpha_ref_ = self.compositor.alpha(mask)
        self._fill = nearest_fill_index(mask)
        self._fill_flat = self._fill.ravel()
        # the blend weights as RGBA words (colour bytes 0xFF, alpha byte = weight; see source_image)
        alpha8 = np.clip(self.alpha_ref_ * 255.0 + 0.5, 0, 255).astype(np.uint8)
        self._alpha_words = np.full(alpha8.shape + (4,), 255, np.uint8)
        self._alpha_words[..., 3] = alpha8
        self._alpha_words = self._alpha_words.reshape(-1, 4).view(np.uint32)[:, 0]
        self.pose3d_ = None
        if getattr(aam, "pose_mode_", "2d") == "3d":
            if background.pose3d is None:
                logger.warning("the AAM's shapes are 3D-pose normalised but the background %s has no 3D pose: its "
                               "frames' 2D similarity places the face (no re-rotation)", background.source)
            else:
                self.pose3d_ = background.pose3d
        if self.pose3d_ is not None:  # the normalised frame <- the background frame's frontal shape
            self.poses_ = [aam.pose(self.pose3d_["frontal"][b]) for b in range(background.n_frames)]
        else:
            self.poses_ = [aam.pose(background.landmarks[b]) for b in range(background.n_frames)]

    # ------------------------------------------------------------------ geometry

    def target_shape(self, shape: np.ndarray, b: int) -> np.ndarray:
        """Step 2: a normalised-frame shape ``(N, 2)`` in background frame ``b``'s pixels: ``T_b⁻¹(s)``.

        With a 3D-pose AAM and a background that has its 3D pose, ``T_b⁻¹(s)`` is the shape seen
        frontally; it is put back with the frame's own pose, ``s_b R_b [x, y, z] + t_b``, its depths
        ``z`` those of the frame's own points (:func:`talkinghead.aam.pose3d.repose`)."""
        frontal = self.poses_[b].inverse().apply(shape)
        if self.pose3d_ is None:
            return frontal
        from talkinghead.aam.pose3d import repose

        p = self.pose3d_
        depth = np.asarray(p["depth"][b])[self.aam.model_indices_]
        return repose(frontal, depth, float(p["scale"][b]), p["rotation"][b], p["translation"][b])

    def source_image(self, texture: np.ndarray) -> np.ndarray:
        """Texture ``(P, 3)`` + blend weight as one RGBA uint8 reference image ``(H_ref, W_ref, 4)``
        (colours rounded and clipped, weight × 255); pixels outside the mesh take their nearest
        texture pixel's colour (so bilinear sampling at the rim never mixes in black) and keep
        their own weight (0 outside the mesh).

        Each RGBA pixel is handled as one 32-bit word: the texture pixels (alpha byte 255) are
        gathered into the image by one ``np.take`` of words, then AND-ed with precomputed words
        whose colour bytes are 0xFF and whose alpha byte is the weight.
        """
        tex8 = np.clip(np.asarray(texture, np.float32) + 0.5, 0, 255).astype(np.uint8)   # round, clip
        rgba = cv2.cvtColor(tex8.reshape(-1, 1, 3), cv2.COLOR_RGB2RGBA)                   # (P, 1, 4)
        words = np.take(rgba.view(np.uint32).ravel(), self._fill_flat, mode="clip")
        np.bitwise_and(words, self._alpha_words, out=words)
        return words.view(np.uint8).reshape(self._fill.shape + (4,))

    def warp_patch(self, texture: np.ndarray, target: np.ndarray, frame_hw: tuple[int, int]):
        """Step 3: warp ``texture (P, 3)`` from the mean shape onto ``target (N, 2)`` (frame pixels).

        Returns ``(patch (h, w, 3) uint8, alpha (h, w) float32, origin (x0, y0))`` for the face's
        bounding box.  Colour and blend weight are sampled together by one bilinear ``cv2.remap``
        of the RGBA reference image (:meth:`source_image`) with the two-channel piecewise-affine
        map of :func:`talkinghead.aam.warp.warp_map_xy`.  Outside the target mesh the map points
        at (-1, -1), which the constant border reads as 0, so alpha is exactly 0 there.
        """
        x0, y0, x1, y1 = patch_box(target, frame_hw, self.margin)
        xy, _ = warp_map_xy(self.aam.mean_shape_, target - (x0, y0), self.aam.triangles_, (y1 - y0, x1 - x0),
                            crop=False)  # the patch box is already tight around the mesh
        rgba = cv2.remap(self.source_image(texture), xy, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                         borderValue=0)
        alpha = np.multiply(rgba[..., 3], np.float32(1.0 / 255.0), dtype=np.float32)
        return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), alpha, (x0, y0)

    # ------------------------------------------------------------------ frames

    def render_frame(self, v: np.ndarray, b: int = 0) -> np.ndarray:
        """One output frame ``(H, W, 3)`` uint8 for appearance vector ``v (n_a,)`` on background frame ``b``."""
        shapes, tex = reconstruct_batch(self.aam, np.asarray(v, np.float64)[None])
        return self._compose(shapes[0], tex[0], int(b))

    def _compose(self, shape, texture, b: int) -> np.ndarray:
        frame = self.background.frames[b]
        patch, alpha, origin = self.warp_patch(texture, self.target_shape(shape, b), frame.shape[:2])
        return self.compositor(frame, patch, alpha, origin)

    def indices(self, n_frames: int) -> np.ndarray:
        """Background frame used by each of ``n_frames`` output frames."""
        return self.background.indices(n_frames, self.selection)

    def render(self, V: np.ndarray, progress: bool = False) -> Iterator[np.ndarray]:
        """Yield one RGB uint8 frame ``(H, W, 3)`` per row of ``V (T, n_a)`` (streamed in chunks)."""
        V = self._check_params(V)
        idx = self.indices(len(V))
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(V), desc="render", unit="frame")
        try:
            for start in range(0, len(V), self.chunk):
                with blas_threads(self.blas_threads):
                    shapes, tex = reconstruct_batch(self.aam, V[start:start + self.chunk])
                for k in range(len(shapes)):
                    yield self._compose(shapes[k], tex[k], int(idx[start + k]))
                    if bar is not None:
                        bar.update(1)
        finally:
            if bar is not None:
                bar.close()

    def target_shapes(self, V: np.ndarray) -> np.ndarray:
        """Where the model points land in the output frames: ``(T, N, 2)`` frame pixels."""
        V = self._check_params(V)
        idx = self.indices(len(V))
        shapes, _ = reconstruct_batch(self.aam, V)
        return np.stack([self.target_shape(s, int(b)) for s, b in zip(shapes, idx)])

    def _check_params(self, V) -> np.ndarray:
        V = np.asarray(V, dtype=np.float64)
        n_a = self.aam.n_appearance_
        if V.ndim != 2 or V.shape[1] != n_a:
            raise RenderError(f"appearance parameters must be (T, {n_a}) for this AAM, got {V.shape}")
        if len(V) == 0:
            raise RenderError("no appearance frames to render")
        bad = ~np.isfinite(V).all(axis=1)
        if bad.any():
            raise RenderError(f"appearance parameters of frame {int(np.flatnonzero(bad)[0])} are not finite")
        return clip_to_model_range(V, self.aam)
