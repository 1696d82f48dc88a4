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
    pts = MediaPipeTracker(static_image_mode=True, refine_landmarks=False).track([face.image])[0]
    # the shipped landmarks were made this way
    assert np.abs(pts - face.landmarks).max() < 1.0


# ----------------------------------------------------------------------------- lost frames

def test_short_gaps_are_interpolated_and_long_ones_refused_naming_the_frames():
    from talkinghead.corpus.trackers import fill_gaps, lost_runs

    T = 20
    values = np.arange(T, dtype=float)[:, None] * [1.0, 2.0]
    found = np.ones(T, bool)
    found[[0, 5, 6, 7, 19]] = False
    assert lost_runs(found) == [(0, 1), (5, 8), (19, 20)]
    filled = fill_gaps(np.where(found[:, None], values, np.nan), found, max_gap=3)
    assert np.allclose(filled[5:8], values[5:8])            # linear between frames 4 and 8
    assert np.allclose(filled[0], values[1]) and np.allclose(filled[19], values[18])  # held at the ends
    found[9:14] = False
    with pytest.raises(LandmarkError, match=r"^clip\.mp4: no face found in frames 9-13 \(5 frames; at most 3"):
        fill_gaps(values, found, max_gap=3, source="clip.mp4")
    with pytest.raises(LandmarkError, match="no face found in any of the 20 frames"):
        fill_gaps(values, np.zeros(T, bool), source="clip.mp4")


# ----------------------------------------------------------------------------- a real clip

def test_mediapipe_on_a_grid_clip_against_the_dlib_points(grid_dir):
    pytest.importorskip("mediapipe")
    from talkinghead.aam.landmarks import read_landmark_sequence
    from talkinghead.video import read_frames

    clip = "id2_vcd_swwp2s"
    ref = read_landmark_sequence(grid_dir / clip)
    track = MediaPipeTracker().track_clip(read_frames(grid_dir / f"{clip}.mpg"), clip)
    assert track.found.all() and track.mesh.shape == (75, 478, 3) and np.isfinite(track.detection_score[0])
    err = np.linalg.norm(track.landmarks - ref, axis=-1)
    # measured (docs/real-data.md): mouth 1.9 px, inner lips 2.1, jaw 7.5 (the mesh's jaw lies inside
    # the dlib outline), all 3.4; the refined lips open as dlib's do: slope 0.93 (0.41 unrefined)
    assert err[:, 48:].mean() < 2.5 and err.mean() < 4.5, (err[:, 48:].mean(), err.mean())
    opening = track.landmarks[:, 66, 1] - track.landmarks[:, 62, 1]
    ref_opening = ref[:, 66, 1] - ref[:, 62, 1]
    slope = np.polyfit(ref_opening, opening, 1)[0]
    assert 0.8 < slope < 1.15 and np.corrcoef(opening, ref_opening)[0, 1] > 0.95, slope
