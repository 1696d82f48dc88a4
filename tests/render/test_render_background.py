from pathlib import Path

import numpy as np
import pytest

from talkinghead.errors import LandmarkError, RenderError
from talkinghead.render.background import (
    Background,
    background_indices,
    loop_indices,
    motion_energy,
    pingpong_indices,
    stillest_segment,
)

GRID = Path(__file__).parents[1] / "data" / "faces" / "grid"


def test_pingpong_turns_smoothly():
    idx = pingpong_indices(12, 4)
    np.testing.assert_array_equal(idx, [0, 1, 2, 3, 2, 1, 0, 1, 2, 3, 2, 1])
    assert np.all(np.abs(np.diff(pingpong_indices(200, 7, start=3))) == 1)
    assert np.all(pingpong_indices(5, 1) == 0)
    np.testing.assert_array_equal(loop_indices(5, 3), [0, 1, 2, 0, 1])


def test_stillest_segment_finds_the_calm_window():
    rng = np.random.default_rng(0)
    lm = np.cumsum(rng.normal(0, 2.0, (60, 5, 2)), axis=0)
    lm[30:45] = lm[30]  # no motion at all in frames 30..44
    assert stillest_segment(lm, 15) == 30
    assert motion_energy(lm).shape == (59,)
    np.testing.assert_array_equal(background_indices(15, 60, "auto", lm), np.arange(30, 45))
    # too short a background: auto falls back to ping-pong
    np.testing.assert_array_equal(background_indices(100, 60, "auto", lm), pingpong_indices(100, 60))
    with pytest.raises(RenderError, match="does not fit"):
        background_indices(100, 60, "segment", lm)
    with pytest.raises(RenderError, match="unknown background selection"):
        background_indices(10, 60, "shuffle", lm)


def test_background_validation_errors():
    frames = np.zeros((3, 10, 12, 3), np.uint8)
    with pytest.raises(LandmarkError, match="no landmarks"):
        Background(frames, None)
    with pytest.raises(LandmarkError, match="3 frames but 2 landmark"):
        Background(frames, np.zeros((2, 68, 2)))
    bad = np.zeros((3, 68, 2))
    bad[1, 5, 0] = np.nan
    with pytest.raises(LandmarkError, match="frame 1"):
        Background(frames, bad)
    with pytest.raises(RenderError, match="RGB uint8"):
        Background(frames.astype(np.float32), np.zeros((3, 68, 2)))
    still = Background(frames[0], np.ones((68, 2)))
    assert still.n_frames == 1 and still.size == (10, 12)


def test_load_grid_clip_with_landmarks_beside(tmp_path):
    clip = GRID / "bbaf2n.mpg"
    if not clip.exists():
        pytest.skip("GRID fixture missing")
    bg = Background.load(clip, max_frames=10)
    assert bg.frames.shape == (10, 288, 360, 3) and bg.landmarks.shape == (10, 68, 2)
    assert bg.fps == 25.0
    # a copy of the video without landmarks beside it is refused, naming the file
    import shutil

    lonely = tmp_path / "clip.mpg"
    shutil.copy(clip, lonely)
    with pytest.raises(LandmarkError, match="no landmarks") as exc:
        Background.load(lonely, max_frames=2)
    assert "clip.mpg" in str(exc.value)
