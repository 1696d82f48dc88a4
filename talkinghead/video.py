"""Video input/output shared by the whole package.

Reading uses OpenCV's ``cv2.VideoCapture`` (the decoder the GRID landmark
fixtures were made with, so decoded frames match their landmarks), and yields
RGB ``uint8`` frames ``(H, W, 3)`` — BGR exists only inside this module.
A directory of images (sorted by name) is accepted wherever a video is.
Writing (mp4 with audio, GIF, PNG frames) lives here too (see ``write_video``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from talkinghead.errors import VideoError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".pgm", ".tif", ".tiff")


@dataclass(frozen=True)
class VideoInfo:
    """Frame count, rate and size of a video or image directory."""

    n_frames: int
    fps: float
    width: int
    height: int


def _image_files(directory: Path) -> list[Path]:
    files = sorted(p for p in directory.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise VideoError(f"{directory}: directory holds no image files ({', '.join(IMAGE_SUFFIXES)})")
    return files


def read_image(path) -> np.ndarray:
    """Read one image file as RGB uint8 ``(H, W, 3)`` (grey images are expanded to 3 channels)."""
    path = Path(path)
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise VideoError(f"{path}: cannot read image (missing file or unsupported format)")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def video_info(path, fps: float = 25.0) -> VideoInfo:
    """Frame count, fps and size of ``path`` (a video file or a directory of images).

    For an image directory the rate is the ``fps`` argument.  The frame count of a
    video is counted by decoding (container headers are often wrong for MPEG-1).
    """
    path = Path(path)
    if path.is_dir():
        files = _image_files(path)
        h, w = read_image(files[0]).shape[:2]
        return VideoInfo(len(files), float(fps), w, h)
    cap = _open(path)
    try:
        rate = cap.get(cv2.CAP_PROP_FPS) or fps
        w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        n = 0
        while cap.grab():
            n += 1
    finally:
        cap.release()
    return VideoInfo(n, float(rate), w, h)


def _open(path: Path) -> "cv2.VideoCapture":
    if not path.exists():
        raise VideoError(f"{path}: no such video file")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise VideoError(f"{path}: cannot open video (unsupported container or codec)")
    return cap


def iter_frames(path) -> Iterator[np.ndarray]:
    """Yield the frames of a video file or image directory as RGB uint8 ``(H, W, 3)``.

    Streams: only one frame is in memory at a time.
    """
    path = Path(path)
    if path.is_dir():
        for f in _image_files(path):
            yield read_image(f)
        return
    cap = _open(path)
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    finally:
        cap.release()


def read_frames(path, max_frames: int | None = None) -> np.ndarray:
    """All frames (or the first ``max_frames``) of a video as one array ``(T, H, W, 3)`` uint8."""
    frames = []
    for i, f in enumerate(iter_frames(path)):
        if max_frames is not None and i >= max_frames:
            break
        frames.append(f)
    if not frames:
        raise VideoError(f"{path}: video has no decodable frames")
    return np.stack(frames)
