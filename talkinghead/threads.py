"""Thread counts of the native libraries (BLAS, OpenCV) — one place for the whole package.

Multi-threaded BLAS helps large products and hurts tiny ones, and on a shared, oversubscribed
machine OpenBLAS's spinning worker threads can make small products many times slower.  The
renderer and the benchmarks therefore pin BLAS for the duration of a block.

:func:`blas_threads` sets OpenBLAS through its own C API (``openblas_set_num_threads``, via
``ctypes``), so it works with the runtime dependencies alone wherever numpy links OpenBLAS (its
wheels do); other BLAS libraries (MKL, BLIS) through ``threadpoolctl`` when it is installed (the
``speed`` extra).  Concurrent blocks in several threads share the one process-wide setting (a
lock and a count), and it is restored when the last block ends, also after an exception.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import sys
import threading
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


# Active BLAS pins of all threads, oldest first, and how to restore what was set before the first.
# The native thread count is one process-wide setting, so concurrent blocks share it: the first
# block to enter records the setting, the last to leave restores it, and while any is active the
# most recent one's count applies (a lock and a count instead of save/restore per block, which
# with two threads training at once left the process pinned when the blocks interleaved).
_PIN_LOCK = threading.Lock()
_PINS: list[tuple[object, int]] = []
_PIN_RESTORE = None


def _set_native(n: int, first: bool):
    """Set the BLAS thread count to ``n``; for the ``first`` pin return a callable restoring the
    count found before (or None when there is nothing to restore).

    OpenBLAS is set through its own C API: its pthreads pool is process-wide, and threadpoolctl
    lets only the first thread that used it change it (from any other thread it silently does
    nothing), which would leave a second training thread unpinned.  threadpoolctl serves the
    other BLAS libraries (MKL, BLIS)."""
    global _THREADPOOLS
    before = get_blas_threads()
    if before is not None:
        set_blas_threads(n)
        return (lambda: set_blas_threads(before)) if first else None
    if _THREADPOOLS is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:
            _THREADPOOLS = False
            log.debug("no OpenBLAS and no threadpoolctl: the BLAS thread count is left alone")
        else:
            _THREADPOOLS = ThreadpoolController()   # inspecting the loaded libraries once is the slow part
    if _THREADPOOLS:
        limiter = _THREADPOOLS.limit(limits=n, user_api="blas")
        return limiter.restore_original_limits if first else None
    return None


@contextlib.contextmanager
def _pinned(n: int) -> Iterator[None]:
    global _PIN_RESTORE
    token = object()
    with _PIN_LOCK:
        if not _PINS:
            _PIN_RESTORE = _set_native(n, first=True)
        elif _PINS[-1][1] != n:
            _set_native(n, first=False)
        _PINS.append((token, n))
    try:
        yield
    finally:
        with _PIN_LOCK:
            was = _PINS[-1][1]
            _PINS[:] = [p for p in _PINS if p[0] is not token]
            if not _PINS:
                restore, _PIN_RESTORE = _PIN_RESTORE, None
                if restore is not None:
                    restore()
            elif _PINS[-1][1] != was:
                _set_native(_PINS[-1][1], first=False)


def blas_threads(n: int | None):
    """A context manager limiting BLAS to ``n`` threads for its block (a no-op for ``n=None``).

    Safe when several threads use it at once (e.g. two networks training in two threads): the
    setting found before the first block is restored when the last block ends, also after an
    exception, and while blocks overlap the most recently entered one's ``n`` applies.
    A different thread count can change how a product's sums are split, so results may differ
    in the last bits (tests/test_threads.py); the renderer's frames were checked identical with
    and without the limit (tests/render).  OpenBLAS is set through its C API; other BLAS
    libraries (MKL, BLIS) through threadpoolctl when it is installed.
    """
    if n is None:
        return contextlib.nullcontext()
    return _pinned(int(n))


@contextlib.contextmanager
def limit_threads(n: int = 1) -> Iterator[str]:
    """Limit OpenCV and BLAS to ``n`` threads for the block; yields a description of what was
    limited (for benchmark reports)."""
    import cv2                      # here, so that the NumPy core (talkinghead.nn) never imports OpenCV

    old = cv2.getNumThreads()
    cv2.setNumThreads(n)
    try:
        with blas_threads(n):
            how = "OpenBLAS C API" if get_blas_threads() is not None else "threadpoolctl"
            yield f"{n} thread(s): cv2 + BLAS ({how})"
    finally:
        cv2.setNumThreads(old)
