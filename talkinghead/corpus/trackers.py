"""Optional landmark trackers: video frames -> iBUG 68-point landmarks ``(T, 68, 2)``.

The core never needs a tracker: a corpus can be ingested with landmark files
(``.pts`` per frame or one ``.npy``).  One backend is provided, MediaPipe Face
Mesh (``mediapipe==0.10.14``, installed beside the headless OpenCV by
:mod:`talkinghead.corpus.mediapipe_wheel`; its models ship inside the wheel and run offline).  Face Mesh predicts 468 points on a canonical face mesh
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
from dataclasses import dataclass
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
INSTALL = 'pip install -e ".[tracker]" && python -m talkinghead.corpus.mediapipe_wheel  (mediapipe==0.10.14)'


def mediapipe_to_ibug68(points468: np.ndarray) -> np.ndarray:
    """Select the 68 iBUG points from Face Mesh output ``(468, 2)`` (or ``(478, 2)``
    with iris points) -> ``(68, 2)``, by the table :data:`MEDIAPIPE_TO_IBUG68`."""
    points468 = np.asarray(points468, dtype=np.float64)
    if points468.ndim != 2 or points468.shape[0] < 468 or points468.shape[1] < 2:
        raise LandmarkError(f"expected Face Mesh points of shape (468, 2), got {points468.shape}")
    return points468[list(MEDIAPIPE_TO_IBUG68), :2].copy()


#: Longest run of frames without a face that is interpolated (at 25 fps, 0.2 s); longer refuses.
DEFAULT_MAX_GAP = 5


@dataclass
class Track:
    """What the tracker saw in a clip of ``T`` frames.

    ``landmarks (T, 68, 2)`` iBUG points in pixels; ``mesh (T, 478, 3)`` the Face Mesh vertices in
    pixels (x, y; z is MediaPipe's relative depth scaled by the frame width, smaller = nearer);
    ``found (T,)`` whether the face was found in that frame (False: interpolated);
    ``detection_score (T,)`` the face detector's score on the frames where the detector ran (NaN
    where the mesh was tracked from the previous frame); ``interpolated``: the frames filled in."""

    landmarks: np.ndarray
    mesh: np.ndarray
    found: np.ndarray
    detection_score: np.ndarray
    interpolated: tuple = ()

    def arrays(self) -> dict:
        """The per-frame arrays, as stored in ``tracking/<id>.npz``."""
        return {"mesh": self.mesh.astype(np.float32), "found": self.found,
                "detection_score": self.detection_score.astype(np.float32)}


def lost_runs(found: np.ndarray) -> list[tuple[int, int]]:
    """Runs ``[a, b)`` of consecutive frames where ``found (T,)`` is False."""
    runs, t, T = [], 0, len(found)
    while t < T:
        if found[t]:
            t += 1
            continue
        a = t
        while t < T and not found[t]:
            t += 1
        runs.append((a, t))
    return runs


def fill_gaps(values: np.ndarray, found: np.ndarray, max_gap: int = DEFAULT_MAX_GAP, source=None) -> np.ndarray:
    """Fill the frames where the face was lost: ``values (T, ...)``, ``found (T,)``.

    A run of at most ``max_gap`` lost frames is linearly interpolated between the frames on either
    side (held at the clip's ends).  A longer run is a :class:`LandmarkError` naming its frames; no
    face in any frame is one too."""
    values = np.array(values, dtype=np.float64)
    if not found.any():
        raise LandmarkError(f"no face found in any of the {len(found)} frames", source)
    for a, b in lost_runs(found):
        if b - a > max_gap:
            raise LandmarkError(f"no face found in frames {a}-{b - 1} ({b - a} frames; at most {max_gap} in a "
                                "row are interpolated)", source)
        if a == 0:
            values[a:b] = values[b]
        elif b == len(found):
            values[a:b] = values[a - 1]
        else:
            w = (np.arange(a, b) - (a - 1)) / (b - (a - 1))
            w = w.reshape((-1,) + (1,) * (values.ndim - 1))
            values[a:b] = (1 - w) * values[a - 1] + w * values[b]
    return values


class MediaPipeTracker:
    """Track 68 iBUG landmarks and the 3D face mesh with MediaPipe Face Mesh (extra ``tracker``).

    Parameters
    ----------
    static_image_mode : bool
        ``False`` (default) tracks across frames (smoother, faster); ``True`` detects the face
        afresh in every frame.
    refine_landmarks : bool
        ``True`` (default) runs the attention model (``face_landmark_with_attention.tflite``), which
        refines the lips and eyes: without it the inner-lip opening is compressed (docs/real-data.md).
    min_detection_confidence : float
        Passed to Face Mesh.
    max_gap : int
        Longest run of frames without a face that is interpolated (:func:`fill_gaps`).
    """

    def __init__(self, static_image_mode: bool = False, min_detection_confidence: float = 0.5,
                 refine_landmarks: bool = True, max_gap: int = DEFAULT_MAX_GAP):
        self.static_image_mode = static_image_mode
        self.min_detection_confidence = min_detection_confidence
        self.refine_landmarks = refine_landmarks
        self.max_gap = max_gap

    def check_available(self) -> None:
        """Raise :class:`MissingDependencyError` (with the install hint) unless mediapipe imports."""
        self._import()

    @staticmethod
    def _import():
        try:
            from mediapipe.python.solutions import face_mesh  # type: ignore
        except Exception as exc:  # ImportError, or a broken binary wheel
            raise MissingDependencyError("mediapipe", "landmark tracking (--tracker mediapipe)", INSTALL) from exc
        return face_mesh

    def track(self, frames: Iterable[np.ndarray], source: str = "<frames>") -> np.ndarray:
        """Landmarks of every frame: RGB uint8 frames ``(H, W, 3)`` -> ``(T, 68, 2)`` pixels.

        Lost frames are handled as in :meth:`track_clip`."""
        return self.track_clip(frames, source).landmarks

    def track_clip(self, frames: Iterable[np.ndarray], source: str = "<frames>") -> Track:
        """Track a whole clip -> :class:`Track`.  Runs of at most ``max_gap`` frames without a face
        are interpolated (and listed); a longer run, or no face at all, is a :class:`LandmarkError`
        naming ``source`` and the frames."""
        meshes, found, scores = [], [], []
        for mesh, score in self.iter_mesh(frames):
            found.append(mesh is not None)
            meshes.append(mesh if mesh is not None else np.full((478, 3), np.nan))
            scores.append(score)
        if not meshes:
            raise LandmarkError("the video has no frames", source)
        found = np.array(found, dtype=bool)
        mesh = fill_gaps(np.stack(meshes), found, self.max_gap, source)
        interpolated = tuple(int(t) for t in np.flatnonzero(~found))
        if interpolated:
            log.warning("%s: no face in %d frames %s; interpolated", source, len(interpolated), list(interpolated))
        lm = np.stack([mediapipe_to_ibug68(m[:, :2]) for m in mesh])
        return Track(lm, mesh, found, np.array(scores, dtype=np.float64), interpolated)

    def iter_mesh(self, frames: Iterable[np.ndarray]) -> Iterator[tuple]:
        """Per frame ``(mesh (478, 3) pixels or None when no face is found, detection score or NaN)``."""
        face_mesh = self._import()
        from mediapipe.python.solution_base import SolutionBase  # type: ignore

        # face_mesh.FaceMesh, asking the graph for its face detections too (their score is the
        # per-frame confidence the solution API exposes; the mesh model's own presence score is
        # only compared with min_tracking_confidence inside the graph)
        graph = SolutionBase(
            binary_graph_path=face_mesh._BINARYPB_FILE_PATH,
            side_inputs={"num_faces": 1, "with_attention": self.refine_landmarks,
                         "use_prev_landmarks": not self.static_image_mode},
            calculator_params={
                "facedetectionshortrangecpu__facedetectionshortrange__facedetection__"
                "TensorsToDetectionsCalculator.min_score_thresh": self.min_detection_confidence,
                "facelandmarkcpu__ThresholdingCalculator.threshold": 0.5},
            outputs=["multi_face_landmarks", "face_detections"])
        with graph:
            for frame in frames:
                h, w = frame.shape[:2]
                result = graph.process(input_data={"image": np.ascontiguousarray(frame)})
                dets = result.face_detections
                score = float(max(d.score[0] for d in dets)) if dets else float("nan")
                if not result.multi_face_landmarks:
                    yield None, score
                    continue
                lm = result.multi_face_landmarks[0].landmark
                pts = np.array([[p.x * w, p.y * h, p.z * w] for p in lm], dtype=np.float64)
                if pts.shape[0] < 478:  # without the refinement: 468 points, no iris
                    pts = np.vstack([pts, np.repeat(pts[:1], 478 - pts.shape[0], axis=0)])
                yield pts, score

    def iter_track(self, frames: Iterable[np.ndarray], source: str = "<frames>") -> Iterator[np.ndarray]:
        """Streaming landmarks, one ``(68, 2)`` array per frame; a frame without a face is a
        :class:`LandmarkError` (streaming cannot interpolate: use :meth:`track_clip`)."""
        for t, (mesh, _) in enumerate(self.iter_mesh(frames)):
            if mesh is None:
                raise LandmarkError(f"no face found in frame {t}", source)
            yield mediapipe_to_ibug68(mesh[:, :2])


def get_tracker(name: str, **kwargs):
    """The tracker called ``name`` (one of :data:`TRACKERS`)."""
    if name == "mediapipe":
        return MediaPipeTracker(**kwargs)
    raise ValueError(f"unknown tracker {name!r}; available: {', '.join(TRACKERS)}")
