"""MediaPipe Face Mesh on the GRID clips against their dlib 68-point landmarks.

Usage::

    python examples/real_data/grid_tracking.py GRID_DIR

GRID_DIR holds ``<clip>.mpg`` and ``<clip>/frame_NNN.pts`` (dlib detector output, 1-based).  Prints,
with the refined (attention) model and without it, the mean point error per iBUG region in pixels
over all frames of all clips, and the slope and correlation of the inner-lip opening
(point 66 y - point 62 y) against dlib's (least squares over all frames).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from talkinghead.aam.landmarks import read_landmark_sequence
from talkinghead.corpus.trackers import MediaPipeTracker
from talkinghead.video import read_frames

REGIONS = {"jaw": range(0, 17), "brows": range(17, 27), "nose": range(27, 36), "eyes": range(36, 48),
           "outer lips": range(48, 60), "inner lips": range(60, 68), "all": range(0, 68)}


def main(grid_dir: Path) -> int:
    clips = sorted(grid_dir.glob("*.mpg"))
    for refine in (True, False):
        errs, ours, ref_open, cpu = [], [], [], 0.0
        lost = 0
        for c in clips:
            ref = read_landmark_sequence(grid_dir / c.stem)
            t0 = time.process_time()
            track = MediaPipeTracker(refine_landmarks=refine).track_clip(read_frames(c), str(c))
            cpu += time.process_time() - t0
            lost += int((~track.found).sum())
            errs.append(np.linalg.norm(track.landmarks - ref, axis=-1))
            ours.append(track.landmarks[:, 66, 1] - track.landmarks[:, 62, 1])
            ref_open.append(ref[:, 66, 1] - ref[:, 62, 1])
        e = np.concatenate(errs)
        o, r = np.concatenate(ours), np.concatenate(ref_open)
        slope = np.polyfit(r, o, 1)[0]
        print(f"refine_landmarks={refine}: {len(e)} frames of {len(clips)} clips, face lost in {lost}; "
              + ", ".join(f"{k} {e[:, list(v)].mean():.2f}" for k, v in REGIONS.items())
              + f" px; inner-lip opening slope {slope:.2f} (r = {np.corrcoef(r, o)[0, 1]:.3f}), "
              f"dlib range {r.min():.0f}..{r.max():.0f} px; {1000 * cpu / len(e):.0f} ms CPU per frame")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "tests/data/faces/grid")))
