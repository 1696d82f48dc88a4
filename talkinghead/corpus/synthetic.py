"""The built-in synthetic speaker: a real photograph made to speak.

The face is a public-domain NASA portrait of Eileen Collins (shipped in
``talkinghead/data/speaker/``, provenance in its README) with 68 iBUG
landmarks.  For each utterance:

1. phone timings (Festival slt, or the shipped slt alignments when Festival is
   absent) drive the articulation model (:mod:`talkinghead.corpus.articulation`):
   Cohen–Massaro coarticulation of per-phone visual targets, per-utterance
   speaking style and AR(1) noise -> jaw / lip parameters -> mouth and jaw
   landmarks; blinks move the eyelids;
2. :class:`SpeakerRenderer` moves the face to those landmarks by a
   piecewise-affine warp (:func:`talkinghead.aam.warp.warp_maps`) of a mesh made
   of the landmarks plus a ring of fixed anchor points, paints the mouth
   interior where the lips part (the photograph's own upper teeth, which stay
   fixed to the skull, lower teeth that drop with the jaw, tongue, dark cavity
   shaded towards the lips), and finally applies a small head motion
   (similarity about the nose) that fades out towards the frame border so the
   background stays still;
3. the ground truth — the exact landmarks used, the articulatory parameters,
   the head-motion matrices — is returned with the frames.

All randomness comes from a seed: utterance ``i`` of a corpus made with seed
``s`` uses ``np.random.default_rng([s, i])``, so an utterance does not depend on
how many others are generated or on the number of worker processes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from talkinghead.corpus import articulation as art
from talkinghead.corpus import coarticulation as coart
from talkinghead.errors import CorpusError

log = logging.getLogger(__name__)

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
FACE_IMAGE = DATA_DIR / "speaker" / "face.png"
FACE_PTS = DATA_DIR / "speaker" / "face.pts"


# ----------------------------------------------------------------------------- the face

@dataclass(frozen=True)
class SpeakerFace:
    """A still photograph ``image (H, W, 3)`` RGB uint8 with its landmarks ``(68, 2)``."""

    image: np.ndarray
    landmarks: np.ndarray
    source: str = ""

    @classmethod
    def builtin(cls) -> "SpeakerFace":
        """The shipped face (Eileen Collins, NASA, public domain; see data/speaker/README.md)."""
        return cls.from_files(FACE_IMAGE, FACE_PTS)

    @classmethod
    def from_files(cls, image_path, pts_path) -> "SpeakerFace":
        """Load a face from an image file and a 68-point ``.pts`` file."""
        from talkinghead.aam.landmarks import read_pts, validate_landmarks
        from talkinghead.video import read_image

        img = read_image(image_path)
        pts = read_pts(pts_path)
        validate_landmarks(pts, n_points=68, image_size=img.shape[:2], path=pts_path)
        return cls(img, pts, str(image_path))

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return self.image.shape[1], self.image.shape[0]


# ----------------------------------------------------------------------------- renderer

def smooth_closed_curve(points: np.ndarray, per_segment: int = 4) -> np.ndarray:
    """Uniform Catmull-Rom spline through a closed polygon ``(n, 2)`` -> ``(n · per_segment, 2)``
    (Catmull & Rom 1974): passes through every vertex, C1-continuous, so the painted mouth
    opening is round rather than an octagon."""
    p = np.asarray(points, dtype=np.float64)
    p0, p1, p2, p3 = np.roll(p, 1, 0), p, np.roll(p, -1, 0), np.roll(p, -2, 0)
    u = (np.arange(per_segment) / per_segment)[None, :, None]
    u2, u3 = u * u, u * u * u
    c = 0.5 * ((2 * p1)[:, None] + (-p0 + p2)[:, None] * u + (2 * p0 - 5 * p1 + 4 * p2 - p3)[:, None] * u2
               + (-p0 + 3 * p1 - 3 * p2 + p3)[:, None] * u3)
    return c.reshape(-1, 2)


_UNDER_JAW = np.arange(3, 14)


def _anchor_ring(pts: np.ndarray, size_hw: tuple[int, int], factor: float, n: int,
                 bottom_factor: float | None = None) -> np.ndarray:
    """``n`` points on an ellipse around the face: centre = mean of the landmarks, semi-axes
    = ``factor`` times the landmark extent (``bottom_factor`` below the centre, leaving the
    jaw room to drop), clipped to the image -> ``(n, 2)``."""
    c = pts.mean(axis=0)
    half = 0.5 * (pts.max(axis=0) - pts.min(axis=0))
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    fy = np.where(np.sin(ang) > 0, bottom_factor or factor, factor)
    ring = c + half * np.stack([factor * np.cos(ang), fy * np.sin(ang)], 1)
    h, w = size_hw
    return np.clip(ring, [1, 1], [w - 2, h - 2])


class SpeakerRenderer:
    """Render frames of a :class:`SpeakerFace` for given landmarks and head poses.

    Parameters
    ----------
    face : SpeakerFace
    mouth_interior : bool
        Paint teeth / tongue / cavity inside the inner lips (default True).
    map_step : int
        The warp maps are computed every ``map_step`` pixels and interpolated (1 = exact
        at every pixel; 2, the default, is ~3x faster and differs by < 0.5 px near edges).
    anchor_factor : float
        Size of the ring of fixed mesh anchors relative to the landmark extent;
        must enclose every moving point (the dropped chin) with margin.
    seal_mouth : bool or None
        Warp a copy of the photograph whose open mouth is filled in from the lips
        (:meth:`_sealed_mouth_image`), so that closed lips show lip, not the photograph's
        teeth squeezed to a line; the painted interior shows the teeth whenever the lips part.
        Default (None): when ``mouth_interior`` is on — without it the photograph's own
        interior is the only one.

    Notes
    -----
    Learned attributes (set at construction): ``mesh_src_ (N, 2)`` landmarks +
    anchors, ``triangles_ (M, 3)``, ``region_`` ``(x0, y0, w, h)`` box of the mesh,
    ``pose_weight_ (H, W)`` float32 (1 on the head, 0 at the border), ``warp_source_``
    ``(H, W, 3)`` the image the face warp reads, ``teeth_alpha_``, ``lower_teeth_`` (region-sized images).
    """

    def __init__(self, face: SpeakerFace, mouth_interior: bool = True, anchor_factor: float = 1.45,
                 map_step: int = 2, seal_mouth: bool | None = None):
        from talkinghead.aam.warp import triangulate

        self.map_step = int(map_step)
        check_face_fits(face)
        self.face = face
        self.mouth_interior = mouth_interior
        self.anchor_factor = anchor_factor
        img, pts = face.image, np.asarray(face.landmarks, dtype=np.float64)
        H, W = img.shape[:2]
        # points just below the jaw line move with their jaw point, so the shadow under the
        # chin travels with the chin instead of being squashed against the neck
        c = pts.mean(axis=0)
        jaw = pts[_UNDER_JAW]
        out_dir = (jaw - c) / np.linalg.norm(jaw - c, axis=1, keepdims=True)
        self.under_jaw_ = jaw + 0.07 * (pts[:, 1].max() - pts[:, 1].min()) * out_dir
        ring = _anchor_ring(pts, (H, W), anchor_factor, 20, bottom_factor=1.75)
        self.mesh_src_ = np.vstack([pts, self.under_jaw_, ring])
        self.n_moving_ = 68 + len(_UNDER_JAW)
        self.triangles_ = triangulate(self.mesh_src_)
        x0, y0 = np.floor(ring.min(axis=0)).astype(int)
        x1, y1 = np.ceil(ring.max(axis=0)).astype(int) + 1
        self.region_ = (int(x0), int(y0), int(x1 - x0), int(y1 - y0))
        self.geometry_ = art.MouthGeometry.from_landmarks(pts)
        self._grid = np.mgrid[0:H, 0:W].astype(np.float32)  # (2, H, W): y, x
        self.pose_weight_ = self._pose_weight(pts, (H, W))
        seal = mouth_interior if seal_mouth is None else seal_mouth
        self.warp_source_ = self._sealed_mouth_image(img, pts) if seal else img
        self._prepare_mouth()

    # -- precomputation
    def _pose_weight(self, pts: np.ndarray, hw) -> np.ndarray:
        """1 inside an ellipse 1.9x the landmark extent around the face (hair, neck), falling
        smoothly (cosine) to 0 at 3.2x: the head moves, the border stays."""
        H, W = hw
        c = pts.mean(axis=0)
        half = 0.5 * (pts.max(axis=0) - pts.min(axis=0))
        gy, gx = self._grid
        r = np.sqrt(((gx - c[0]) / half[0]) ** 2 + ((gy - c[1]) / half[1]) ** 2)
        u = np.clip((r - 1.9) / (3.2 - 1.9), 0, 1)
        return (0.5 * (1 + np.cos(np.pi * u))).astype(np.float32)

    @staticmethod
    def _sealed_mouth_image(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """The photograph with its open mouth filled in from the lips around it (Telea 2004
        inpainting, ``cv2.inpaint``) -> ``(H, W, 3)`` uint8: the image the face warp reads.

        The photograph's mouth is open: its inner-lip polygon holds teeth and a dark cavity.
        When the lips close, the warp squeezes that polygon to a line one pixel wide, and the
        line showed as a thin dark seam with bright specks (the teeth) along the closed lips.
        The interior is painted by :meth:`paint_mouth` from the original photograph whenever
        the lips part, so the warped image itself only needs lip there.
        """
        # the inner-lip polygon with its corners moved out to the outer-lip corners (48, 54): the
        # photograph's dark mouth corners lie beyond its inner-lip corner points; grown by 2 px
        # to take the anti-aliased rim of the teeth too
        opening = np.asarray(pts, dtype=np.float64)[[48, 61, 62, 63, 54, 65, 66, 67]]
        mask = np.zeros(img.shape[:2], np.uint8)
        cv2.fillPoly(mask, [np.round(opening * 8).astype(np.int32)], 255, cv2.LINE_8, shift=3)
        mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5)))
        return cv2.inpaint(img, mask, 4, cv2.INPAINT_TELEA)

    def _prepare_mouth(self) -> None:
        """Cut the photograph's upper teeth out of its open mouth (they stay fixed to the skull)
        and make a darker, flipped copy for the lower teeth."""
        img, pts = self.face.image, self.face.landmarks
        x0, y0, w, h = self.region_
        inner = (pts[60:68] - [x0, y0]).astype(np.float64)
        mask = np.zeros((h, w), np.uint8)
        cv2.fillPoly(mask, [np.round(inner * 8).astype(np.int32)], 255, cv2.LINE_AA, shift=3)
        # teeth = photo's inner-mouth region, eroded a little away from the lips
        mask = cv2.erode(mask, np.ones((3, 3), np.uint8))
        self.teeth_alpha_ = cv2.GaussianBlur(mask.astype(np.float32) / 255.0, (5, 5), 1.0)
        region = img[y0:y0 + h, x0:x0 + w].astype(np.float32)
        self.teeth_img_ = region
        gap0 = float(pts[66, 1] - pts[62, 1])
        self.teeth_height_ = max(gap0 * 0.85, 0.10 * self.geometry_.mouth_width)
        # the lower edge of the visible upper teeth in the photograph
        self.teeth_bottom_ = float(pts[62, 1] - y0) + self.teeth_height_
        flipped = np.flip(region, axis=0).copy()
        falpha = np.flip(self.teeth_alpha_, axis=0).copy()
        # the flipped teeth's top edge (was the bottom edge): shift so that it sits at teeth_bottom_
        top_in_flip = h - 1 - self.teeth_bottom_
        self._lower_teeth = (flipped * 0.78, falpha, top_in_flip)
        lips = img[np.clip(np.round(pts[48:60, 1]).astype(int), 0, img.shape[0] - 1),
                   np.clip(np.round(pts[48:60, 0]).astype(int), 0, img.shape[1] - 1)].astype(np.float32)
        lip_colour = np.median(lips, axis=0)
        self.cavity_edge_ = lip_colour * np.array([0.50, 0.27, 0.28])
        self.cavity_deep_ = np.array([14.0, 4.0, 5.0])
        self.tongue_colour_ = np.clip(lip_colour * np.array([1.0, 0.72, 0.75]) * 0.9, 0, 255)

    # -- one frame
    def warp_face(self, shape: np.ndarray) -> np.ndarray:
        """The photograph piecewise-affinely warped so that its landmarks move to
        ``shape (68, 2)`` (no head motion) -> ``(H, W, 3)`` uint8.

        Only the triangles with a moving vertex are rasterised
        (:func:`talkinghead.aam.warp.warp_maps` over their bounding box): a triangle
        whose three vertices stay put maps onto itself, so the photograph is already right
        there, and the moving triangles tile exactly the rest of the mesh.
        """
        from talkinghead.aam.warp import warp_maps

        under = self.under_jaw_ + (shape[_UNDER_JAW] - self.face.landmarks[_UNDER_JAW])
        dst_all = np.vstack([shape, under, self.mesh_src_[self.n_moving_:]])
        moving = np.abs(dst_all - self.mesh_src_).max(axis=1) > 1e-3
        out = self.warp_source_.copy()
        if not moving.any():
            return out
        tri = self.triangles_[moving[self.triangles_].any(axis=1)]
        used = np.unique(tri)
        lo = np.floor(np.minimum(dst_all[used], self.mesh_src_[used]).min(axis=0)).astype(int)
        hi = np.ceil(np.maximum(dst_all[used], self.mesh_src_[used]).max(axis=0)).astype(int) + 1
        H, W = out.shape[:2]
        x0, y0 = max(lo[0], 0), max(lo[1], 0)
        x1, y1 = min(hi[0], W), min(hi[1], H)
        k = self.map_step
        if k == 1:
            mx, my, mask = warp_maps(self.mesh_src_, dst_all - [x0, y0], tri, (y1 - y0, x1 - x0))
            gy, gx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
            mx, my = np.where(mask, mx, gx), np.where(mask, my, gy)
        else:
            # the piecewise-affine map is continuous, so computing it on a grid k times coarser
            # and interpolating bilinearly is exact inside triangles and off by a fraction of a
            # pixel only in grid cells that straddle a triangle edge
            hh, hw = (y1 - y0 - 1) // k + 2, (x1 - x0 - 1) // k + 2
            cmx, cmy, cmask = warp_maps(self.mesh_src_, (dst_all - [x0, y0]) / k, tri, (hh, hw))
            cgy, cgx = np.mgrid[0:hh, 0:hw].astype(np.float32) * k
            cmx = np.where(cmask, cmx, cgx + x0)
            cmy = np.where(cmask, cmy, cgy + y0)
            uy, ux = np.mgrid[0:y1 - y0, 0:x1 - x0].astype(np.float32) / k
            both = cv2.remap(np.dstack([cmx, cmy]).astype(np.float32), ux, uy, cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
            mx, my = np.ascontiguousarray(both[..., 0]), np.ascontiguousarray(both[..., 1])
        out[y0:y1, x0:x1] = cv2.remap(self.warp_source_, mx.astype(np.float32), my.astype(np.float32),
                                      cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return out

    def paint_mouth(self, frame: np.ndarray, shape: np.ndarray, params: np.ndarray | None) -> None:
        """Paint the mouth interior inside the inner lips of ``shape`` into ``frame`` (in place).

        Layers, back to front: cavity (lip colour darkening to near black away from the
        lips), tongue (raised for th/dh/l), lower teeth (dropped by the jaw), the
        photograph's upper teeth (fixed), each cut by the anti-aliased inner-lip polygon.
        """
        x0, y0, w, h = self.region_
        inner = smooth_closed_curve(shape[60:68] - [x0, y0], 4)
        mask = np.zeros((h, w), np.uint8)
        cv2.fillPoly(mask, [np.round(inner * 8).astype(np.int32)], 255, cv2.LINE_AA, shift=3)
        if mask.max() == 0:
            return
        ys, xs = np.nonzero(mask)
        by0, by1 = max(ys.min() - 3, 0), min(ys.max() + 4, h)
        bx0, bx1 = max(xs.min() - 3, 0), min(xs.max() + 4, w)
        gap = float(shape[66, 1] - shape[62, 1])
        # sealed lips show the lips' own edges, not a painted line of interior
        m = mask[by0:by1, bx0:bx1].astype(np.float32) / 255.0 * float(np.clip(gap / 1.5, 0.0, 1.0))
        # depth: 0 at the lips, ~1 deep inside (blurred mask)
        sig = max(gap / 3.0, 0.8)
        depth = cv2.GaussianBlur(m, (0, 0), sig)
        depth = np.clip((depth - 0.5) * 2.0, 0, 1)[..., None]
        cav = self.cavity_edge_ * (1 - depth) + self.cavity_deep_ * depth
        layer = np.broadcast_to(cav, m.shape + (3,)).copy()
        gy = np.arange(by0, by1, dtype=np.float32)[:, None]
        gx = np.arange(bx0, bx1, dtype=np.float32)[None, :]
        p = np.zeros(art.P) if params is None else params
        # tongue: an ellipse behind the lower teeth, higher for dentals / laterals
        if gap > 1.5:
            lower_y = float(shape[66, 1] - y0)
            cx = float(0.5 * (shape[60, 0] + shape[64, 0]) - x0)
            ty = lower_y - (0.15 + 0.55 * p[art._T]) * gap
            ax_, ay_ = 0.28 * self.geometry_.mouth_width, max(0.45 * gap, 1.0)
            e = ((gx - cx) / ax_) ** 2 + ((gy - ty) / ay_) ** 2
            ta = np.clip((1.0 - e) * 3.0, 0, 1) * (0.55 + 0.45 * p[art._T])
            tcol = self.tongue_colour_ * (0.55 + 0.45 * (1 - depth * 0.6))
            layer = layer * (1 - ta[..., None]) + tcol * ta[..., None]
        # lower teeth: flipped photo teeth, their top edge dropped by the jaw
        jaw_drop = float(shape[8, 1] - self.face.landmarks[8, 1])
        lt_img, lt_alpha, top_in_flip = self._lower_teeth
        shift = self.teeth_bottom_ + 0.15 * self.teeth_height_ + 0.9 * jaw_drop - top_in_flip
        Mt = np.float32([[1, 0, 0], [0, 1, shift]])
        lt = cv2.warpAffine(lt_img, Mt, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)[by0:by1, bx0:bx1]
        la = cv2.warpAffine(lt_alpha, Mt, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)[by0:by1, bx0:bx1]
        la = (la * (0.5 + 0.5 * (1 - depth[..., 0])))[..., None]
        layer = layer * (1 - la) + lt * la
        # upper teeth: fixed to the skull, shadowed near the upper lip and in the corners
        ua = self.teeth_alpha_[by0:by1, bx0:bx1][..., None]
        upper_lip_y = np.interp(gx[0], shape[[60, 61, 62, 63, 64], 0] - x0, shape[[60, 61, 62, 63, 64], 1] - y0)
        below = np.clip((gy - upper_lip_y[None, :]) / 2.5, 0, 1)[..., None]
        shade = (0.62 + 0.38 * below) * (0.8 + 0.2 * (1 - depth))
        layer = layer * (1 - ua) + self.teeth_img_[by0:by1, bx0:bx1] * shade * ua
        sub = frame[y0 + by0:y0 + by1, x0 + bx0:x0 + bx1].astype(np.float32)
        mm = m[..., None]
        frame[y0 + by0:y0 + by1, x0 + bx0:x0 + bx1] = np.clip(sub * (1 - mm) + layer * mm + 0.5, 0, 255).astype(np.uint8)

    def pose_maps(self, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``cv2.remap`` maps for the head motion ``matrix (2, 3)`` (pose-free -> frame):
        ``B(x) = x + w(x) (M⁻¹ x - x)`` with ``w`` = :attr:`pose_weight_`, exact on the head."""
        A = np.vstack([matrix, [0, 0, 1]])
        Ai = np.linalg.inv(A)[:2].astype(np.float32)
        gy, gx = self._grid
        wgt = self.pose_weight_
        sx = Ai[0, 0] * gx + Ai[0, 1] * gy + Ai[0, 2]
        sy = Ai[1, 0] * gx + Ai[1, 1] * gy + Ai[1, 2]
        return (gx + wgt * (sx - gx)).astype(np.float32), (gy + wgt * (sy - gy)).astype(np.float32)

    def render(self, shape: np.ndarray, matrix: np.ndarray | None = None,
               params: np.ndarray | None = None) -> np.ndarray:
        """One frame: warp to the pose-free ``shape (68, 2)``, paint the mouth, apply the head
        motion ``matrix (2, 3)`` (identity if None) -> RGB uint8 ``(H, W, 3)``."""
        frame = self.warp_face(shape)
        if self.mouth_interior:
            self.paint_mouth(frame, shape, params)
        if matrix is not None:
            mx, my = self.pose_maps(matrix)
            frame = cv2.remap(frame, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        return frame


# ----------------------------------------------------------------------------- utterances

@dataclass
class SyntheticUtterance:
    """Ground truth of one generated utterance.

    ``landmarks (T, 68, 2)`` in frame pixels (what the video shows), ``posefree (T, 68, 2)``
    before head motion, ``params (T, P)`` articulatory parameters (:data:`articulation.PARAMS`),
    ``blinks (T,)``, ``head (T, 2, 3)`` similarity matrices, ``style`` the speaking style,
    ``extra["smile"] (T,)``, ``extra["brows"] (T,)`` and ``extra["asymmetry"]`` the expression,
    ``extra["oracle"]`` ``{name: params (T, P)}`` the label-driven trajectories of :data:`ORACLES`.
    """

    landmarks: np.ndarray
    posefree: np.ndarray
    params: np.ndarray
    blinks: np.ndarray
    head: np.ndarray
    style: art.SpeakingStyle
    fps: float = 25.0
    extra: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.landmarks)


#: The oracle trajectories stored with every utterance (:func:`coarticulation.oracle_params`):
#: name -> phones of context on each side (None: the whole utterance).
ORACLES = {"oracle": None, "oracle1": 1}
#: Their row names in the tables of ``evaluate`` / ``compare`` / ``sweep`` / ``report``.
ORACLE_ROWS = {"oracle": "oracle", "oracle1": "oracle ±1 phone"}


class SyntheticSpeaker:
    """Generator of utterances of the built-in (or any given) face.

    Parameters
    ----------
    face : SpeakerFace or None
        Defaults to :meth:`SpeakerFace.builtin`.
    fps : float
    head_motion : bool
    blinks : bool
    style_variation : bool
        Draw a per-utterance :class:`articulation.SpeakingStyle` (else the neutral style).
    noise : bool
        Add AR(1) articulation noise.
    expression : bool
        Add a slow smile track and a per-utterance mouth asymmetry (speech-independent).
    prosody : bool
        Prosodic emphasis and slow expression drift (:func:`articulation.prosodic_gain`,
        :func:`articulation.accent_track`, :func:`articulation.expression_drift`): phrase
        declination and pitch accents scale the jaw/aperture targets, accents raise the
        brows, the smile level drifts slowly.  Drawn from the separate ``prosody_rng`` of
        :meth:`trajectory`, so turning it on leaves every other random draw unchanged.
    coarticulation : str
        The articulation model (:data:`coarticulation.COARTICULATION`): ``"cohen-massaro"``
        (default, the dominance blending of :func:`articulation.coarticulate`) or
        ``"lookahead"`` (the long-range model of :mod:`talkinghead.corpus.lookahead`).
    variation : bool
        The label-independent variation (default True, as a real speaker has it): per-utterance
        style, AR(1) noise, smile and asymmetry, pitch accents, brow raises and expression drift,
        blinks, head motion.  False turns all of it off whatever the flags above say, so the
        truth is the trajectory the labels alone determine (:func:`coarticulation.oracle_params`).
    """

    def __init__(self, face: SpeakerFace | None = None, fps: float = 25.0, head_motion: bool = True,
                 blinks: bool = True, style_variation: bool = True, noise: bool = True,
                 mouth_interior: bool = True, expression: bool = True, prosody: bool = False,
                 coarticulation: str = "cohen-massaro", variation: bool = True):
        self.face = face if face is not None else SpeakerFace.builtin()
        self.fps = float(fps)
        self.variation = bool(variation)
        self.head_motion = head_motion and self.variation
        self.blinks = blinks and self.variation
        self.style_variation = style_variation and self.variation
        self.noise = noise and self.variation
        self.mouth_interior = mouth_interior
        self.expression = expression and self.variation
        self.prosody = prosody
        self.coarticulation = coart.check_coarticulation(coarticulation)
        self._renderer: SpeakerRenderer | None = None

    @property
    def renderer(self) -> SpeakerRenderer:
        if self._renderer is None:
            self._renderer = SpeakerRenderer(self.face, mouth_interior=self.mouth_interior)
        return self._renderer

    def trajectory(self, alignment, n_frames: int | None = None, rng: np.random.Generator | None = None,
                   prosody_rng: np.random.Generator | None = None) -> SyntheticUtterance:
        """Ground-truth landmarks of an utterance from its phone ``alignment``
        (a :class:`talkinghead.labels.Alignment`, 100 ns units).

        ``n_frames`` defaults to ``ceil(end · fps)`` (:func:`talkinghead.labels.frame_count`).
        ``prosody_rng`` draws the prosody (when the speaker has it on).
        """
        from talkinghead.labels import frame_count

        rng = rng if rng is not None else np.random.default_rng(0)
        al = alignment.phone_level()
        if n_frames is None:
            n_frames = frame_count(al, self.fps)
        starts = np.array([s.start for s in al.segments], dtype=np.float64) * 1e-7
        ends = np.array([s.end for s in al.segments], dtype=np.float64) * 1e-7
        phones = [s.phone for s in al.segments]
        style = art.speaking_style(rng) if self.style_variation else art.SpeakingStyle()
        if not self.noise:
            style = art.SpeakingStyle(style.gain, style.spread_bias, style.rate, 0.0, style.rho)
        gain = accented = None
        declining = self.coarticulation == "cohen-massaro"  # the look-ahead model has its own phrase gain
        if self.prosody and self.variation:
            prosody_rng = prosody_rng if prosody_rng is not None else np.random.default_rng(1)
            gain, accented = art.prosodic_gain(phones, prosody_rng, declining=declining)
        elif self.prosody and declining:
            gain = art.declination_gain(phones)
        params = coart.articulate(starts, ends, phones, n_frames, self.fps, style, rng if self.noise else None,
                                path=al.path, segment_gain=gain, model=self.coarticulation)
        neutral = self.face.landmarks
        posefree = art.landmarks_from_params(params, neutral)
        oracle = {name: coart.oracle_params(starts, ends, phones, n_frames, self.fps, self.coarticulation,
                                          self.prosody, context, path=al.path)
                  for name, context in ORACLES.items()}
        if self.expression:
            smile, asym = art.expression_track(n_frames, rng)
            if self.prosody:
                smile = np.clip(smile + art.expression_drift(n_frames, prosody_rng), -1, 1)
            posefree = art.apply_expression(posefree, smile, asym, neutral)
        else:
            smile, asym = np.zeros(n_frames), 0.0
        brows = np.zeros(n_frames)
        if self.prosody and self.variation:
            brows = art.accent_track(art.frame_times(n_frames, self.fps), 0.5 * (starts + ends), accented)
            posefree = art.apply_brows(posefree, brows, neutral)
        blinks = art.blink_track(n_frames, self.fps, rng) if self.blinks else np.zeros(n_frames)
        posefree = art.apply_blinks(posefree, blinks)
        if self.head_motion:
            motion = art.head_motion(n_frames, neutral[30], rng)
        else:
            motion = art.HeadMotion(np.zeros(n_frames), np.ones(n_frames), np.zeros((n_frames, 2)),
                                    np.asarray(neutral[30], dtype=np.float64))
        landmarks = art.apply_head_motion(posefree, motion)
        return SyntheticUtterance(landmarks, posefree, params, blinks, motion.matrices(), style, self.fps,
                                  {"smile": smile, "asymmetry": asym, "brows": brows, "oracle": oracle})

    def oracle_landmarks(self, params: np.ndarray) -> np.ndarray:
        """The pose-free landmarks ``(T, 68, 2)`` of oracle ``params (T, P)``: the mouth model alone
        (no expression, brows, blinks or head motion)."""
        return art.landmarks_from_params(params, self.face.landmarks)

    def frames(self, utt: SyntheticUtterance) -> Iterator[np.ndarray]:
        """Stream the rendered frames of ``utt``: RGB uint8 ``(H, W, 3)``, one at a time."""
        r = self.renderer
        moving = self.head_motion
        for t in range(utt.n_frames):
            yield r.render(utt.posefree[t], utt.head[t] if moving else None, utt.params[t])


def utterance_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of utterance ``index`` of a corpus made with ``seed``."""
    return np.random.default_rng([int(seed), int(index)])


def n_frames_for(alignment, fps: float) -> int:
    """``ceil(end · fps)`` frames (the labels' frame_count rule)."""
    from talkinghead.labels import frame_count

    return frame_count(alignment, fps)


def check_face_fits(face: SpeakerFace) -> None:
    """Refuse a face whose landmarks leave too little room for the mesh anchors and the jaw
    (:class:`CorpusError` naming the image)."""
    pts, (w, h) = face.landmarks, face.size
    if pts[:, 0].min() < 0.05 * w or pts[:, 0].max() > 0.95 * w or pts[:, 1].min() < 0.03 * h \
            or pts[:, 1].max() > 0.90 * h:
        raise CorpusError("face landmarks are too close to the image border for the synthetic speaker "
                          "(needs 5 % left/right, 3 % above, 10 % below the chin)", face.source or None)
