"""examples/gradcheck_walkthrough.py runs as a script, and the numbers it prints say what its text
claims: the hand-written pieces agree with the library, the library's gradient check passes, the
planted bugs are caught (or, for the one the text says is hidden, missed), masking is exact, and
torch agrees (or the script says torch is missing and goes on)."""

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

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
