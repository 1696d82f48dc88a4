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
