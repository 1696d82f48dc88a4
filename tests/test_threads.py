import numpy as np
import pytest

import talkinghead.threads as th


@pytest.mark.parametrize("use_threadpoolctl", [True, False])
def test_blas_threads_limits_and_restores(monkeypatch, use_threadpoolctl):
    before = th.get_blas_threads()
    if before is None:
        pytest.skip("numpy is not linked against OpenBLAS here")
    if use_threadpoolctl:
        pytest.importorskip("threadpoolctl")
        monkeypatch.setattr(th, "_THREADPOOLS", None)
    else:
        monkeypatch.setattr(th, "_THREADPOOLS", False)      # as if threadpoolctl were missing
    a = np.random.default_rng(0).standard_normal((300, 300))
    ref = a @ a
    with th.blas_threads(1):
        assert th.get_blas_threads() == 1
        inside = a @ a
    assert th.get_blas_threads() == before
    # a different thread count may split the sums differently: equal up to rounding
    np.testing.assert_allclose(inside, ref, rtol=1e-12, atol=1e-12)
    with th.blas_threads(None):
        assert th.get_blas_threads() == before


def test_limit_threads_sets_cv2_and_blas_and_restores():
    import cv2

    old = cv2.getNumThreads()
    with th.limit_threads(1) as how:
        assert cv2.getNumThreads() == 1
        assert how.startswith("1 thread(s): cv2 + BLAS")
    assert cv2.getNumThreads() == old


def test_openblas_handles_are_kept_until_new_modules_are_imported(monkeypatch):
    first = th._openblas_handles()
    assert th._openblas_handles() is first                    # no second read of /proc/self/maps
    monkeypatch.setitem(__import__("sys").modules, "talkinghead_fake_module_for_test", object())
    again = th._openblas_handles()                            # a new import: scanned again
    assert again is not first
    assert [h._name for h in again] == [h._name for h in first]


@pytest.fixture
def two_blas_threads():
    """BLAS at 2 threads for the test (so a pin to 1 is visible), as a block of its own: other
    blocks may be active (tests/aam/conftest.py holds one for the whole test session)."""
    if th.get_blas_threads() is None:
        pytest.skip("numpy is not linked against OpenBLAS here")
    with th.blas_threads(2):
        yield 2


def test_blas_threads_overlapping_blocks_of_two_threads(two_blas_threads):
    """Thread A enters, thread B enters, A leaves while B is inside, then B leaves: B keeps its
    one thread until it leaves, and the count of the enclosing block comes back only then.
    (Saving and restoring per block gave B two threads after A left, and after B left the
    process stayed at 1.)"""
    import threading

    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    seen = {}

    def thread_a():
        with th.blas_threads(1):
            seen["a_in"] = th.get_blas_threads()
            a_in.set()
            seen["a_waited_for_b"] = b_in.wait(30)
        a_out.set()

    def thread_b():
        a_in.wait(30)
        with th.blas_threads(1):
            b_in.set()
            a_out.wait(30)
            seen["b_after_a_left"] = th.get_blas_threads()
            seen["pins_then"] = list(th._PINS)

    ts = [threading.Thread(target=thread_a), threading.Thread(target=thread_b)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(60)
    assert seen["b_after_a_left"] == 1, seen
    assert th.get_blas_threads() == two_blas_threads


def test_blas_threads_restored_after_an_exception(two_blas_threads):
    with pytest.raises(ZeroDivisionError):
        with th.blas_threads(1):
            with th.blas_threads(3):
                assert th.get_blas_threads() == 3
                1 / 0
    assert th.get_blas_threads() == two_blas_threads
    with th.blas_threads(1):
        with th.blas_threads(3):
            pass
        assert th.get_blas_threads() == 1           # the outer block's count again
    assert th.get_blas_threads() == two_blas_threads


def test_two_networks_training_in_two_threads(two_blas_threads):
    """Two threads train at once (each kernel pins BLAS to 1 inside its loops): every step gives
    what it gives alone, and the process-wide count is the one from before at the end."""
    from concurrent.futures import ThreadPoolExecutor

    from talkinghead.nn import Network

    rng = np.random.default_rng(0)
    data = [([rng.standard_normal((t, 5)) for t in (9, 6)], [rng.standard_normal((t, 3)) for t in (9, 6)])
            for _ in range(2)]

    def train(k):
        net = Network.from_topology("FB", 5, 8, 3, seed=k, dtype=np.float64)
        return [net.loss_and_grad(*data[k])[0] for _ in range(10)]

    alone = [train(0), train(1)]
    with ThreadPoolExecutor(2) as ex:
        together = list(ex.map(train, [0, 1]))
    np.testing.assert_allclose(together, alone, rtol=1e-12)
    assert th.get_blas_threads() == two_blas_threads


RESTORE_SCRIPT = """
import threading
import numpy as np
import talkinghead.threads as th
th.set_blas_threads(2)
try:
    with th.blas_threads(1):
        raise ZeroDivisionError
except ZeroDivisionError:
    pass
after_exception = th.get_blas_threads()
a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
def a():
    with th.blas_threads(1):
        a_in.set(); b_in.wait(30)
    a_out.set()
def b():
    a_in.wait(30)
    with th.blas_threads(1):
        b_in.set(); a_out.wait(30)
ts = [threading.Thread(target=a), threading.Thread(target=b)]
[t.start() for t in ts]; [t.join(60) for t in ts]
print(after_exception, th.get_blas_threads(), len(th._PINS))
"""


def test_no_process_wide_setting_stays_changed():
    """In a fresh interpreter (no other blocks active): after an exception inside a block, and
    after two threads' overlapping blocks, the count set before is back and no block is left."""
    import subprocess
    import sys

    if th.get_blas_threads() is None:
        pytest.skip("numpy is not linked against OpenBLAS here")
    out = subprocess.run([sys.executable, "-c", RESTORE_SCRIPT], capture_output=True, text=True, timeout=120,
                         check=True).stdout.split()
    assert out == ["2", "2", "0"]
