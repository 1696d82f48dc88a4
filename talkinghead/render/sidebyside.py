"""Side-by-side videos (ground truth | prediction | other system) with captions, for inspection
and A/B listening-and-viewing tests.

:func:`side_by_side` combines several frame streams of the same length; each panel is scaled to
a common height (aspect ratio kept) and gets a caption bar above it.  Pure functions on RGB uint8
frames; writing is :func:`talkinghead.video.write_video`.
"""

from __future__ import annotations

from typing import Iterable, Iterator, Sequence

import cv2
import numpy as np

from talkinghead.errors import RenderError

FONT = cv2.FONT_HERSHEY_SIMPLEX


def caption_bar(text: str, width: int, height: int = 24, fg=(255, 255, 255), bg=(0, 0, 0)) -> np.ndarray:
    """A ``(height, width, 3)`` RGB uint8 bar with ``text`` centred (shrunk to fit the width)."""
    bar = np.empty((height, width, 3), np.uint8)
    bar[...] = bg
    if not text:
        return bar
    scale = height / 40.0
    thickness = max(1, int(round(height / 24)))
    (tw, th), base = cv2.getTextSize(text, FONT, scale, thickness)
    if tw > width - 4:
        scale *= (width - 4) / tw
        (tw, th), base = cv2.getTextSize(text, FONT, scale, thickness)
    org = ((width - tw) // 2, (height + th) // 2)
    cv2.putText(bar, text, org, FONT, scale, tuple(int(c) for c in fg), thickness, cv2.LINE_AA)
    return bar


def fit_height(frame: np.ndarray, height: int) -> np.ndarray:
    """Scale ``frame`` ``(h, w, 3)`` to ``height`` rows keeping its aspect ratio (area filter when shrinking)."""
    h, w = frame.shape[:2]
    if h == height:
        return frame
    new_w = max(1, int(round(w * height / h)))
    interp = cv2.INTER_AREA if height < h else cv2.INTER_LINEAR
    return cv2.resize(frame, (new_w, height), interpolation=interp)


def compose_panels(frames: Sequence[np.ndarray], captions: Sequence[str] | None = None, height: int | None = None,
                   gap: int = 4, bar: int = 24) -> np.ndarray:
    """One frame: ``frames`` side by side at a common ``height`` (default: the tallest), each under
    its caption; ``gap`` black pixels between panels.  Output ``(bar + height, W_total, 3)`` uint8."""
    if not frames:
        raise RenderError("side by side needs at least one panel")
    for i, f in enumerate(frames):
        if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
            raise RenderError(f"panel {i}: expected RGB uint8 (H, W, 3), got {f.dtype} {f.shape}")
    if captions is not None and len(captions) != len(frames):
        raise RenderError(f"{len(captions)} captions for {len(frames)} panels")
    height = height or max(f.shape[0] for f in frames)
    panels = []
    for i, f in enumerate(frames):
        p = fit_height(f, height)
        if bar > 0:
            p = np.concatenate([caption_bar(captions[i] if captions else "", p.shape[1], bar), p], axis=0)
        panels.append(p)
        if gap and i < len(frames) - 1:
            panels.append(np.zeros((p.shape[0], gap, 3), np.uint8))
    return np.concatenate(panels, axis=1)


def side_by_side(streams: Sequence[Iterable[np.ndarray]], captions: Sequence[str] | None = None,
                 height: int | None = None, gap: int = 4, bar: int = 24) -> Iterator[np.ndarray]:
    """Yield combined frames from several frame streams (ground truth, prediction, ...).

    All streams must have the same number of frames (a :class:`RenderError` names the shorter
    one).  The output size is fixed by the first frames and an even width/height is not forced
    (:func:`talkinghead.video.write_video` pads if needed).
    """
    iters = [iter(s) for s in streams]
    t = 0
    while True:
        row = []
        for i, it in enumerate(iters):
            try:
                row.append(next(it))
            except StopIteration:
                row.append(None)
        done = [r is None for r in row]
        if all(done):
            return
        if any(done):
            short = [captions[i] if captions else f"stream {i}" for i, d in enumerate(done) if d]
            raise RenderError(f"side by side: {', '.join(short)} ended after {t} frames but the others go on")
        yield compose_panels(row, captions, height, gap, bar)
        t += 1
