"""Time a training step and a synthesis pass of the paper's FBB-128 network, against torch on the CPU.

``talkinghead bench nn`` (and ``examples/benchmarks/bench_nn.py``) measure, in one process:

(a) a training step — ``net.loss_and_grad`` (forward + BPTT backward) on a minibatch of 16
    sequences of 150 frames, then a ``MomentumSGD`` update — exactly what :class:`Trainer` does;
(b) synthesis — ``net.predict`` of one sequence of 250 frames (10 s of video at 25 fps);

and the same two things in torch (the network copied with ``talkinghead.nn.interop.to_torch``,
so both compute the same function; the outputs are compared).  Each time is the median of
``--repeats`` runs after one warm-up run.  Throughput is given in GFLOP/s of the *matrix
products only*, counted analytically (see :func:`gemm_flops_forward`), next to the float32
matrix-multiply peak of this machine measured with a large square ``numpy`` product.
"""

from __future__ import annotations

import logging
import os
import platform
import statistics
import time
from typing import Callable

import numpy as np

from talkinghead._cliutil import int_range
from talkinghead.errors import MissingDependencyError, NetworkError
from talkinghead.threads import get_blas_threads, set_blas_threads

log = logging.getLogger(__name__)

__all__ = [
    "gemm_flops_forward",
    "gemm_flops_train_step",
    "layer_dims",
    "set_blas_threads",
    "get_blas_threads",
    "median_time",
    "effective_rounds",
    "interleaved_samples",
    "interleaved_median_times",
    "without_onednn",
    "matmul_peak_gflops",
    "run_benchmark",
    "format_report",
    "add_arguments",
    "run",
]


# ---------------------------------------------------------------------------
# FLOP counting
# ---------------------------------------------------------------------------


def layer_dims(config: dict) -> list[tuple[str, int, int]]:
    """``(kind, D_in, H)`` for each layer of a network config, output layer last as ``("O", D, n_out)``.

    ``H`` is the per-direction width; a ``B`` layer outputs ``2H``.
    """
    topo = config["topology"]
    hidden = config["n_hidden"]
    hidden = [hidden] * len(topo) if isinstance(hidden, int) else list(hidden)
    if len(hidden) != len(topo):
        raise NetworkError(f"n_hidden {hidden} does not give one width per layer of {topo!r}")
    out, d = [], int(config["n_in"])
    for kind, h in zip(topo, hidden):
        out.append((kind, d, int(h)))
        d = 2 * h if kind == "B" else h
    out.append(("O", d, int(config["n_out"])))
    return out


def gemm_flops_forward(config: dict, n_frames: int) -> int:
    """Floating-point operations of the matrix products of one forward pass over ``n_frames`` = T·B frames.

    A product of an (N, D) by a (D, H) matrix costs 2·N·D·H (one multiply and one add per term).
    Per frame: a dense layer (F, output) 2·D·H; an LSTM direction 2·D·4H for the input projection
    plus 2·H·4H for the recurrent product (four gates, Eqs. 3–6 of the paper / Graves 2012); a
    BLSTM layer two directions.  Element-wise work (gate nonlinearities, cell update, bias) is not
    counted, so the GFLOP/s figures are GEMM throughput, a lower bound on the work done.
    """
    per_frame = 0
    for kind, d, h in layer_dims(config):
        if kind in ("F", "O"):
            per_frame += 2 * d * h
        elif kind in ("L", "B"):
            per_dir = 2 * d * 4 * h + 2 * h * 4 * h
            per_frame += per_dir * (2 if kind == "B" else 1)
        else:
            raise NetworkError(f"unknown layer kind {kind!r} in topology {config['topology']!r}")
    return per_frame * int(n_frames)


def gemm_flops_train_step(config: dict, n_frames: int) -> int:
    """GEMM FLOPs of forward + backward: 3 × forward.

    Every forward product ``Y = X W`` has two backward products of the same size,
    ``dX = dY Wᵀ`` and ``dW = Xᵀ dY`` (for the recurrent products summed over time).
    The first layer's ``dX`` is counted too, although a caller may not need it.
    The optimiser update is O(P) and not counted.
    """
    return 3 * gemm_flops_forward(config, n_frames)


# ---------------------------------------------------------------------------
# Timing helpers
# ---------------------------------------------------------------------------


def median_time(fn: Callable[[], object], repeats: int, warmup: int = 1) -> tuple[float, list[float]]:
    """Run ``fn`` ``warmup`` times untimed, then ``repeats`` times; return (median seconds, all times)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


ROUNDS = 3          # rounds of alternating blocks in interleaved_samples
SETTLE_S = 0.25     # seconds of untimed calls at the start of each block


def effective_rounds(rounds: int, repeats: int) -> int:
    """The rounds :func:`interleaved_samples` really runs: no more than there are timed runs."""
    return max(1, min(int(rounds), max(1, int(repeats))))


def interleaved_samples(cases: dict[str, dict[str, Callable[[], object]]], repeats: int,
                        warmup: int = 1, rounds: int = ROUNDS,
                        settle: float = SETTLE_S) -> dict[str, dict[str, list[float]]]:
    """Seconds of each run of each ``cases[who][case]`` callable, timed in alternating **blocks**.

    The ``repeats`` timed runs of each case are split over ``rounds`` rounds; in every round each
    implementation (``who``) runs one block: untimed calls of its cases (at least ``warmup`` of
    each, and for at least ``settle`` seconds in all), then its share of timed calls.
    Alternating blocks spreads a change of machine load over both implementations, so their
    ratio stays meaningful.  Blocks, and the settling calls, are needed because with more than
    one thread the *other* library's idle workers keep spinning for ~0.1 s after its last call:
    timed call by call, turn about, torch's FBB-128 synthesis pass took 17.7 ms right after ours
    against 6.4 ms alone (2 threads), and its first call after ours 60–120 ms.
    """
    rounds = effective_rounds(rounds, repeats)
    shares = [len(range(r, max(1, int(repeats)), rounds)) for r in range(rounds)]
    samples = {who: {case: [] for case in fns} for who, fns in cases.items()}
    for share in shares:
        for who, fns in cases.items():
            t_end = time.perf_counter() + float(settle)
            n = 0
            while n < int(warmup) or time.perf_counter() < t_end:
                for fn in fns.values():
                    fn()
                n += 1
            for case, fn in fns.items():
                for _ in range(share):
                    t0 = time.perf_counter()
                    fn()
                    samples[who][case].append(time.perf_counter() - t0)
    return samples


def interleaved_median_times(cases: dict[str, dict[str, Callable[[], object]]], repeats: int,
                             warmup: int = 1, rounds: int = ROUNDS,
                             settle: float = SETTLE_S) -> dict[str, dict[str, float]]:
    """Median seconds of each case of :func:`interleaved_samples` (same arguments)."""
    samples = interleaved_samples(cases, repeats, warmup, rounds, settle)
    return {who: {case: statistics.median(ts) for case, ts in d.items()} for who, d in samples.items()}


def without_onednn(torch, fn: Callable[[], object]) -> Callable[[], object]:
    """``fn`` run with torch's oneDNN (mkldnn) kernels switched off: its own ATen per-step LSTM."""
    def run():
        before = torch.backends.mkldnn.enabled
        torch.backends.mkldnn.enabled = False
        try:
            return fn()
        finally:
            torch.backends.mkldnn.enabled = before
    return run


def _loadavg() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def matmul_peak_gflops(n: int = 2048, repeats: int = 5, dtype=np.float32) -> float:
    """Measured float32 GEMM throughput of numpy's BLAS: median time of an (n, n) @ (n, n) product, 2n³ FLOPs."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((n, n)).astype(dtype)
    b = rng.standard_normal((n, n)).astype(dtype)
    c = np.empty((n, n), dtype=dtype)
    t, _ = median_time(lambda: np.matmul(a, b, out=c), repeats)
    return 2.0 * n ** 3 / t / 1e9


# ---------------------------------------------------------------------------
# The benchmark
# ---------------------------------------------------------------------------


def _torch_case(net, xs, ys, x_synth, lr, momentum, threads):
    """Build the torch twin of ``net`` and closures for its training step and synthesis pass."""
    try:
        import torch
    except ImportError:  # pragma: no cover - depends on the environment
        raise MissingDependencyError("torch", "the torch comparison of the nn benchmark", "pip install torch")
    from talkinghead.nn import interop

    previous_threads = torch.get_num_threads()
    torch.set_num_threads(int(threads))
    module = interop.to_torch(net)
    module.train()
    tdt = getattr(torch, np.dtype(net.dtype).name)
    X = torch.from_numpy(np.stack(xs, axis=1)).to(tdt)       # (T, B, n_in): equal lengths, no padding
    Y = torch.from_numpy(np.stack(ys, axis=1)).to(tdt)
    Xs = torch.from_numpy(x_synth[:, None, :]).to(tdt)       # (T, 1, n_in)
    opt = torch.optim.SGD(module.parameters(), lr=lr, momentum=momentum)

    def train_step():
        opt.zero_grad(set_to_none=False)
        out = module(X)
        loss = 0.5 * ((out - Y) ** 2).sum()                   # Eq. 10, summed like ours
        loss.backward()
        opt.step()
        return float(loss.detach())

    def synth():
        with torch.no_grad():
            return module(Xs)

    def outputs(xb):
        with torch.no_grad():
            return module(torch.from_numpy(xb).to(tdt)).numpy()

    return {"train_step": train_step, "synth": synth, "outputs": outputs, "version": torch.__version__,
            "aten": {"train_step": without_onednn(torch, train_step), "synth": without_onednn(torch, synth)},
            "mkldnn": bool(torch.backends.mkldnn.is_available()),
            "threads": torch.get_num_threads(), "restore": lambda: torch.set_num_threads(previous_threads)}


def run_benchmark(topology: str = "FBB", n_in: int = 123, n_hidden=128, n_out: int = 87, batch: int = 16,
                  frames: int = 150, synth_frames: int = 250, repeats: int = 5, threads: int | None = None,
                  dtype=np.float32, seed: int = 0, use_torch: bool = True, peak_size: int = 2048) -> dict:
    """Measure (a) a training step and (b) a synthesis pass, ours and (if available) torch's.

    Returns a JSON-serialisable dict of sizes, FLOP counts, median times (s), GFLOP/s, ratios
    ours/torch and the largest output difference between the two implementations.
    The BLAS thread count is set to ``threads`` for the measurement and restored afterwards.
    """
    threads = int(threads or os.cpu_count() or 1)
    before = get_blas_threads()
    blas_set = set_blas_threads(threads)
    try:
        return _measure(topology, n_in, n_hidden, n_out, batch, frames, synth_frames, repeats, threads, blas_set,
                        dtype, seed, use_torch, peak_size)
    finally:
        if before is not None:
            set_blas_threads(before)


def _measure(topology, n_in, n_hidden, n_out, batch, frames, synth_frames, repeats, threads, blas_set, dtype,
             seed, use_torch, peak_size) -> dict:
    from talkinghead.nn import Network
    from talkinghead.nn.optim import MomentumSGD

    rng = np.random.default_rng(seed)
    net = Network.from_topology(topology, n_in=n_in, n_hidden=n_hidden, n_out=n_out, seed=seed, dtype=dtype)
    xs = [rng.standard_normal((frames, n_in)).astype(dtype) for _ in range(batch)]
    ys = [rng.standard_normal((frames, n_out)).astype(dtype) for _ in range(batch)]
    x_synth = rng.standard_normal((synth_frames, n_in)).astype(dtype)
    lr, momentum = 1e-6, 0.9

    res = {
        "network": dict(net.config),
        "n_params": int(net.n_params),
        "batch": batch, "frames": frames, "synth_frames": synth_frames,
        "repeats": repeats, "rounds": effective_rounds(ROUNDS, repeats), "settle_s": SETTLE_S, "threads": threads, "blas_threads_set": blas_set,
        "numpy": np.__version__, "machine": platform.machine(), "cpu_count": os.cpu_count(),
        "flops": {"train_step": gemm_flops_train_step(net.config, batch * frames),
                  "synth": gemm_flops_forward(net.config, synth_frames)},
    }
    res["matmul_peak_gflops"] = matmul_peak_gflops(peak_size, repeats=max(3, repeats), dtype=dtype)

    # torch twin first (from the untouched initial weights), so both start from the same function
    twin = None
    if use_torch:
        try:
            twin = _torch_case(net, xs, ys, x_synth, lr, momentum, threads)
        except (MissingDependencyError, ImportError, AttributeError) as exc:
            log.warning("torch comparison skipped: %s", exc)
            res["torch_skipped"] = str(exc)
    if twin is not None:
        xb = np.stack(xs, axis=1)
        ours_y = np.stack(net.predict(xs), axis=1)
        res["max_abs_output_diff"] = float(np.max(np.abs(ours_y - twin["outputs"](xb))))
        res["torch"] = twin["version"]
        res["torch_threads"] = twin["threads"]

    opt = MomentumSGD(lr, momentum)

    def ours_train_step():
        E, _ = net.loss_and_grad(xs, ys)
        opt.step(net.flat, net.grad)
        return E

    def ours_synth():
        return net.predict([x_synth])

    cases = {"ours": {"train_step": ours_train_step, "synth": ours_synth}}
    if twin is not None:
        cases["torch"] = {"train_step": twin["train_step"], "synth": twin["synth"]}
        res["torch_mkldnn"] = twin["mkldnn"]
        if twin["mkldnn"]:             # a second peer: the same torch without its oneDNN kernels
            cases["torch_aten"] = twin["aten"]
    res["loadavg_before"] = _loadavg()
    try:
        times = interleaved_median_times(cases, repeats)
    finally:
        if twin is not None:
            twin["restore"]()
    res["loadavg_after"] = _loadavg()
    times.setdefault("torch", {})
    res["seconds"] = times
    res["gflops"] = {who: {case: res["flops"][case] / t / 1e9 for case, t in d.items()} for who, d in times.items()}
    res["ratio"] = {case: times["ours"][case] / times["torch"][case] for case in times["torch"]}
    if "torch_aten" in times:
        res["ratio_aten"] = {case: times["ours"][case] / times["torch_aten"][case] for case in times["torch_aten"]}
    return res


def format_report(res: dict) -> str:
    """A plain-text table of :func:`run_benchmark` results."""
    cfg = res["network"]
    hid = cfg["n_hidden"]
    lines = [
        f"talkinghead bench nn: {cfg['topology']}, n_hidden {hid}, in {cfg['n_in']}, out {cfg['n_out']}, "
        f"{cfg.get('dtype', 'float32')}, {res['n_params']} parameters, {res['threads']} threads "
        f"(numpy {res['numpy']}" + (f", torch {res['torch']}" if "torch" in res else "") + ")",
        f"float32 matmul peak (numpy, 2n^3 FLOPs of a large square product): {res['matmul_peak_gflops']:.1f} GFLOP/s",
        "",
        f"{'case':<28}{'ours ms':>10}{'torch ms':>10}{'ours/torch':>12}{'ours GF/s':>11}{'torch GF/s':>12}"
        f"{'GEMM GFLOP':>12}" + (f"{'ATen ms':>10}{'ours/ATen':>11}" if "ratio_aten" in res else ""),
    ]
    names = {"train_step": f"train step ({res['batch']} x {res['frames']})",
             "synth": f"synthesis (1 x {res['synth_frames']})"}
    for case, label in names.items():
        t_o = res["seconds"]["ours"][case]
        t_t = res["seconds"]["torch"].get(case)
        g_o = res["gflops"]["ours"][case]
        g_t = res["gflops"]["torch"].get(case)
        lines.append(
            f"{label:<28}{1e3 * t_o:>10.2f}"
            + (f"{1e3 * t_t:>10.2f}{res['ratio'][case]:>12.2f}" if t_t is not None else f"{'-':>10}{'-':>12}")
            + f"{g_o:>11.2f}" + (f"{g_t:>12.2f}" if g_t is not None else f"{'-':>12}")
            + f"{res['flops'][case] / 1e9:>12.3f}"
            + (f"{1e3 * res['seconds']['torch_aten'][case]:>10.2f}{res['ratio_aten'][case]:>11.2f}"
               if "ratio_aten" in res else "")
        )
    lines.append("")
    if "ratio_aten" in res:
        lines.append("torch = its default CPU path, which runs LSTMs through oneDNN's fused RNN kernels; "
                     "ATen = the same torch with oneDNN switched off (its own per-step LSTM kernels)")
    if "max_abs_output_diff" in res:
        lines.append(f"same function: max |y_ours - y_torch| = {res['max_abs_output_diff']:.2e} (float32)")
    if "torch_skipped" in res:
        lines.append(f"torch comparison skipped: {res['torch_skipped']}")
    peers = ", ".join(["ours"] + [w for w, key in (("torch", "ratio"), ("ATen", "ratio_aten")) if res.get(key)])
    lines.append(f"times are medians of {res['repeats']} runs, in {res['rounds']} rounds of alternating blocks "
                 f"({peers}), each block after >= {res['settle_s']} s of untimed runs; "
                 "GFLOP/s count matrix products only")
    load = res.get("loadavg_before")
    if load is not None:
        note = f"1-min load average before/after: {load} / {res.get('loadavg_after')} on {res['cpu_count']} cores"
        if max(load, res.get("loadavg_after") or 0) > (res["cpu_count"] or 1):
            note += "  (the machine was busy: absolute times are inflated, ratios less so)"
        lines.append(note)
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------


def add_arguments(parser) -> None:
    """Options of ``talkinghead bench nn``."""
    parser.add_argument("--repeats", type=int_range(1), default=5, help="timed runs per case (median is reported; default 5)")
    parser.add_argument("--threads", type=int_range(1), default=None, help="BLAS / torch threads (default: all cores)")
    parser.add_argument("--json", metavar="OUT", default=None, help="also write the results to this JSON file")
    parser.add_argument("--topology", default="FBB", help="network topology string (default FBB)")
    parser.add_argument("--hidden", type=int_range(1), default=128, help="nodes per layer (default 128)")
    parser.add_argument("--batch", type=int_range(1), default=16, help="sequences per training minibatch (default 16)")
    parser.add_argument("--frames", type=int_range(1), default=150, help="frames per training sequence (default 150)")
    parser.add_argument("--synth-frames", type=int_range(1), default=250, help="frames of the synthesis sequence (default 250)")
    parser.add_argument("--no-torch", action="store_true", help="skip the torch comparison")
    parser.add_argument("--peak-size", type=int_range(1), default=2048,
                        help="size n of the n x n float32 matmul that measures the peak (default 2048)")
    parser.add_argument("--profile", action="store_true",
                        help="also profile our training step (cProfile, top functions by own time)")


def _profile(args) -> str:
    import cProfile
    import io
    import pstats

    from talkinghead.nn import Network
    from talkinghead.nn.optim import MomentumSGD

    rng = np.random.default_rng(0)
    net = Network.from_topology(args.topology, n_in=123, n_hidden=args.hidden, n_out=87, seed=0, dtype=np.float32)
    xs = [rng.standard_normal((args.frames, 123)).astype(np.float32) for _ in range(args.batch)]
    ys = [rng.standard_normal((args.frames, 87)).astype(np.float32) for _ in range(args.batch)]
    opt = MomentumSGD()
    net.loss_and_grad(xs, ys)
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(max(1, args.repeats)):
        net.loss_and_grad(xs, ys)
        opt.step(net.flat, net.grad)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(15)
    return buf.getvalue()


def run(args) -> int:
    """Entry point of ``talkinghead bench nn``: print the table (and write JSON if asked)."""
    res = run_benchmark(topology=args.topology, n_hidden=args.hidden, batch=args.batch, frames=args.frames,
                        synth_frames=args.synth_frames, repeats=args.repeats, threads=args.threads,
                        use_torch=not args.no_torch, peak_size=args.peak_size)
    print(format_report(res))
    if args.json:
        from talkinghead.fileio import write_json

        write_json(args.json, res)
        print(f"results written to {args.json}")
    if args.profile:
        print("\nprofile of our training step (top 15 by own time):")
        print(_profile(args))
    return 0
