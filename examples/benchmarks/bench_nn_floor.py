"""How fast can a NumPy BLSTM time step be?  The per-step floor of synthesis, against torch.

``talkinghead bench nn`` times a whole synthesis pass of FBB-128 (one sequence of 250 frames).
This script splits it into what every implementation must do per frame and what is per pass:

* ours and torch's per-frame cost, from the slope of the pass time over T = 125, 250 and 500
  frames (the intercept is the per-pass work: weight layout, allocation, Python);
* the NumPy *floor* of one BLSTM layer-step (both directions): the recurrent products alone
  (2 x 256 KB of W_hh streamed from cache), one numpy ufunc call on the step's small blocks,
  and the bare Python loop — measured one by one, in this process.

A step of our loop is the two products plus eight ufunc calls plus the loop; torch (oneDNN's
fused RNN kernel) does the whole step in one compiled call.  Run:

    python examples/benchmarks/bench_nn_floor.py [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from talkinghead._cliutil import int_range
from talkinghead.threads import set_blas_threads


def best_us(fn, n: int = 2000, rounds: int = 9) -> float:
    """Best-of-``rounds`` mean time of ``fn`` over ``n`` calls, in microseconds."""
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        out.append((time.perf_counter() - t0) / n * 1e6)
    return min(out)


def pass_slopes(threads: int, repeats: int = 15) -> dict:
    """Per-frame and per-pass cost of a synthesis pass, ours and (if installed) torch's, timed in
    alternating blocks as ``talkinghead bench nn`` does (:func:`talkinghead.nn.bench.interleaved_samples`)."""
    from talkinghead.nn import Network
    from talkinghead.nn.bench import interleaved_samples, without_onednn

    net = Network.from_topology("FBB", 123, 128, 87, seed=0, dtype=np.float32)
    rng = np.random.default_rng(0)
    xs = {T: rng.standard_normal((T, 123)).astype(np.float32) for T in (125, 250, 500)}
    cases = {"ours": {T: (lambda x=x: net.predict([x])) for T, x in xs.items()}}
    try:
        import torch

        from talkinghead.nn.interop import to_torch

        torch.set_num_threads(threads)
        module = to_torch(net).eval()

        def torch_pass(x):
            with torch.no_grad():
                return module(torch.from_numpy(x[:, None, :]))

        cases["torch"] = {T: (lambda x=x: torch_pass(x)) for T, x in xs.items()}
        cases["torch ATen"] = {T: without_onednn(torch, lambda x=x: torch_pass(x)) for T, x in xs.items()}
    except ImportError:
        pass
    out = {}
    for who, d in interleaved_samples(cases, repeats).items():
        best = {T: min(v) for T, v in d.items()}
        slope = (best[500] - best[125]) / 375
        out[who] = {"per_frame_us": slope * 1e6, "per_pass_ms": (best[125] - 125 * slope) * 1e3,
                    "T250_ms": statistics.median(d[250]) * 1e3}
    return out


def step_floor() -> dict:
    """The parts of one fused BLSTM layer-step (K = 2 directions, B = 1, H = 128), timed alone."""
    H, K = 128, 2
    rng = np.random.default_rng(0)
    W = (0.1 * rng.standard_normal((K, H, 4 * H))).astype(np.float32)      # 2 x 256 KB
    h = rng.standard_normal((K, H)).astype(np.float32)
    r = np.empty((K, 4 * H), np.float32)
    a = rng.standard_normal((4, K, 1, H)).astype(np.float32)
    b = np.empty_like(a)
    c = rng.standard_normal((K, 1, H)).astype(np.float32)
    one = np.ones_like(c)                    # (a product that stays finite and normal)
    h0, h1, W0, W1, r0, r1 = h[0], h[1], W[0], W[1], r[0], r[1]

    def products():
        np.matmul(h0, W0, r0)
        np.matmul(h1, W1, r1)

    rows = range(250)

    def loop():
        for _ in rows:
            pass

    return {
        "one recurrent product (1 gemv, 256 KB)": best_us(lambda: np.matmul(h0, W0, r0)),
        "recurrent products (2 gemv)": best_us(products),
        "one ufunc call, 1024 elements (np.tanh)": best_us(lambda: np.tanh(a, b)),
        "one ufunc call, 256 elements (np.multiply)": best_us(lambda: np.multiply(c, one, c)),
        "empty Python loop, per step": best_us(loop, n=200) / 250,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int_range(1), default=1, help="BLAS / torch threads (default 1)")
    args = parser.parse_args(argv)
    set_blas_threads(args.threads)
    floor = step_floor()
    for name, us in floor.items():
        print(f"{name:<45}{us:8.2f} us")
    tanh_us = floor["one ufunc call, 1024 elements (np.tanh)"]
    mul_us = floor["one ufunc call, 256 elements (np.multiply)"]
    ours_floor = floor["recurrent products (2 gemv)"] + 2 * tanh_us + 6 * mul_us + floor["empty Python loop, per step"]
    print(f"{'floor of a NumPy layer-step (2 gemv + 8 calls)':<45}{ours_floor:8.2f} us")
    print()
    for who, d in pass_slopes(args.threads).items():
        print(f"{who:<12} per frame {d['per_frame_us']:6.2f} us (2 BLSTM layer-steps + GEMM rows), "
              f"per pass {d['per_pass_ms']:5.2f} ms, T = 250: {d['T250_ms']:6.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
