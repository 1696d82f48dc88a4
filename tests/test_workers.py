"""talkinghead.workers: pools whose workers, and what the workers started, stop with the parent."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from talkinghead.workers import child_pids, kill_workers, process_pool

linux_only = pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc (Linux)")


def _alive(pid):
    """True while ``pid`` runs (a zombie, dead but not yet reaped, counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _start_grandchild(pid_file):
    """A worker's task: start a long process in its own session (as imageio-ffmpeg starts
    ffmpeg: Ctrl-C does not reach it), write its pid, and wait for it."""
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"], start_new_session=True)
    Path(pid_file).write_text(str(child.pid))
    child.wait()
    return os.getpid()


def _wait_for(path, timeout=20.0):
    t0 = time.monotonic()
    while not (path.exists() and path.read_text()):
        assert time.monotonic() - t0 < timeout, "the worker did not start its child"
        time.sleep(0.02)
    return int(path.read_text())


@linux_only
def test_child_pids_lists_the_whole_tree():
    outer = subprocess.Popen([sys.executable, "-c",
                              "import subprocess, sys; subprocess.run([sys.executable, '-c', "
                              "'import time; time.sleep(30)'])"])
    try:
        t0 = time.monotonic()  # wait for the inner process (this process may have other children too)
        while not child_pids(outer.pid) and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        tree = child_pids(os.getpid())
        assert outer.pid in tree
        inner = child_pids(outer.pid)
        assert len(inner) == 1 and inner[0] in tree and inner[0] != outer.pid
    finally:
        for pid in child_pids(outer.pid):
            os.kill(pid, 9)
        outer.kill()
        outer.wait()
    assert child_pids(-1) == []  # no such process


@linux_only
def test_kill_workers_takes_the_workers_own_children_along(tmp_path):
    pid_file = tmp_path / "grandchild.pid"
    with process_pool(1) as pool:
        fut = pool.submit(_start_grandchild, str(pid_file))
        grandchild = _wait_for(pid_file)
        workers = [p.pid for p in pool._processes.values()]
        assert _alive(grandchild) and all(_alive(w) for w in workers)
        kill_workers(pool)
        t0 = time.monotonic()
        while (_alive(grandchild) or any(_alive(w) for w in workers)) and time.monotonic() - t0 < 5:
            time.sleep(0.02)
        assert not _alive(grandchild), "the worker's child outlived the killed worker"
        assert not any(_alive(w) for w in workers)
        with pytest.raises(Exception):  # the pool knows its worker died
            fut.result(timeout=10)


@linux_only
def test_leaving_the_pool_by_an_exception_kills_the_workers_children(tmp_path):
    pid_file = tmp_path / "grandchild.pid"
    with pytest.raises(KeyboardInterrupt):
        with process_pool(1) as pool:
            pool.submit(_start_grandchild, str(pid_file))
            grandchild = _wait_for(pid_file)
            raise KeyboardInterrupt
    t0 = time.monotonic()
    while _alive(grandchild) and time.monotonic() - t0 < 5:
        time.sleep(0.02)
    assert not _alive(grandchild)


def test_a_normal_exit_waits_for_the_tasks():
    with process_pool(2) as pool:
        futs = [pool.submit(pow, 2, k) for k in range(6)]
    assert [f.result() for f in futs] == [2 ** k for k in range(6)]
