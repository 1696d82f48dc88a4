"""Thread counts of the native libraries (BLAS, OpenCV) — one place for the whole package.

Multi-threaded BLAS helps large products and hurts tiny ones, and on a shared, oversubscribed
machine OpenBLAS's spinning worker threads can make small products many times slower.  The
renderer and the benchmarks therefore pin BLAS for the duration of a block.

:func:`blas_threads` uses ``threadpoolctl`` when it is installed (the ``speed`` extra) and
otherwise OpenBLAS's own C API (``openblas_set_num_threads``) through ``ctypes``, so it works
with the runtime dependencies alone wherever numpy links OpenBLAS (its wheels do).
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import sys
from typing import Iterator

log = logging.getLogger(__name__)

_THREADPOOLS = None     # threadpoolctl controller, False when threadpoolctl is missing


_HANDLES: tuple[int, list] | None = None   # (len(sys.modules) when scanned, ctypes handles)


def _openblas_handles() -> list:
    """ctypes handles of the OpenBLAS libraries loaded in this process (numpy's, scipy's).

    Reading ``/proc/self/maps`` costs ~1 ms (more with torch loaded), so the result is kept and
    the maps are read again only after new modules were imported (the only way another OpenBLAS
    can appear)."""
    global _HANDLES
    n_modules = len(sys.modules)
    if _HANDLES is not None and _HANDLES[0] == n_modules:
        return _HANDLES[1]
    try:
        with open("/proc/self/maps") as fh:
            libs = sorted({line.split()[-1] for line in fh if "openblas" in line.lower() and ".so" in line})
    except OSError:
        libs = []
    handles = []
    for lib in libs:
        try:
            handles.append(ctypes.CDLL(lib))
        except OSError:
            continue
    _HANDLES = (n_modules, handles)
    return handles


def _blas_symbol(handle, verb: str):
    for name in (f"scipy_openblas_{verb}_num_threads64_", f"scipy_openblas_{verb}_num_threads",
                 f"openblas_{verb}_num_threads64_", f"openblas_{verb}_num_threads"):
        fn = getattr(handle, name, None)
        if fn is not None:
            return fn
    return None


def get_blas_threads() -> int | None:
    """The thread count of the first loaded OpenBLAS, or None if there is none."""
    for h in _openblas_handles():
        fn = _blas_symbol(h, "get")
        if fn is not None:
            fn.restype = ctypes.c_int
            return int(fn())
    return None


def set_blas_threads(n: int) -> bool:
    """Set the thread count of the OpenBLAS that numpy uses (via its C API); True if it worked.

    Needed because the environment variable ``OPENBLAS_NUM_THREADS`` is only read at import.
    """
    done = False
    for h in _openblas_handles():
        fn = _blas_symbol(h, "set")
        if fn is not None:
            fn(ctypes.c_int(int(n)))
            done = True
    if not done:
        log.warning("could not set the BLAS thread count (no OpenBLAS found); numpy uses its default")
    return done


@contextlib.contextmanager
def _openblas_limit(n: int) -> Iterator[None]:
    before = get_blas_threads()
    if before is None or not set_blas_threads(n):
        yield
        return
    try:
        yield
    finally:
        set_blas_threads(before)


def blas_threads(n: int | None):
    """A context manager limiting BLAS to ``n`` threads for its block (a no-op for ``n=None``).

    A different thread count can change how a product's sums are split, so results may differ
    in the last bits (tests/test_threads.py); the renderer's frames were checked identical with
    and without the limit (tests/render).  threadpoolctl is used when installed (it also
    knows MKL and BLIS); otherwise OpenBLAS's C API.
    """
    global _THREADPOOLS
    if n is None:
        return contextlib.nullcontext()
    if _THREADPOOLS is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:
            _THREADPOOLS = False
            log.debug("threadpoolctl not installed: BLAS threads set through OpenBLAS's C API")
        else:
            _THREADPOOLS = ThreadpoolController()   # inspecting the loaded libraries once is the slow part
    if _THREADPOOLS is False:
        return _openblas_limit(int(n))
    return _THREADPOOLS.limit(limits=int(n), user_api="blas")


@contextlib.contextmanager
def limit_threads(n: int = 1) -> Iterator[str]:
    """Limit OpenCV and BLAS to ``n`` threads for the block; yields a description of what was
    limited (for benchmark reports)."""
    import cv2                      # here, so that the NumPy core (talkinghead.nn) never imports OpenCV

    old = cv2.getNumThreads()
    cv2.setNumThreads(n)
    try:
        with blas_threads(n):
            how = "threadpoolctl" if _THREADPOOLS else "OpenBLAS C API"
            yield f"{n} thread(s): cv2 + BLAS ({how})"
    finally:
        cv2.setNumThreads(old)
