#!/usr/bin/env python
"""AAM benchmark (same as ``talkinghead bench aam``): warp + projection frames/s and AAM build
time / peak memory at 720x576, with menpo / menpofit / scikit-image as peers when installed.

    python examples/benchmarks/bench_aam.py --warp-frames 1000 --frames 2000
    python examples/benchmarks/bench_aam.py --warp-frames 0 --frames 20000 --methods em --peer-build-frames 0
"""

import sys

from talkinghead.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "aam", *sys.argv[1:]]))
