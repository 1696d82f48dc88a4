#!/usr/bin/env python
"""AAM benchmark (same as ``talkinghead bench aam``): warp + projection frames/s and AAM build
time / peak memory at 720x576, with menpo / menpofit / scikit-image as peers when installed.

    python examples/benchmarks/bench_aam.py --warp-frames 1000 --frames 2000
    python examples/benchmarks/bench_aam.py --warp-frames 0 --frames 20000 --methods em --peer-build-frames 0
"""

import argparse
import sys

from talkinghead.aam import bench

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=bench.__doc__.splitlines()[0])
    bench.add_arguments(parser)
    sys.exit(bench.run(parser.parse_args()))
