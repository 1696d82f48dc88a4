"""Forced alignment of the GRID clips: word-boundary error and the mismatch threshold.

Usage::

    python examples/real_data/grid_alignment.py GRID_DIR

GRID_DIR holds GRID clips (``<name>.mpg``; each file name spells its sentence by the GRID grammar,
:func:`talkinghead.align.grid_transcript`) and, for some, a word alignment ``<name>.align`` (GRID
units of 1/25 ms).  Prints, per clip, the mismatch of its own transcript and of every other clip's
transcript (the calibration of :data:`talkinghead.align.DEFAULT_MAX_MISMATCH`), and, for the clips with a
``.align``, the mean absolute error of the word boundaries (every word's start and end) against it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from talkinghead.align import DEFAULT_MAX_MISMATCH, PocketsphinxAligner, grid_transcript, speech_samples
from talkinghead.errors import AlignmentError
from talkinghead.labels import read_alignment
from talkinghead.labels.alignment import scale_alignment

GRID_TIME_SCALE = 400  # 1/25 ms -> 100 ns


def word_boundary_errors(ours, reference) -> np.ndarray:
    """|start - start'| and |end - end'| of each word, in ms, words matched in order ``(2 W,)``."""
    ref = [s for s in reference.segments if s.phone.lower() not in ("sil", "sp")]
    got = list(ours.words)
    if [w.phone for w in got] != [w.phone.lower() for w in ref]:
        raise ValueError(f"word sequences differ: {[w.phone for w in got]} vs {[w.phone for w in ref]}")
    return np.array([abs(a.start - b.start) for a, b in zip(got, ref)]
                    + [abs(a.end - b.end) for a, b in zip(got, ref)]) / 1e4


def main(grid_dir: Path) -> int:
    clips = sorted(grid_dir.glob("*.mpg"))
    texts = {c: grid_transcript(c.name) for c in clips}
    aligner = PocketsphinxAligner(max_mismatch=None)
    audio = {c: speech_samples(c) for c in clips}
    right, wrong, failed = [], [], 0
    for c in clips:
        own = aligner.align(audio[c], texts[c].split(), c)
        right.append(own.mismatch)
        others = []
        for o in clips:
            if o == c:
                continue
            try:
                others.append(aligner.align(audio[c], texts[o].split(), c).mismatch)
            except AlignmentError:
                others.append(None)
                failed += 1
        wrong += [f for f in others if f is not None]
        best_wrong = min((f for f in others if f is not None), default=float("nan"))
        line = (f"{c.stem:16s} {texts[c]:30s} own mismatch {own.mismatch:5.1f}  best other {best_wrong:5.1f}  "
                f"no path {sum(f is None for f in others)}/{len(others)}  pauses {own.pauses}  cpu {own.cpu_s:.2f} s")
        ref_path = c.with_suffix(".align")
        if ref_path.exists():
            ref = scale_alignment(read_alignment(ref_path), GRID_TIME_SCALE)
            err = word_boundary_errors(own.alignment, ref)
            line += f"  word-boundary error mean {err.mean():.1f} ms, max {err.max():.0f} ms ({len(err)} boundaries)"
        print(line)
    right, wrong = np.array(right), np.array(wrong)
    n_wrong = len(wrong) + failed
    print(f"own transcripts: {len(right)}, mismatch min {right.min():.1f} mean {right.mean():.1f} max {right.max():.1f}")
    print(f"other transcripts: {n_wrong}, no alignment path {failed}; of the {len(wrong)} aligned: mismatch min "
          f"{wrong.min():.1f}, mean {wrong.mean():.1f}")
    thr = DEFAULT_MAX_MISMATCH
    print(f"threshold {thr:g}: own refused {int((right > thr).sum())}/{len(right)}, other accepted "
          f"{int((wrong <= thr).sum())}/{n_wrong}")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "tests/data/faces/grid")))
