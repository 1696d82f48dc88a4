"""examples/gradcheck_walkthrough.py runs as a script, and the numbers it prints say what its text
claims: the hand-written pieces agree with the library, the library's gradient check passes, the
planted bugs are caught (or, for the one the text says is hidden, missed), masking is exact, and
torch agrees (or the script says torch is missing and goes on); examples/real_data/real_voice.py
runs on the GRID clips of tests/data and its lag and interval helpers say what they should."""

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
WALKTHROUGH = ROOT / "examples" / "gradcheck_walkthrough.py"
RESULT = re.compile(r"\s(\S+)\s+\[(\w+)\]$")       # "<label>   <value>  [key]"
HAS_TORCH = importlib.util.find_spec("torch") is not None

# key -> (relation, bound) that the printed value must satisfy
LIMITS = {
    "step_diff": ("<", 1e-12),        # one LSTM step by hand == lstm_forward (T = 1)
    "loop_diff": ("<", 1e-12),        # the hand step in a loop == lstm_forward (T = 5)
    "swap_sum": ("==", 0.0),          # plain-sum loss: swapped output units are invisible
    "swap_R": (">", 1e-3),            # random-R loss: ... and visible
    "fd_relerr": ("<", 1e-6),         # central difference by hand vs lstm_backward
    "lib_worst": ("<", 1e-6),         # check_network on FBB, masked batch
    "hand_vs_lib": ("<", 1e-12),      # BPTT by hand == lstm_backward
    "hand_fd": ("<", 1e-6),           # ... and == central differences, every weight
    "broken_forget": (">", 1e-3),     # forget term of (B8) dropped: caught at T = 5
    "broken_swap": (">", 1e-3),       # gates i, f swapped: caught
    "hidden_T1": ("<", 1e-6),         # the (B8) bug is invisible at T = 1 (as the text says)
    "mask_out_diff": ("<", 1e-12),    # padded batch == each sequence alone
    "mask_dx_diff": ("<", 1e-12),
    "mask_grad_diff": ("<", 1e-12),
    "pad_dx_max": ("==", 0.0),        # no input gradient on padded frames
}
TORCH_LIMITS = {"torch_out_diff": ("<", 1e-10), "torch_dx_diff": ("<", 1e-10), "torch_grad_diff": ("<", 1e-10)}
NO_TORCH_LINE = "torch is not installed: skipping the torch comparison"


def _run(args):
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return proc.stdout


def parse(stdout: str) -> dict:
    values = {}
    for line in stdout.splitlines():
        m = RESULT.search(line)
        if m:
            assert m.group(2) not in values, f"key {m.group(2)} printed twice"
            values[m.group(2)] = float(m.group(1))
    return values


def check_numbers(values: dict, limits: dict) -> None:
    missing = sorted(set(limits) - set(values))
    assert not missing, f"the walkthrough did not print {missing}"
    for key, (rel, bound) in limits.items():
        v = values[key]
        ok = {"<": v < bound, ">": v > bound, "==": v == bound}[rel]
        assert ok, f"{key} = {v:.3e}, expected {rel} {bound:g}"


@pytest.fixture(scope="module")
def output():
    return _run([str(WALKTHROUGH)])


def test_walkthrough_numbers(output):
    values = parse(output)
    check_numbers(values, dict(LIMITS, **(TORCH_LIMITS if HAS_TORCH else {})))
    assert "worst relative error:" in output          # the library's report table was printed
    assert (NO_TORCH_LINE in output) != HAS_TORCH


def test_walkthrough_without_torch():
    """With torch unimportable the script prints one line about it, skips step 6 and still passes."""
    code = ("import runpy, sys; sys.modules['torch'] = None; "   # makes `import torch` raise ImportError
            f"runpy.run_path({str(WALKTHROUGH)!r}, run_name='__main__')")
    out = _run(["-c", code])
    values = parse(out)
    check_numbers(values, LIMITS)
    assert NO_TORCH_LINE in out
    assert not set(TORCH_LIMITS) & set(values)


@pytest.mark.parametrize("key", sorted(LIMITS))
def test_limits_reject_wrong_numbers(output, key):
    """The assertions can fail: each bound, violated on its own, or the line missing, is caught."""
    good = parse(output)
    rel, bound = LIMITS[key]
    wrong = {"<": bound * 10 if bound else 1.0, ">": bound / 10, "==": bound + 1.0}[rel]
    with pytest.raises(AssertionError, match=key):
        check_numbers(dict(good, **{key: wrong}), LIMITS)
    with pytest.raises(AssertionError, match=key):
        check_numbers({k: v for k, v in good.items() if k != key}, LIMITS)


def test_walkthrough_uses_the_reference_not_a_copy():
    """The walkthrough teaches talkinghead.nn.reference; it carries no LSTM or sigmoid of its own."""
    src = WALKTHROUGH.read_text()
    assert "from talkinghead.nn import reference as R" in src
    for own in ("def sigmoid", "def lstm_step", "def lstm_forward", "np.exp(-"):
        assert own not in src, own


def _load_example(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_real_voice_lag_and_interval_helpers():
    rv = _load_example(ROOT / "examples" / "real_data" / "real_voice.py")
    t = np.arange(75)
    real = np.sin(2 * np.pi * t / 17.0) + 0.3 * np.sin(2 * np.pi * t / 5.0)
    late = np.roll(real, 2)                                   # the prediction 2 frames late
    lag, r = rv.best_lag(late, real)
    assert lag == 2 and r > 0.99 and rv.pearson(real, real) == pytest.approx(1.0)
    lo, hi = rv.paired_interval(np.array([0.1, 0.2, 0.3, 0.15, 0.25]))
    assert 0.1 < lo < 0.2 < hi < 0.3


def test_real_voice_runs_on_real_clips(demo_dir, tmp_path):
    """The script on the three GRID clips of tests/data with a speech-driven run of the demo corpus:
    every clip gets a correlation in [-1, 1], and the summary and the pair's interval are written."""
    import json
    import shutil

    from talkinghead.cli import main

    run = tmp_path / "audio"
    assert main(["train", str(demo_dir / "corpus"), "-o", str(run), "--aam", str(demo_dir / "run" / "aam.npz"),
                 "--topology", "FB", "--hidden", "4", "--epochs", "1", "--input", "audio", "--no-progress"]) == 0
    shutil.copytree(run, tmp_path / "audio2")
    out = tmp_path / "rv.json"
    printed = _run([str(ROOT / "examples" / "real_data" / "real_voice.py"), str(ROOT / "tests" / "data" / "faces" / "grid"),
                    "--audio-run", str(run), "--audio-run", str(tmp_path / "audio2"), "-o", str(out)])
    res = json.loads(out.read_text())
    rows = res["clips"]["audio (audio)"]
    assert sorted(rows) == ["bbaf2n", "id2_vcd_swwp2s", "lbax4n"]
    assert all(-1 <= v["r"] <= 1 and -4 <= v["lag_frames"] <= 4 for v in rows.values())
    same = res["paired"]["audio (audio) - audio (audio2)"]      # a copy of the run differs by nothing
    assert same["mean"] == same["low"] == same["high"] == 0.0
    assert "mean r" in printed and res["provenance"]["command"].startswith("python")
