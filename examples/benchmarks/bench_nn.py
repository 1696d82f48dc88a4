#!/usr/bin/env python
"""Benchmark the NumPy FBB-128 network against torch on the CPU (same code as ``talkinghead bench nn``).

    python examples/benchmarks/bench_nn.py --repeats 5 --json nn_bench.json

Prints the median time of a training step (16 sequences x 150 frames, forward + backward +
momentum-SGD update) and of a synthesis pass (1 x 250 frames), ours and torch's, their ratio,
and the GFLOP/s of the matrix products against this machine's float32 matmul peak.
"""

import sys

from talkinghead.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "nn", *sys.argv[1:]]))
