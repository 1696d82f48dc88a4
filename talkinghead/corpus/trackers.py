"""Optional landmark trackers: video frames -> iBUG 68-point landmarks ``(T, 68, 2)``.

The core never needs a tracker: a corpus can be ingested with landmark files
(``.pts`` per frame or one ``.npy``).  One backend is provided, MediaPipe Face
Mesh (``pip install mediapipe==0.10.14``; its model ships inside the wheel and
runs offline).  Face Mesh predicts 468 points on a canonical face mesh
(Kartynnik et al., "Real-time facial surface geometry from monocular video on
mobile GPUs", CVPR-W 2019); :data:`MEDIAPIPE_TO_IBUG68` picks, for each of the
68 iBUG 300-W points, the mesh vertex (or the mean of two vertices) that lies on
the same anatomical contour.  The table is documented in ``docs/corpus.md``.

Contours of the iBUG scheme and the mesh vertices used (image left = subject's
right, as in 300-W):

* jaw 0-16: 127 234 93 132 58 172 136 150 152 379 365 397 288 361 323 454 356
* brows 17-21 / 22-26: 70 63 105 66 107 / 336 296 334 293 300
* nose bridge 27-30: 168 197 5 4; nostrils 31-35: 75 97 2 326 305
* eyes 36-41 / 42-47: 33 160 158 133 153 144 / 362 385 387 263 373 380
* outer lips 48-59: 61 40 37 0 267 270 291 321 314 17 84 91
* inner lips 60-67: 78 81 13 311 308 402 14 178

The mesh's jaw vertices lie slightly inside the visible jaw outline and its
brow vertices on the brow centre line, so the points differ systematically from
a 300-W annotator's by a few pixels; that bias is constant over a recording and
so does not disturb an AAM built from it.
"""

from __future__ import annotations

import logging
from typing import Iterable, Iterator

import numpy as np

from talkinghead.errors import LandmarkError, MissingDependencyError

log = logging.getLogger(__name__)

#: For each iBUG-68 point, the MediaPipe Face Mesh vertex index it is taken from.
MEDIAPIPE_TO_IBUG68: tuple[int, ...] = (
    # jaw 0-16
    127, 234, 93, 132, 58, 172, 136, 150, 152, 379, 365, 397, 288, 361, 323, 454, 356,
    # right brow 17-21, left brow 22-26
    70, 63, 105, 66, 107, 336, 296, 334, 293, 300,
    # nose bridge 27-30, lower nose 31-35
    168, 197, 5, 4, 75, 97, 2, 326, 305,
    # right eye 36-41, left eye 42-47
    33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380,
    # outer lips 48-59
    61, 40, 37, 0, 267, 270, 291, 321, 314, 17, 84, 91,
    # inner lips 60-67
    78, 81, 13, 311, 308, 402, 14, 178,
)

TRACKERS = ("mediapipe",)


def mediapipe_to_ibug68(points468: np.ndarray) -> np.ndarray:
    """Select the 68 iBUG points from Face Mesh output ``(468, 2)`` (or ``(478, 2)``
    with iris points) -> ``(68, 2)``, by the table :data:`MEDIAPIPE_TO_IBUG68`."""
    points468 = np.asarray(points468, dtype=np.float64)
    if points468.ndim != 2 or points468.shape[0] < 468 or points468.shape[1] < 2:
        raise LandmarkError(f"expected Face Mesh points of shape (468, 2), got {points468.shape}")
    return points468[list(MEDIAPIPE_TO_IBUG68), :2].copy()


class MediaPipeTracker:
    """Track 68 iBUG landmarks with MediaPipe Face Mesh (optional extra ``tracker``).

    Parameters
    ----------
    static_image_mode : bool
        ``False`` (default) tracks across frames (smoother, faster); ``True``
        detects the face afresh in every frame.
    min_detection_confidence : float
        Passed to Face Mesh.
    """

    def __init__(self, static_image_mode: bool = False, min_detection_confidence: float = 0.5):
        self.static_image_mode = static_image_mode
        self.min_detection_confidence = min_detection_confidence

    def check_available(self) -> None:
        """Raise :class:`MissingDependencyError` (with the install hint) unless mediapipe imports."""
        self._import()

    @staticmethod
    def _import():
        try:
            from mediapipe.python.solutions import face_mesh  # type: ignore
        except Exception as exc:  # ImportError, or a broken binary wheel
            raise MissingDependencyError(
                "mediapipe", "landmark tracking (--tracker mediapipe)", "pip install mediapipe==0.10.14"
            ) from exc
        return face_mesh

    def track(self, frames: Iterable[np.ndarray], source: str = "<frames>") -> np.ndarray:
        """Landmarks of every frame: RGB uint8 frames ``(H, W, 3)`` -> ``(T, 68, 2)`` pixels.

        Raises :class:`LandmarkError` naming ``source`` and the frame when no face is found.
        """
        return np.stack(list(self.iter_track(frames, source)))

    def iter_track(self, frames: Iterable[np.ndarray], source: str = "<frames>") -> Iterator[np.ndarray]:
        """Streaming version of :meth:`track`: yields one ``(68, 2)`` array per frame."""
        face_mesh = self._import()
        with face_mesh.FaceMesh(
            static_image_mode=self.static_image_mode,
            max_num_faces=1,
            refine_landmarks=False,
            min_detection_confidence=self.min_detection_confidence,
        ) as fm:
            for t, frame in enumerate(frames):
                h, w = frame.shape[:2]
                result = fm.process(np.ascontiguousarray(frame))
                if not result.multi_face_landmarks:
                    raise LandmarkError(f"no face found in frame {t}", source)
                lm = result.multi_face_landmarks[0].landmark
                pts = np.array([[p.x * w, p.y * h] for p in lm], dtype=np.float64)
                yield mediapipe_to_ibug68(pts)


def get_tracker(name: str, **kwargs):
    """The tracker called ``name`` (one of :data:`TRACKERS`)."""
    if name == "mediapipe":
        return MediaPipeTracker(**kwargs)
    raise ValueError(f"unknown tracker {name!r}; available: {', '.join(TRACKERS)}")
