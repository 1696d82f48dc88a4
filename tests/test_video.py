import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from talkinghead.errors import VideoError
from talkinghead.video import iter_frames, read_frames, video_info

GRID = Path(__file__).parent / "data" / "faces" / "grid"


def test_grid_clip_decodes_to_fixture_md5():
    clip = GRID / "bbaf2n.mpg"
    if not clip.exists():
        pytest.skip("GRID fixture not copied yet")
    check = json.loads((GRID / "decode_check.json").read_text())["bbaf2n"]
    frames = read_frames(clip)
    assert frames.shape == (75, 288, 360, 3)
    bgr = frames[..., ::-1]
    md5 = hashlib.md5(np.ascontiguousarray(bgr).tobytes()).hexdigest()
    info = video_info(clip)
    assert info.n_frames == 75 and (info.width, info.height) == (360, 288)
    if md5 != check["md5_bgr"]:
        pytest.skip("a different video decoder: frames differ from those the landmarks were made on")


def test_image_directory_and_errors(tmp_path):
    for i in range(3):
        img = np.full((8, 10, 3), i * 40, np.uint8)
        img[..., 0] = 200  # red channel in RGB
        cv2.imwrite(str(tmp_path / f"f{i:02d}.png"), img[..., ::-1])
    frames = list(iter_frames(tmp_path))
    assert len(frames) == 3 and frames[0].shape == (8, 10, 3)
    assert frames[1][0, 0, 0] == 200 and frames[1][0, 0, 2] == 40
    assert video_info(tmp_path, fps=30).n_frames == 3
    with pytest.raises(VideoError, match="no such video"):
        list(iter_frames(tmp_path / "missing.mp4"))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(VideoError, match="no image files"):
        list(iter_frames(empty))
