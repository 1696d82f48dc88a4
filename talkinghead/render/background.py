"""The background the synthesised lower face is stitched into, and which of its frames to use.

A :class:`Background` is a recording of the speaker (a video, an image directory or one still)
with that recording's landmarks per frame ``(T_bg, N, 2)``.  The renderer takes the head pose
(and the image) of background frame ``indices[t]`` for output frame ``t``.

Choosing the frames (:func:`background_indices`) when the utterance has ``T`` frames and the
background ``T_bg``:

* ``"segment"`` (needs ``T_bg >= T``): the contiguous window of ``T`` frames with the least head
  and face motion (sum of frame-to-frame landmark displacement), so a calm, natural stretch of
  the real recording is used unchanged;
* ``"pingpong"``: play forward, then backward, then forward ... (0, 1, ..., T_bg−1, T_bg−2, ..., 1,
  0, 1, ...) — no jump at the turnaround, only a reversal of the (slow) head motion, which is far
  less visible than the cut of a plain loop;
* ``"loop"``: 0, 1, ..., T_bg−1, 0, 1, ... (a visible jump at each wrap unless the clip is a loop);
* ``"auto"`` (the default): ``segment`` when the background is long enough, else ``pingpong``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from talkinghead.errors import LandmarkError, RenderError

logger = logging.getLogger(__name__)

SELECTIONS = ("auto", "segment", "pingpong", "loop")


def pingpong_indices(n_out: int, n_bg: int, start: int = 0) -> np.ndarray:
    """Indices ``(n_out,)`` that run through ``0..n_bg-1`` forward then backward, repeatedly.

    The period is ``2 (n_bg - 1)``; the endpoints are not repeated, so consecutive indices always
    differ by exactly one frame.  ``start`` shifts the phase.  ``n_bg == 1`` gives all zeros.
    """
    if n_out < 0 or n_bg < 1:
        raise RenderError(f"pingpong needs n_out >= 0 and n_bg >= 1, got {n_out}, {n_bg}")
    if n_bg == 1:
        return np.zeros(n_out, dtype=np.int64)
    period = 2 * (n_bg - 1)
    k = (np.arange(n_out, dtype=np.int64) + start) % period
    return np.where(k < n_bg, k, period - k)


def loop_indices(n_out: int, n_bg: int, start: int = 0) -> np.ndarray:
    """Indices ``(n_out,)`` ``start, start+1, ...`` modulo ``n_bg`` (a plain loop)."""
    if n_out < 0 or n_bg < 1:
        raise RenderError(f"loop needs n_out >= 0 and n_bg >= 1, got {n_out}, {n_bg}")
    return (np.arange(n_out, dtype=np.int64) + start) % n_bg


def motion_energy(landmarks: np.ndarray) -> np.ndarray:
    """Per transition ``(T_bg - 1,)``: the mean point displacement ``mean_i ||p_i(t+1) - p_i(t)||``
    of landmarks ``(T_bg, N, 2)`` — a simple measure of head + face motion."""
    lm = np.asarray(landmarks, dtype=np.float64)
    return np.linalg.norm(np.diff(lm, axis=0), axis=-1).mean(axis=-1)


def stillest_segment(landmarks: np.ndarray, n_out: int) -> int:
    """Start index of the window of ``n_out`` consecutive frames of ``landmarks`` ``(T_bg, N, 2)``
    with the least total :func:`motion_energy` (the earliest such window on ties)."""
    n_bg = len(landmarks)
    if n_out > n_bg:
        raise RenderError(f"a segment of {n_out} frames does not fit in a background of {n_bg} frames")
    if n_out <= 1 or n_bg == n_out:
        return 0
    e = np.concatenate([[0.0], np.cumsum(motion_energy(landmarks))])
    cost = e[n_out - 1:] - e[: n_bg - n_out + 1]  # sum over transitions s .. s + n_out - 2
    return int(np.argmin(cost))


def background_indices(n_out: int, n_bg: int, mode: str = "auto", landmarks: np.ndarray | None = None) -> np.ndarray:
    """Background frame index ``(n_out,)`` for each output frame, by ``mode`` in :data:`SELECTIONS`.

    ``"segment"`` and ``"auto"`` need ``landmarks`` ``(n_bg, N, 2)`` to find the stillest window.
    """
    if mode not in SELECTIONS:
        raise RenderError(f"unknown background selection {mode!r}; choose one of {', '.join(SELECTIONS)}")
    if mode == "auto":
        mode = "segment" if n_bg >= n_out else "pingpong"
    if mode == "pingpong":
        return pingpong_indices(n_out, n_bg)
    if mode == "loop":
        return loop_indices(n_out, n_bg)
    if landmarks is None:
        raise RenderError("segment selection needs the background landmarks")
    start = stillest_segment(landmarks, n_out)
    return np.arange(start, start + n_out, dtype=np.int64)


@dataclass
class Background:
    """Frames of the speaker ``(T_bg, H, W, 3)`` RGB uint8 with landmarks ``(T_bg, N, 2)``.

    ``scheme`` names the landmark layout (e.g. ``"ibug68"``); the renderer refuses a background
    whose scheme or point count differs from the AAM's.  One still image is a one-frame background.
    """

    frames: np.ndarray
    landmarks: np.ndarray
    fps: float = 25.0
    scheme: str | None = None
    source: str = field(default="<array>")
    #: Optional 3D head pose of every frame (``Utterance.load_pose3d()``: scale, rotation,
    #: translation, frontal, depth); a 3D-pose AAM's shapes are re-inserted with it.
    pose3d: dict | None = None

    def __post_init__(self):
        frames = np.asarray(self.frames)
        if frames.ndim == 3:
            frames = frames[None]
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise RenderError(f"{self.source}: background frames must be RGB uint8 (T, H, W, 3), got {frames.dtype} {frames.shape}")
        if self.landmarks is None:
            raise LandmarkError("background has no landmarks (give a (T, N, 2) array, a .npy file or a directory of .pts files)",
                                self.source)
        lm = np.asarray(self.landmarks, dtype=np.float64)
        if lm.ndim == 2:
            lm = lm[None]
        if lm.ndim != 3 or lm.shape[-1] != 2:
            raise LandmarkError(f"background landmarks must be (T, N, 2), got {lm.shape}", self.source)
        if len(lm) != len(frames):
            raise LandmarkError(f"background has {len(frames)} frames but {len(lm)} landmark frames", self.source)
        bad = ~np.isfinite(lm).all(axis=(1, 2))
        if bad.any():
            raise LandmarkError(f"background landmarks of frame {int(np.flatnonzero(bad)[0])} are not finite", self.source)
        self.frames, self.landmarks = frames, lm
        if self.pose3d is not None:
            n = {k: len(np.asarray(self.pose3d[k])) for k in ("scale", "rotation", "translation", "frontal", "depth")}
            if set(n.values()) != {len(frames)}:
                raise RenderError(f"{self.source}: the 3D pose has {n} frames, the background {len(frames)}")

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    @property
    def size(self) -> tuple[int, int]:
        """``(H, W)`` of the frames."""
        return tuple(self.frames.shape[1:3])

    def indices(self, n_out: int, mode: str = "auto") -> np.ndarray:
        """Which background frame each of ``n_out`` output frames uses (see :func:`background_indices`)."""
        return background_indices(n_out, self.n_frames, mode, self.landmarks)

    @classmethod
    def load(cls, media, landmarks=None, fps: float | None = None, scheme: str | None = None,
             max_frames: int | None = None) -> "Background":
        """Load a background from a video file, an image directory or one image file.

        ``landmarks`` is a ``(T, N, 2)`` array, a ``.npy`` file, a directory of per-frame
        ``.pts``/``.ljson`` files, or one ``.pts``/``.ljson`` file for a still.  When it is
        ``None`` the loader looks beside the media for ``<stem>/`` (per-frame ``.pts``, the
        GRID fixture layout), ``<stem>.npy`` or ``<stem>.pts``, and fails with a clear error
        otherwise.
        """
        from talkinghead.aam.landmarks import read_landmark_sequence, read_landmarks
        from talkinghead.video import IMAGE_SUFFIXES, read_frames, read_image, video_info

        media = Path(media)
        if not media.exists():
            raise RenderError(f"{media}: no such background video, image or directory")
        if media.is_file() and media.suffix.lower() in IMAGE_SUFFIXES:
            frames = read_image(media)[None]
            rate = fps or 25.0
        else:
            frames = read_frames(media, max_frames=max_frames)
            rate = fps or (video_info(media, count_frames=False).fps if media.is_file() else 25.0)
        if landmarks is None:
            for cand in (media.with_suffix(""), media.with_suffix(".npy"), media.with_suffix(".pts"),
                         media.with_suffix(".ljson"), media / "landmarks.npy" if media.is_dir() else None):
                if cand is not None and cand != media and cand.exists():
                    landmarks = cand
                    break
            else:
                raise LandmarkError(
                    f"background has no landmarks: put {media.with_suffix('')}/ (per-frame .pts) or "
                    f"{media.with_suffix('.npy')} beside it", media)
        if isinstance(landmarks, (str, Path)):
            lpath = Path(landmarks)
            if lpath.is_file() and lpath.suffix.lower() in (".pts", ".ljson", ".json"):
                lm = read_landmarks(lpath)[None]
            else:
                lm = read_landmark_sequence(lpath)
            src = f"{media} (landmarks {lpath})"
        else:
            lm, src = landmarks, str(media)
        lm = np.asarray(lm, dtype=np.float64)
        if max_frames is not None:
            lm = lm[:max_frames]
        return cls(frames, lm, fps=float(rate), scheme=scheme, source=src)

    @classmethod
    def from_utterance(cls, utterance, max_frames: int | None = None, fps: float | None = None) -> "Background":
        """A background from one utterance of a :class:`talkinghead.corpus.format.Corpus`
        (its video and ``(T, 68, 2)`` landmarks; corpora use the ``ibug68`` scheme)."""
        return cls.load(utterance.video, utterance.landmarks, fps=fps, scheme="ibug68", max_frames=max_frames)


def warn_if_other_speaker(background: "Background", corpus_root, model: str = "the model") -> bool:
    """Log a warning when ``background`` does not come from ``corpus_root``, the corpus whose
    speaker ``model`` (an AAM, a network) learnt: its lower face would be painted onto whoever
    the background shows.  Returns whether it warned; a background of arrays (no file) or an
    unknown corpus (None) is not judged."""
    import os

    if corpus_root is None or background.source.startswith("<"):
        return False
    media = background.source.split(" (landmarks ")[0]  # Background.load's "video (landmarks path)"
    src, root = os.path.realpath(media), os.path.realpath(str(corpus_root))
    if os.path.commonpath([src, root]) == root:
        return False
    logger.warning("the background %s is not from %s's training corpus %s: if it shows another speaker, "
                   "the rendered lower face is the training speaker's, not theirs", media, model, corpus_root)
    return True

