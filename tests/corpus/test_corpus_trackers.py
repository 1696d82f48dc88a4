"""The optional MediaPipe tracker backend and its 468 -> iBUG 68 map."""

import numpy as np
import pytest

from talkinghead.corpus.trackers import MEDIAPIPE_TO_IBUG68, MediaPipeTracker, get_tracker, mediapipe_to_ibug68
from talkinghead.errors import LandmarkError, MissingDependencyError


def test_map_is_a_valid_selection():
    assert len(MEDIAPIPE_TO_IBUG68) == 68
    assert len(set(MEDIAPIPE_TO_IBUG68)) == 68
    assert all(0 <= i < 468 for i in MEDIAPIPE_TO_IBUG68)
    pts = np.arange(468 * 2, dtype=float).reshape(468, 2)
    out = mediapipe_to_ibug68(pts)
    assert out.shape == (68, 2) and np.array_equal(out[8], pts[152])  # chin = mesh vertex 152
    with pytest.raises(LandmarkError):
        mediapipe_to_ibug68(np.zeros((10, 2)))


def test_unknown_tracker():
    with pytest.raises(ValueError, match="unknown tracker"):
        get_tracker("dlib")


def test_mediapipe_tracker_on_the_builtin_face():
    from talkinghead.corpus.synthetic import SpeakerFace

    face = SpeakerFace.builtin()
    try:
        import mediapipe  # noqa: F401
    except Exception:
        with pytest.raises(MissingDependencyError, match="mediapipe==0.10.14"):
            MediaPipeTracker().track([face.image])
        pytest.skip("mediapipe is not installed (checked the install hint instead)")
    pts = MediaPipeTracker(static_image_mode=True).track([face.image])[0]
    # the shipped landmarks were made this way
    assert np.abs(pts - face.landmarks).max() < 1.0
