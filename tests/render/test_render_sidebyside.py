import numpy as np
import pytest

from talkinghead.errors import RenderError
from talkinghead.render.sidebyside import caption_bar, compose_panels, side_by_side


def test_compose_panels_layout_and_captions():
    a = np.full((40, 30, 3), 50, np.uint8)
    b = np.full((20, 30, 3), 200, np.uint8)  # half height: scaled up to 40 x 60
    out = compose_panels([a, b], ["truth", "pred"], gap=4, bar=16)
    assert out.shape == (56, 30 + 4 + 60, 3)
    assert np.all(out[16:, :30] == 50) and np.all(out[16:, 34:] == 200) and np.all(out[:, 30:34] == 0)
    bar = out[:16, :30]
    assert bar.max() > 200  # white text drawn on the black bar
    assert not np.array_equal(caption_bar("truth", 30, 16), caption_bar("pred", 30, 16))
    assert caption_bar("", 30, 16).max() == 0


def test_side_by_side_streams_and_length_mismatch():
    s1 = [np.full((10, 10, 3), i, np.uint8) for i in range(5)]
    s2 = [np.full((10, 10, 3), 100 + i, np.uint8) for i in range(5)]
    frames = list(side_by_side([s1, s2], ["a", "b"], bar=0, gap=0))
    assert len(frames) == 5 and frames[3].shape == (10, 20, 3)
    assert frames[3][0, 0, 0] == 3 and frames[3][0, 15, 0] == 103
    with pytest.raises(RenderError, match="b ended after 3 frames"):
        list(side_by_side([s1, s2[:3]], ["a", "b"]))
    with pytest.raises(RenderError, match="2 captions for 1"):
        compose_panels([s1[0]], ["a", "b"])


def test_frame_grid_and_face_crop():
    from talkinghead.render.figures import face_crop, frame_grid

    rows = [[np.full((20, 30, 3), 10 * (r + 1), np.uint8) for _ in range(3)] for r in range(2)]
    g = frame_grid(rows, ["a", "b"], ["t=0", "t=1", "t=2"], height=20, gap=2)
    assert g.shape == (2 * (24 + 20) + 2, 3 * 30 + 2 * 2, 3)
    assert np.all(g[24:44, :30] == 10) and np.all(g[44 + 2 + 24:, :30] == 20)
    with pytest.raises(RenderError, match="1 row captions for 2 rows"):
        frame_grid(rows, ["a"])
    frame = np.zeros((100, 100, 3), np.uint8)
    crop = face_crop(frame, np.array([[20.0, 30.0], [60.0, 70.0]]), margin=0.25)
    assert crop.shape[:2] == (61, 61)
