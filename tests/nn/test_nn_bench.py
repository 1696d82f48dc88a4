"""The nn benchmark's code path at tiny sizes (no timing assertions) and its FLOP counting."""

import json

import pytest

from talkinghead.cli import main
from talkinghead.nn.bench import (
    format_report,
    gemm_flops_forward,
    gemm_flops_train_step,
    get_blas_threads,
    interleaved_median_times,
    layer_dims,
    median_time,
    run_benchmark,
)

pytest.importorskip("talkinghead.nn.network")


def test_flop_count_by_hand():
    cfg = {"topology": "FB", "n_in": 2, "n_hidden": [3, 3], "n_out": 1}
    assert layer_dims(cfg) == [("F", 2, 3), ("B", 3, 3), ("O", 6, 1)]
    # F: 2·2·3 = 12; B: 2 directions × (2·3·12 + 2·3·12) = 288; output: 2·6·1 = 12  -> 312 per frame
    assert gemm_flops_forward(cfg, 1) == 312
    assert gemm_flops_forward(cfg, 10) == 3120
    assert gemm_flops_train_step(cfg, 10) == 3 * 3120
    lstm = {"topology": "L", "n_in": 4, "n_hidden": 5, "n_out": 2}
    assert gemm_flops_forward(lstm, 1) == 2 * 4 * 20 + 2 * 5 * 20 + 2 * 5 * 2


def test_flop_count_matches_the_parameter_count_of_the_real_network():
    # each weight of a GEMM is used once per frame (2 FLOPs); biases and peepholes are not GEMMs
    from talkinghead.nn import Network

    net = Network.from_topology("FBB", n_in=123, n_hidden=128, n_out=87, seed=0)
    n_weights = sum(v.size for k, v in net.params.items() if "weight" in k and "weight_c" not in k)
    assert gemm_flops_forward(net.config, 1) == 2 * n_weights


def test_median_time_runs_warmup_and_repeats():
    calls = []
    t, times = median_time(lambda: calls.append(1), repeats=3, warmup=2)
    assert len(calls) == 5 and len(times) == 3 and t >= 0


def test_interleaved_times_run_in_blocks_with_settling_calls():
    """Each implementation runs a block (untimed settling calls of all its cases, then its timed
    calls) before the other one starts; the timed calls are split over the rounds."""
    log = []
    cases = {who: {case: (lambda w=who, c=case: log.append((w, c))) for case in ("a", "b")}
             for who in ("ours", "peer")}
    times = interleaved_median_times(cases, repeats=5, warmup=2, rounds=2, settle=0.0)
    assert set(times) == {"ours", "peer"} and set(times["ours"]) == {"a", "b"}
    who_order = [w for k, (w, _) in enumerate(log) if k == 0 or log[k - 1][0] != w]
    assert who_order == ["ours", "peer", "ours", "peer"]          # 2 rounds of alternating blocks
    # per block: 2 settling calls of each case, then the round's share (3 then 2) of timed calls
    first = log[: 2 * 2 + 3 * 2]
    assert first == [("ours", "a"), ("ours", "b")] * 2 + [("ours", "a")] * 3 + [("ours", "b")] * 3
    assert len(log) == 2 * (2 * 2 * 2) + 2 * 5 * 2
    assert sum(1 for w, c in log if (w, c) == ("peer", "b")) == 2 * 2 + 5


def test_settling_lasts_at_least_the_given_time():
    import time

    calls = []
    t0 = time.perf_counter()
    interleaved_median_times({"ours": {"a": lambda: calls.append(1)}}, repeats=1, warmup=1, rounds=1, settle=0.05)
    assert time.perf_counter() - t0 >= 0.05 and len(calls) > 2


@pytest.mark.parametrize("use_torch", [False, True])
def test_tiny_benchmark_code_path(use_torch):
    if use_torch:
        pytest.importorskip("torch")
        pytest.importorskip("talkinghead.nn.interop")
    before = get_blas_threads()
    res = run_benchmark(n_in=5, n_hidden=4, n_out=3, batch=2, frames=5, synth_frames=6, repeats=1, threads=1,
                        use_torch=use_torch, peak_size=32)
    assert get_blas_threads() == before                 # thread count restored
    assert res["flops"]["train_step"] == 3 * gemm_flops_forward(res["network"], 10)
    assert set(res["seconds"]["ours"]) == {"train_step", "synth"}
    assert res["matmul_peak_gflops"] > 0
    json.dumps(res)                                      # JSON-serialisable
    text = format_report(res)
    assert "train step (2 x 5)" in text and "synthesis (1 x 6)" in text
    assert res["rounds"] == 1 and "in 1 rounds" in text    # one timed run: one round, as reported
    if use_torch:
        assert res["max_abs_output_diff"] < 1e-5          # both compute the same function
        assert set(res["ratio"]) == {"train_step", "synth"}
        assert "ours/torch" in text
        if res["torch_mkldnn"]:                            # the second peer: torch without oneDNN
            assert set(res["ratio_aten"]) == {"train_step", "synth"} and "ours/ATen" in text
    else:
        assert res["ratio"] == {}


def test_cli_bench_nn_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    code = main(["bench", "nn", "--repeats", "1", "--hidden", "4", "--batch", "2", "--frames", "4",
                 "--synth-frames", "5", "--no-torch", "--peak-size", "32", "--threads", "1", "--json", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "train step (2 x 4)" in printed
    res = json.loads(out.read_text())
    assert res["network"]["n_hidden"] == [4, 4, 4] and res["batch"] == 2
    assert res["seconds"]["ours"]["train_step"] > 0


def test_step_floor_script_measures_each_part():
    """examples/benchmarks/bench_nn_floor.py: the parts of a BLSTM step, each timed (no bounds)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "benchmarks" / "bench_nn_floor.py"
    spec = importlib.util.spec_from_file_location("bench_nn_floor", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.best_us(lambda: None, n=10, rounds=2) >= 0
    parts = mod.step_floor()
    assert len(parts) == 5 and all(us > 0 for us in parts.values())
