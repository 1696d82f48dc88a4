#!/usr/bin/env python
"""The whole system on the built-in synthetic speaker, as a script (same as ``talkinghead demo``).

    python examples/demo.py -o demo/            # default sizes: a few minutes on 2 cores
    python examples/demo.py -o demo/ --quick    # smoke-test sizes

Each step is one call of :mod:`talkinghead.system` (the demo itself is :mod:`talkinghead.demo`);
read those modules (or docs/guide.md) to run the steps one by one on your own corpus.
"""

import argparse
import logging
import sys

from talkinghead.demo import DemoSettings, demo
from talkinghead.evaluate import format_table


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("-o", "--output", default="talkinghead-demo", help="output directory")
    p.add_argument("--quick", action="store_true", help="tiny sizes (12 utterances, FBB-16, 3 epochs)")
    p.add_argument("--utterances", type=int, help="ARCTIC prompts to synthesise")
    p.add_argument("--epochs", type=int, help="maximum training epochs")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    kw = {k: v for k, v in (("utterances", args.utterances), ("epochs", args.epochs)) if v is not None}
    settings = (DemoSettings.quick() if args.quick else DemoSettings()).replace(seed=args.seed, **kw)
    summary = demo(args.output, settings)
    print(format_table(summary["metrics"]))
    print("timings (s):", summary["timings_s"])
    print(f"videos: {args.output}/demo.mp4" + (f", {args.output}/tts.mp4" if summary["tts_video"] else ""))
    print(f"report: {args.output}/{summary['report']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
