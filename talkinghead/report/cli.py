"""``talkinghead report RUN [RUN ...] [--corpus C] [-o report.html]``: the HTML report of a training run."""

from __future__ import annotations

import argparse
from pathlib import Path

from talkinghead._cliutil import int_range

EXAMPLES = """examples:
  talkinghead report run/ --corpus corpus/ -o report.html
  talkinghead report demo/run demo/hmm --metrics demo/metrics.json -o demo/report.html --backend opencv
"""


def register(subparsers) -> None:
    from talkinghead.report.plots import BACKENDS

    p = subparsers.add_parser(
        "report", help="an HTML report of a training run: metrics, curves, trajectories, key frames, videos",
        description="Writes one self-contained HTML page (images inlined, no network needed): the Table 3 "
        "metrics of the network and the frame-wise baselines with the paper's rows beside them, the training "
        "and validation curves, predicted against true trajectories of the first appearance dimensions and "
        "of the inner-lip opening for a test utterance, a strip of key frames (recorded | AAM resynthesis | "
        "network | baseline) and links to the videos beside the page (demo.mp4, tts.mp4).",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path, nargs="+", metavar="RUN",
                   help="run directory written by 'talkinghead train' or 'demo'; further runs on the same AAM "
                   "(another network, an HMM baseline) are shown as more systems")
    p.add_argument("--corpus", type=Path, help="corpus (default: the run's training corpus)")
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="the HTML file (default report.html in the first RUN)")
    p.add_argument("--metrics", type=Path, default=None,
                   help="metrics JSON of 'talkinghead evaluate -o' or demo's metrics.json (default: evaluate now)")
    p.add_argument("--split", choices=("train", "valid", "test"), default="test",
                   help="split evaluated and shown (default test)")
    p.add_argument("--utterance", default=None, help="utterance id shown (default: the longest of the split)")
    p.add_argument("--video", type=Path, action="append", default=None, metavar="FILE",
                   help="a video to link (repeatable; default: demo.mp4 and tts.mp4 beside the report)")
    p.add_argument("--backend", choices=("auto", *BACKENDS), default="auto",
                   help="plot drawing: matplotlib (plots extra), opencv, or auto = matplotlib when installed")
    p.add_argument("--dims", type=int_range(1, 20), default=3, help="appearance dimensions plotted (default 3)")
    p.add_argument("--key-frames", type=int_range(1, 12), default=4, help="rows of the key-frame strip (default 4)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_report)


def _report(args) -> int:
    from talkinghead.report.build import write_report

    run, *others = args.runs
    out = args.output if args.output is not None else run / "report.html"
    path = write_report(out, run, corpus=args.corpus, metrics=args.metrics, split=args.split,
                        utterance=args.utterance, videos=args.video, backend=args.backend, dims=args.dims,
                        n_key_frames=args.key_frames, others=others, progress=not args.no_progress)
    print(f"wrote {path} (open it in a browser; it needs no network)")
    return 0
