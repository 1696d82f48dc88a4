"""Worker processes that die with their parent and stop at once on Ctrl-C.

:func:`process_pool` is a :class:`concurrent.futures.ProcessPoolExecutor` whose
workers

* ask the Linux kernel for a *parent-death signal* (``prctl(PR_SET_PDEATHSIG,
  SIGKILL)``, see ``man 2 prctl``) through :mod:`ctypes`, so a SIGKILLed parent takes
  them along instead of leaving orphans that go on writing;
* also run a watchdog thread that exits when their parent process changes (the
  portable fallback, and the guard against the race of a parent dying before
  ``prctl`` ran);
* ignore SIGINT: Ctrl-C goes to the whole foreground process group, and it is the
  parent's job to stop the build.

Leaving the ``with`` block through an exception (``KeyboardInterrupt`` included)
kills every worker with SIGKILL before the exception goes on, so nothing they
would still write gets written, and the parent returns in well under a second
instead of waiting for the running tasks.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import logging
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterator

log = logging.getLogger(__name__)

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(parent_pid: int, poll_s: float = 0.25) -> None:
    """Make the calling (worker) process exit when process ``parent_pid`` is gone.

    On Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``; everywhere, a daemon thread that
    polls ``os.getppid()`` every ``poll_s`` seconds and calls ``os._exit`` when it is no
    longer ``parent_pid`` (the process was re-parented because its parent died).
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - exotic libc
            log.debug("prctl(PR_SET_PDEATHSIG) unavailable; relying on the watchdog thread")
    if os.getppid() != parent_pid:  # the parent died before we got here
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def _init(parent_pid: int, initializer: Callable | None, initargs: tuple) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)
    if initializer is not None:
        initializer(*initargs)


def kill_workers(pool: ProcessPoolExecutor) -> None:
    """SIGKILL the worker processes of ``pool``.

    The executor has no public way to kill its workers before Python 3.14
    (``ProcessPoolExecutor.kill_workers``), so this reads its process table; the
    processes are :class:`multiprocessing.Process` objects, whose ``kill`` is public.
    """
    procs = getattr(pool, "_processes", None) or {}
    for p in list(procs.values()):
        with contextlib.suppress(OSError, AttributeError):
            p.kill()


@contextlib.contextmanager
def process_pool(jobs: int, initializer: Callable | None = None, initargs: tuple = ()
                 ) -> Iterator[ProcessPoolExecutor]:
    """A process pool of ``jobs`` workers that die with this process (see the module text).

    On a normal exit the pool shuts down as usual (waiting for its tasks); on an
    exception or ``KeyboardInterrupt`` its workers are killed first.
    """
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_init,
                               initargs=(os.getpid(), initializer, tuple(initargs)))
    try:
        yield pool
    except BaseException:
        kill_workers(pool)
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
