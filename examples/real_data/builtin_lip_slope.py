"""The tracker's inner-lip opening against the exact landmarks of the built-in speaker.

Usage::

    talkinghead corpus synth -o paper100 --utterances 100 --preset paper
    python examples/real_data/builtin_lip_slope.py paper100 [N]

Tracks the first N utterances' videos (default 3) with MediaPipe, refined and unrefined, and fits
the least-squares slope of the tracked inner-lip opening (point 66 y - point 62 y) against the
exact one stored in ``truth/<id>.npz`` (the rendered face's own landmarks).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from talkinghead.corpus.format import Corpus
from talkinghead.corpus.trackers import MediaPipeTracker


def main(root: Path, n: int) -> int:
    c = Corpus.open(root)
    utts = c.utterances[:n]
    for refine in (True, False):
        got, want, err = [], [], []
        for u in utts:
            truth = np.load(root / u.extra["truth"])["landmarks"]
            lm = MediaPipeTracker(refine_landmarks=refine).track_clip(u.iter_frames(), u.id).landmarks
            got.append(lm[:, 66, 1] - lm[:, 62, 1])
            want.append(truth[:, 66, 1] - truth[:, 62, 1])
            err.append(np.linalg.norm(lm - truth, axis=-1))
        g, w, e = np.concatenate(got), np.concatenate(want), np.concatenate(err)
        print(f"refine_landmarks={refine}: {len(g)} frames of {len(utts)} utterances; inner-lip opening slope "
              f"{np.polyfit(w, g, 1)[0]:.2f} (r = {np.corrcoef(w, g)[0, 1]:.3f}); opening {w.max():.1f} px read as "
              f"{g[np.argmax(w)]:.1f}; mean point error {e.mean():.2f} px (mouth {e[:, 48:].mean():.2f}, jaw "
              f"{e[:, :17].mean():.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 3))
