#!/usr/bin/env python
"""Benchmark the renderer at 720x576 (same code as ``talkinghead bench render``).

    python examples/benchmarks/bench_render.py --frames 300

Prints milliseconds per frame for reconstruction (Eqs. 7-8), warp and composite, the whole
loop as ``N fps`` (no encoding), the same warp by scikit-image and menpo when installed (with
ratios), and the H.264 encoding rate measured separately.
"""

import sys

from talkinghead.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "render", *sys.argv[1:]]))
