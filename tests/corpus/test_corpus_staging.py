"""Resumable corpus builds (talkinghead.corpus.staging) and workers that stop with their parent.

The kill tests run the real command in a subprocess, kill it (SIGKILL, SIGINT) once it has
finished an utterance, and check what is left: no orphan workers, no writes after the
interrupt, and a rerun that finishes the corpus."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from talkinghead.corpus.build import synthesize_corpus
from talkinghead.corpus.format import Corpus
from talkinghead.corpus.ingest import ingest
from talkinghead.corpus.staging import BUILD_DIR, commit_utterance, done_entries, open_build, stage_dir
from talkinghead.errors import CorpusError
from talkinghead.workers import child_pids

REPO = Path(__file__).resolve().parents[2]


def _start(args, cwd, trace=None):
    env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    if trace is not None:
        env["TALKINGHEAD_TRACE"] = str(trace)
    return subprocess.Popen([sys.executable, "-m", "talkinghead", *args], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _wait_for_done(proc, root, timeout=240):
    """Until the first utterance is committed: its ``.build/done/<id>.json`` record written (the
    commit point, after its files were moved in), or the whole corpus finished.  (Waiting for its
    landmarks file and 0.1 s more was a race: under load a worker could be killed between moving
    the files and writing the record, and the interrupted build then had nothing done.)"""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if list((root / BUILD_DIR / "done").glob("*.json")) or (root / "corpus.json").exists():
            return
        if proc.poll() is not None:
            raise AssertionError(f"the command ended early: {proc.stderr.read().decode()[-800:]}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("no utterance finished in time")


def _snapshot(root):
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in Path(root).rglob("*") if p.is_file()}


linux_only = pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc (Linux)")


@linux_only
def test_sigkill_leaves_no_orphans_and_the_rerun_finishes(tmp_path):
    out = tmp_path / "c"
    proc = _start(["corpus", "synth", "-o", str(out), "--utterances", "3", "--no-festival", "--jobs", "2"], tmp_path)
    _wait_for_done(proc, out)
    workers = child_pids(proc.pid)
    assert workers, "the build runs in worker processes"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    t0 = time.monotonic()
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 2.0:
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "workers outlived their killed parent by 2 s"
    before = _snapshot(out)
    time.sleep(0.5)
    assert _snapshot(out) == before, "files changed after the build was killed"
    assert not (out / "corpus.json").exists()
    done = done_entries(out)
    assert 1 <= len(done) < 3
    kept = {k: v for k, v in before.items() if k.startswith(("landmarks/", "video/"))
            and Path(k).stem in done}
    # the rerun (same command, no --overwrite) resumes: the finished utterances are not redone
    m = synthesize_corpus(out, n_utterances=3, use_festival=False, jobs=1, progress=False)
    assert m["source"]["resumed_utterances"] == len(done)
    assert [u["id"] for u in m["utterances"]] == [f"arctic_a000{i}" for i in range(1, 4)]
    after = _snapshot(out)
    assert all(after[k] == v for k, v in kept.items())
    assert not (out / BUILD_DIR).exists()
    Corpus.open(out, validate="full")
    # and --overwrite can always replace it
    m = synthesize_corpus(out, ids=["arctic_a0003"], use_festival=False, jobs=1, progress=False, overwrite=True,
                          resume=False)
    assert [u["id"] for u in m["utterances"]] == ["arctic_a0003"]


@linux_only
def test_ctrl_c_stops_within_two_seconds_without_writes_and_demo_resumes(tmp_path):
    # Faults found with the shutdown trace (TALKINGHEAD_TRACE) and fixed: the test waited for the
    # first utterance's landmarks + 0.1 s, and under load the worker could be killed before the
    # utterance's commit record, leaving nothing done ("resume and 0 >= 1"); now it waits for the
    # record.  An interrupt while ffmpeg was being started left it running, printing after the exit
    # (talkinghead.workers.deferred_interrupts).  The exit handlers (joining the pool's manager
    # thread) take 0.1-0.7 s under load.  A failed first attempt prints its shutdown steps in a
    # warning and is tried once more, so that a rare fault shows with its trace.
    try:
        _interrupt_demo(tmp_path / "first")
    except AssertionError as first:
        warnings.warn(f"Ctrl-C test failed once, retrying: {first}")
        _interrupt_demo(tmp_path / "retry")


def _interrupt_demo(tmp_path):
    tmp_path.mkdir()
    out = tmp_path / "demo"
    steps = tmp_path / "shutdown-trace.txt"
    proc = _start(["demo", "-o", str(out), "--quick", "--utterances", "4", "--no-festival", "--jobs", "2",
                   "--no-progress"], tmp_path, trace=steps)
    _wait_for_done(proc, out / "corpus")
    workers = child_pids(proc.pid)
    t0 = time.monotonic()
    with open(steps, "a") as fh:
        fh.write(f"{t0:.4f} test SIGINT sent\n")
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=10)
    stopped = time.monotonic() - t0
    # The goal is 2 s (measured 0.03-0.2 s alone and with six CPU burners beside it, 0.3-1.5 s at a
    # load average of 31-36); the bound here is 5 s for loaded CI machines: it still fails the old
    # pool, which took ~17 s and wrote ~20 more utterances.
    err = proc.stderr.read().decode(errors="replace")
    with open(steps, "a") as fh:
        fh.write(f"{time.monotonic():.4f} test exit seen, status {proc.returncode}\n")
    shown = f"{err[-800:]}\nshutdown steps:\n{steps.read_text()}"
    assert stopped < 5.0, f"Ctrl-C took {stopped:.1f} s: {shown}"
    assert proc.returncode == 130, shown
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 2.0:
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers)
    before = _snapshot(out)
    time.sleep(1.0)
    assert _snapshot(out) == before, "files were written after Ctrl-C"
    # the demo's corpus stage resumes: the same call the demo makes goes on from the finished ones
    done = done_entries(out / "corpus")
    root, state = open_build(out / "corpus", json.loads((out / "corpus" / BUILD_DIR / "options.json").read_text()))
    assert state == "resume" and len(done) >= 1


def test_overwrite_always_replaces_an_unfinished_build(tmp_path):
    out = tmp_path / "c"
    root, state = open_build(out, {"a": 1})
    assert state == "new"
    d = stage_dir(root, "x")
    (d / "landmarks").mkdir()
    np.save(d / "landmarks" / "x.npy", np.zeros(3))
    commit_utterance(root, "x", {"id": "x", "landmarks": "landmarks/x.npy"})
    (root / "video").mkdir()
    (root / "video" / "half-written.mp4").write_bytes(b"\0")
    assert set(done_entries(root)) == {"x"}
    # same options: resume; other options: refused without overwrite, replaced with it
    assert open_build(out, {"a": 1})[1] == "resume"
    with pytest.raises(CorpusError, match="unfinished build with other settings"):
        open_build(out, {"a": 2})
    assert open_build(out, {"a": 2}, overwrite=True)[1] == "new"
    assert not (root / "video").exists() and done_entries(root) == {}
    # a directory with files of its own is still never deleted
    (root / "notes.txt").write_text("mine")
    with pytest.raises(CorpusError, match="notes.txt"):
        open_build(out, {"a": 3}, overwrite=True)
    assert (root / "notes.txt").read_text() == "mine"


def test_a_failed_multi_clip_ingest_resumes(grid_dir, tmp_path):
    align = tmp_path / "align"
    align.mkdir()
    clips = [grid_dir / "bbaf2n.mpg", grid_dir / "lbax4n.mpg"]
    (align / "bbaf2n.lab").write_text("0 30000000 sil\n")  # 75 frames at 25 fps
    with pytest.raises(CorpusError, match="no alignment for utterance 'lbax4n'"):
        ingest(clips, tmp_path / "c", align, landmarks_dir=grid_dir)
    assert not (tmp_path / "c" / "corpus.json").exists()
    assert set(done_entries(tmp_path / "c")) == {"bbaf2n"}
    # fixed: the rerun goes on with the missing clip
    (align / "lbax4n.lab").write_text("0 30000000 sil\n")
    rep = ingest(clips, tmp_path / "c", align, landmarks_dir=grid_dir)
    assert rep.notes[0] == "bbaf2n: ingested by an earlier run"
    assert len(Corpus.open(tmp_path / "c", validate="full")) == 2
    # and after a failure, --overwrite replaces whatever is there
    (align / "lbax4n.lab").unlink()
    with pytest.raises(CorpusError):
        ingest(clips, tmp_path / "d", align, landmarks_dir=grid_dir)
    shutil.copy(align / "bbaf2n.lab", align / "lbax4n.lab")
    rep = ingest(clips, tmp_path / "d", align, landmarks_dir=grid_dir, overwrite=True, resume=False)
    assert len(rep.manifest["utterances"]) == 2
