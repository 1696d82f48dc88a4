"""Stitching a rendered lower face into a background frame (the last step of Section 2 / 4.1).

The paper only says "we stitch the lower face to a background face"; a hard paste shows a seam
where the synthesised texture meets the background, so three published blends are offered:

* ``"feather"`` — alpha blending with an *eroded, feathered* mask: the binary face region is
  eroded (so the warped texture's ragged, interpolated rim is never used) and blurred, giving an
  alpha that falls smoothly from 1 inside to 0 at the (eroded) border (Burt & Adelson 1983 use the
  same idea per frequency band; one band is enough here because both sides show the same face).
* ``"colour"`` — first match the patch's colour statistics to the background's (Reinhard,
  Ashikhmin, Gooch & Shirley 2001, "Color transfer between images": per-channel mean and standard
  deviation in CIE L*a*b*), measured in the *seam band* (where the feathered alpha is strictly
  between 0 and 1: skin on both sides, never the mouth, whose opening differs between the
  prediction and the background), then feather.  Fixes global lighting differences.
* ``"poisson"`` — gradient-domain blending (Pérez, Gangnet & Blake 2003, "Poisson image
  editing") through ``cv2.seamlessClone``: the patch's gradients, the background's boundary values.

All functions work on a *patch*: the bounding box of the face region, ``(h, w, 3)`` RGB uint8 with
an ``(h, w)`` mask, placed at ``origin = (x0, y0)`` in the frame — so the cost scales with the face,
not with the frame.  Pure functions; :class:`Compositor` holds the parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from talkinghead.errors import RenderError

BLENDS = ("feather", "colour", "poisson", "paste")


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def erode_mask(mask: np.ndarray, radius: int) -> np.ndarray:
    """Morphological erosion of a binary mask ``(h, w)`` by a disk of ``radius`` pixels (uint8 0/1).

    Pixels outside the array count as background, so the result never touches the patch border.
    """
    m = (np.asarray(mask) > 0).astype(np.uint8)
    if radius <= 0:
        return m
    return cv2.erode(m, _disk(radius), borderType=cv2.BORDER_CONSTANT, borderValue=0)


def feather_mask(mask: np.ndarray, erode: float = 2.0, feather: float = 6.0) -> np.ndarray:
    """Alpha ``(h, w)`` float32 in [0, 1] from a binary mask ``(h, w)``: eroded, then feathered.

    With ``d`` the Euclidean distance of each mask pixel to the nearest pixel outside the mask
    (``cv2.distanceTransform``, exact L2; pixels beyond the array count as outside),
    ``alpha = smoothstep((d - erode) / (2 * feather))`` with ``smoothstep(x) = 3x² − 2x³`` on
    [0, 1].  So alpha is exactly 0 within ``erode`` pixels of the border (the warped texture's
    interpolated rim is never shown), exactly 1 deeper than ``erode + 2 * feather``, and rises
    smoothly (C¹) between.  ``feather = 0`` gives the hard eroded mask.
    """
    m = (np.asarray(mask) > 0).astype(np.uint8)
    m = np.pad(m, 1)
    d = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    if feather <= 0:
        return (d > erode).astype(np.float32)
    x = np.clip((d - erode) / (2.0 * feather), 0.0, 1.0)
    return (x * x * (3.0 - 2.0 * x)).astype(np.float32)


def alpha_blend(background: np.ndarray, foreground: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """``alpha * foreground + (1 - alpha) * background`` rounded to uint8 (``cv2.blendLinear``).

    Shapes: images ``(h, w, 3)`` uint8, alpha ``(h, w)`` float in [0, 1].
    """
    a = np.ascontiguousarray(alpha, dtype=np.float32)
    # cv2 takes row-strided views (a frame's region) without a copy; pixels must be contiguous
    return cv2.blendLinear(_pixel_contiguous(foreground), _pixel_contiguous(background), a, 1.0 - a)


def _pixel_contiguous(img: np.ndarray) -> np.ndarray:
    """``img`` itself if each row is contiguous (what cv2 needs), else a contiguous copy."""
    if img.strides[-1] == img.itemsize and img.strides[-2] == img.shape[-1] * img.itemsize:
        return img
    return np.ascontiguousarray(img)


def match_colour(source: np.ndarray, target: np.ndarray, mask: np.ndarray, max_scale: float = 2.0) -> np.ndarray:
    """Reinhard et al. (2001) colour transfer: shift and scale each L*a*b* channel of ``source``
    so that its mean and standard deviation under ``mask`` equal those of ``target`` there.

    ``source``, ``target``: RGB uint8 ``(h, w, 3)``; ``mask`` ``(h, w)`` (nonzero = use).  The
    per-channel scale is clipped to ``[1 / max_scale, max_scale]`` so a small, flat region
    cannot blow up noise.  Returns the corrected ``source`` (uint8, same shape); a mask of fewer
    than 2 pixels returns ``source`` unchanged.
    """
    sel = np.asarray(mask) > 0
    if sel.sum() < 2:
        return source.copy()
    src = cv2.cvtColor(source, cv2.COLOR_RGB2LAB).astype(np.float32)
    tgt = cv2.cvtColor(target, cv2.COLOR_RGB2LAB).astype(np.float32)
    s, t = src[sel], tgt[sel]
    s_mean, s_std = s.mean(axis=0), s.std(axis=0)
    t_mean, t_std = t.mean(axis=0), t.std(axis=0)
    scale = np.where(s_std > 1e-3, t_std / np.maximum(s_std, 1e-3), 1.0)
    scale = np.clip(scale, 1.0 / max_scale, max_scale)
    out = (src - s_mean) * scale + t_mean
    out = np.clip(out + 0.5, 0, 255).astype(np.uint8)
    return cv2.cvtColor(out, cv2.COLOR_LAB2RGB)


def poisson_blend(frame: np.ndarray, patch: np.ndarray, mask: np.ndarray, origin: tuple[int, int]) -> np.ndarray:
    """Pérez et al. (2003) Poisson blending of ``patch`` into ``frame`` at ``origin`` via cv2.seamlessClone.

    ``frame`` ``(H, W, 3)``, ``patch`` ``(h, w, 3)`` RGB uint8, ``mask`` ``(h, w)``; the patch is
    placed with its top-left pixel at ``origin = (x0, y0)``.  The solver needs known boundary
    values, so mask pixels on the outermost row / column of the frame are dropped (a face that
    touches the frame edge is blended up to one pixel from it).  Returns a new frame.
    """
    x0, y0 = int(origin[0]), int(origin[1])
    h, w = mask.shape
    H, W = frame.shape[:2]
    if x0 < 0 or y0 < 0 or x0 + w > W or y0 + h > H:
        raise RenderError(f"poisson blend: patch {w}x{h} at {(x0, y0)} does not fit inside the {W}x{H} frame")
    full = np.zeros((H, W), np.uint8)
    full[y0:y0 + h, x0:x0 + w] = (np.asarray(mask) > 0) * np.uint8(255)
    full[0, :] = full[-1, :] = 0
    full[:, 0] = full[:, -1] = 0
    if not full.any():
        return frame.copy()
    src = np.zeros_like(frame)
    src[y0:y0 + h, x0:x0 + w] = patch
    # seamlessClone takes the mask's bounding rectangle from src and centres it on `center`
    # (top-left = center - size // 2), so this center keeps the patch exactly in place
    bx, by, bw, bh = cv2.boundingRect(full)
    center = (bx + bw // 2, by + bh // 2)
    out = cv2.seamlessClone(
        cv2.cvtColor(src, cv2.COLOR_RGB2BGR), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), full, center, cv2.NORMAL_CLONE
    )
    return cv2.cvtColor(out, cv2.COLOR_BGR2RGB)


def patch_box(points: np.ndarray, frame_hw: tuple[int, int], margin: int = 2) -> tuple[int, int, int, int]:
    """Integer box ``(x0, y0, x1, y1)`` (exclusive end) holding ``points`` ``(N, 2)`` plus ``margin``,
    clipped to a frame of size ``frame_hw = (H, W)``."""
    H, W = frame_hw
    lo = np.floor(points.min(axis=0)).astype(int) - margin
    hi = np.ceil(points.max(axis=0)).astype(int) + margin + 1
    x0, y0 = max(lo[0], 0), max(lo[1], 0)
    x1, y1 = min(hi[0], W), min(hi[1], H)
    if x1 <= x0 or y1 <= y0:
        raise RenderError(f"face region {points.min(axis=0)}..{points.max(axis=0)} lies outside the {W}x{H} frame")
    return int(x0), int(y0), int(x1), int(y1)


def colour_stats_mask(alpha: np.ndarray, min_pixels: int = 50) -> np.ndarray:
    """Where to measure colour statistics for ``"colour"``: the seam band ``0 < alpha < 1``
    ``(h, w)`` bool, or ``alpha > 0.5`` when the band has fewer than ``min_pixels`` pixels."""
    band = (alpha > 0.0) & (alpha < 1.0)
    return band if band.sum() >= min_pixels else alpha > 0.5


@dataclass
class Compositor:
    """Stitch a face patch into a frame with one of :data:`BLENDS`.

    Parameters
    ----------
    blend : "feather" | "colour" | "poisson" | "paste"
        ``paste`` is the hard binary paste, kept for comparison pictures.
    erode, feather : float
        Pixels: see :func:`feather_mask` (for ``poisson`` the mask is only eroded).

    Notes
    -----
    Use :meth:`alpha` to turn a binary face mask into the blend weights once (the renderer does
    it in the AAM's reference frame and warps the weights with the texture), then call the
    compositor per frame.
    """

    blend: str = "feather"
    erode: float = 2.0
    feather: float = 6.0

    def __post_init__(self):
        if self.blend not in BLENDS:
            raise RenderError(f"unknown blend {self.blend!r}; choose one of {', '.join(BLENDS)}")
        if self.erode < 0 or self.feather < 0:
            raise RenderError(f"erode and feather must be >= 0, got {self.erode}, {self.feather}")

    def alpha(self, mask: np.ndarray) -> np.ndarray:
        """Blend weights ``(h, w)`` float32 for a binary face ``mask`` ``(h, w)``."""
        if self.blend == "paste":
            return (np.asarray(mask) > 0).astype(np.float32)
        if self.blend == "poisson":
            return feather_mask(mask, self.erode, 0.0)
        return feather_mask(mask, self.erode, self.feather)

    def __call__(self, frame: np.ndarray, patch: np.ndarray, alpha: np.ndarray, origin: tuple[int, int]) -> np.ndarray:
        """Return a copy of ``frame`` ``(H, W, 3)`` with ``patch`` ``(h, w, 3)`` stitched in at
        ``origin = (x0, y0)`` with weights ``alpha`` ``(h, w)`` in [0, 1] (from :meth:`alpha`)."""
        x0, y0 = int(origin[0]), int(origin[1])
        h, w = alpha.shape
        if patch.shape[:2] != (h, w):
            raise RenderError(f"patch {patch.shape[:2]} and alpha {alpha.shape} differ in size")
        if self.blend == "poisson":
            return poisson_blend(frame, patch, alpha > 0.5, (x0, y0))
        out = frame.copy()
        region = out[y0:y0 + h, x0:x0 + w]
        if x0 < 0 or y0 < 0 or region.shape[:2] != (h, w):
            raise RenderError(
                f"patch {w}x{h} at {(x0, y0)} does not fit inside the frame {frame.shape[1]}x{frame.shape[0]}"
            )
        if self.blend == "paste":
            sel = alpha > 0.5
            region[sel] = patch[sel]
            return out
        if self.blend == "colour":
            patch = match_colour(patch, region, colour_stats_mask(alpha))
        region[...] = alpha_blend(region, patch, alpha)
        return out
