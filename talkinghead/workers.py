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
kills every worker with SIGKILL before the exception goes on, and the processes the
workers started (ffmpeg, Festival) with them (:func:`kill_workers`), so nothing they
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

#: Environment variable naming a file to which :func:`trace` appends the steps of a shutdown.
TRACE_ENV = "TALKINGHEAD_TRACE"


def trace(step: str) -> None:
    """Append ``<monotonic s> <pid> <step>`` to the file named by ``$TALKINGHEAD_TRACE`` (if set):
    a diagnostic of how long each step of an interrupted command's shutdown takes (the Ctrl-C
    test of the demo sets it and prints the file when the exit is slow or its status wrong)."""
    path = os.environ.get(TRACE_ENV)
    if not path:
        return
    try:
        with open(path, "a") as fh:
            fh.write(f"{time.monotonic():.4f} {os.getpid()} {step}\n")
    except OSError:
        pass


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
    for name in ("SIGTERM", "SIGHUP"):  # a forked worker must not inherit the CLI's stop-as-Ctrl-C handlers
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_DFL)
    die_with_parent(parent_pid)
    if initializer is not None:
        initializer(*initargs)


def child_pids(pid: int) -> list[int]:
    """The process ids of every descendant of process ``pid`` (Linux ``/proc``; ``[]`` elsewhere).

    Read from ``/proc/<pid>/task/<tid>/children`` (``man 5 proc``), depth first.
    """
    out: list[int] = []
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/{pid}/task/{tid}/children") as f:
                kids = [int(c) for c in f.read().split()]
        except (OSError, ValueError):
            continue
        for c in kids:
            out += [c, *child_pids(c)]
    return out


def kill_workers(pool: ProcessPoolExecutor) -> None:
    """SIGKILL the worker processes of ``pool``, and the processes they started.

    The workers' own children (the ffmpeg that encodes a video, Festival) run in process
    groups of their own, so Ctrl-C does not reach them, and a killed worker would leave
    them to finish on their own: write the rest of a file and print libav's complaints
    about a cut-off frame after ``talkinghead: interrupted``.  So each worker is first
    stopped (SIGSTOP: it can start nothing more), then its descendants are killed, then
    the worker itself.

    The executor has no public way to kill its workers before Python 3.14
    (``ProcessPoolExecutor.kill_workers``), so this reads its process table; the
    processes are :class:`multiprocessing.Process` objects, whose ``kill`` is public.
    """
    procs = [p for p in list((getattr(pool, "_processes", None) or {}).values()) if p.pid is not None]
    sigstop = getattr(signal, "SIGSTOP", None)  # POSIX; Windows has no process stopping
    for p in procs:
        if sigstop is not None:
            with contextlib.suppress(OSError):
                os.kill(p.pid, sigstop)
    for p in procs:
        for c in child_pids(p.pid):
            with contextlib.suppress(OSError):
                os.kill(c, signal.SIGKILL)
    for p in procs:
        with contextlib.suppress(OSError, AttributeError):
            p.kill()


@contextlib.contextmanager
def process_pool(jobs: int, initializer: Callable | None = None, initargs: tuple = (),
                 mp_context=None) -> Iterator[ProcessPoolExecutor]:
    """A process pool of ``jobs`` workers that die with this process (see the module text).

    On a normal exit the pool shuts down as usual (waiting for its tasks); on an
    exception or ``KeyboardInterrupt`` its workers are killed first.  ``mp_context`` is a
    :mod:`multiprocessing` context (default: the platform's; the sweep passes ``spawn``).
    """
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp_context, initializer=_init,
                               initargs=(os.getpid(), initializer, tuple(initargs)))
    try:
        yield pool
    except BaseException as exc:
        trace(f"process_pool: {type(exc).__name__}: killing workers")
        kill_workers(pool)
        trace("process_pool: workers killed")
        pool.shutdown(wait=False, cancel_futures=True)
        trace("process_pool: shut down")
        raise
    pool.shutdown(wait=True)


#: The signals that stop a command (Ctrl-C; SIGTERM and SIGHUP through :mod:`talkinghead.cli`).
INTERRUPT_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


@contextlib.contextmanager
def replaced_signal_handlers(names, handler: Callable, replace: Callable = lambda old: True) -> Iterator[dict]:
    """Install ``handler`` for each signal named in ``names`` whose current handler ``old`` passes
    ``replace(old)``, for the ``with`` block; the old handlers come back on leaving it, whatever
    happened inside.  Yields ``{signum: old handler}`` of the signals replaced.  Only the main
    thread can change handlers: elsewhere nothing is replaced (and the dict is empty)."""
    saved: dict = {}
    if threading.current_thread() is threading.main_thread():
        for name in names:
            sig = getattr(signal, name, None)
            if sig is None:
                continue
            old = signal.getsignal(sig)
            if replace(old):
                saved[sig] = old
                signal.signal(sig, handler)
    try:
        yield saved
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold back Ctrl-C, SIGTERM and SIGHUP for the ``with`` block, then act on the first one.

    For starting a child process: an interrupt arriving inside :class:`subprocess.Popen` (after
    the fork, before ``Popen`` returns) leaves the child running with nobody holding it, so an
    ffmpeg started for an output goes on after ``talkinghead: interrupted`` and prints its own
    errors about the temporary directory the unwinding removed.  Inside this block the Python
    handlers only record the signal; on leaving it the previous handler is called with it (so
    :class:`KeyboardInterrupt` is raised where the caller already holds the process and can kill
    it).  Only the main thread can change handlers: elsewhere this does nothing.
    """
    pending: list[tuple[int, object]] = []

    def record(signum, frame):
        pending.append((signum, frame))

    saved: dict = {}
    try:
        # a Python handler (default_int_handler, the CLI's) is deferred; SIG_IGN / SIG_DFL are left alone
        with replaced_signal_handlers(INTERRUPT_SIGNALS, record, callable) as saved:
            yield
    finally:
        if pending:
            signum, frame = pending[0]
            saved[signum](signum, frame)
