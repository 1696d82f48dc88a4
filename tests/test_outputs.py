"""The one rule for outputs (talkinghead.outputs): no command writes over, into or deletes its
inputs; one writer per output directory; no writes through a symlink leaving a corpus."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from talkinghead.cli import main
from talkinghead.errors import DirectoryInUseError, OutputError
from talkinghead.outputs import LOCK_NAME, check_output, directory_lock, same_file, symlinks_leaving

LAB = "0 1000000 sil\n1000000 3000000 hh\n3000000 5000000 ax\n5000000 6000000 sil\n"


def _one_line_refusal(capsys, argv, *needles):
    """Run the CLI: exit 2 and one stderr line holding every needle."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for n in needles:
        assert n in err, err
    return err


# ----------------------------------------------------------------------------- output = input

def test_labels_npy_equal_to_the_alignment_is_refused_and_the_file_kept(tmp_path, capsys):
    lab = tmp_path / "a.npy"  # an alignment with an odd name: the reader detects the format
    lab.write_text(LAB)
    _one_line_refusal(capsys, ["labels", str(lab), "--npy", str(lab)], "is the input FILE", str(lab))
    assert lab.read_text() == LAB


def test_labels_npy_with_a_wrong_suffix_is_refused_before_writing(tmp_path, capsys):
    lab = tmp_path / "a.lab"
    lab.write_text(LAB)
    _one_line_refusal(capsys, ["labels", str(lab), "--npy", str(tmp_path / "L.txt")], ".npy")
    assert not (tmp_path / "L.txt").exists()


def test_labels_npy_through_a_symlink_or_hard_link_to_the_input_is_refused(tmp_path, capsys):
    lab = tmp_path / "a.lab"
    lab.write_text(LAB)
    (tmp_path / "alias.npy").symlink_to(lab)
    os.link(lab, tmp_path / "hard.npy")
    for out in ("alias.npy", "hard.npy"):
        _one_line_refusal(capsys, ["labels", str(lab), "--npy", str(tmp_path / out)], "is the input")
    assert lab.read_text() == LAB


def test_aam_build_output_equal_to_landmarks_or_inside_frames_is_refused(tmp_path, capsys):
    lm = tmp_path / "lm.npy"
    np.save(lm, np.zeros((3, 68, 2)))
    before = lm.read_bytes()
    frames = tmp_path / "frames"
    frames.mkdir()
    _one_line_refusal(capsys, ["aam", "build", "--frames", str(frames), "--landmarks", str(lm), "-o", str(lm)],
                      "is the input --landmarks")
    _one_line_refusal(capsys, ["aam", "build", "--frames", str(frames), "--landmarks", str(lm),
                               "-o", str(frames / "aam.npz")], "inside the input --frames")
    _one_line_refusal(capsys, ["aam", "build", "--frames", str(frames), "--landmarks", str(lm),
                               "-o", str(tmp_path / "aam.png")], "must end in .npz")
    assert lm.read_bytes() == before and os.listdir(frames) == []


def test_aam_show_and_project_refuse_their_own_inputs(tmp_path, capsys):
    model = tmp_path / "aam.npz"
    model.write_bytes(b"PK not really")
    _one_line_refusal(capsys, ["aam", "show", str(model), "-o", str(model)], "is the input MODEL")
    _one_line_refusal(capsys, ["aam", "show", str(model), "-o", str(tmp_path / "modes.npz")], "must end in .png")
    lm = tmp_path / "lm.npy"
    np.save(lm, np.zeros((3, 68, 2)))
    _one_line_refusal(capsys, ["aam", "project", str(model), "--frames", "v.mp4", "--landmarks", str(lm),
                               "-o", str(lm)], "is the input --landmarks")
    assert model.read_bytes() == b"PK not really"


def test_render_output_equal_to_the_background_is_refused_before_loading(tmp_path, capsys):
    bg = tmp_path / "bg.mp4"
    bg.write_bytes(b"not decoded: the refusal comes first")
    _one_line_refusal(capsys, ["render", "--aam", "missing.npz", "--params", "missing.npy", "--background", str(bg),
                               "-o", str(bg)], "is the input --background")
    # the same file named another way (./ and ..)
    alias = tmp_path / "sub" / ".." / "bg.mp4"
    (tmp_path / "sub").mkdir()
    _one_line_refusal(capsys, ["render", "--aam", "m.npz", "--params", "p.npy", "--background", str(bg),
                               "-o", str(alias)], "is the input --background")
    assert bg.read_bytes() == b"not decoded: the refusal comes first"


def test_compare_output_equal_to_a_run_model_is_refused(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.npz").write_bytes(b"model bytes")
    _one_line_refusal(capsys, ["compare", str(run), "--corpus", str(tmp_path / "c"), "-o", str(run / "model.npz")],
                      "inside the input RUN")
    _one_line_refusal(capsys, ["compare", str(run), "--corpus", str(run / "c"), "-o", str(tmp_path / "t.npz")],
                      "must end in .json")
    assert (run / "model.npz").read_bytes() == b"model bytes"


def test_ingest_overwrite_with_inputs_inside_the_corpus_refuses_before_deleting(tmp_path):
    from talkinghead.corpus.ingest import ingest

    c = tmp_path / "C"
    (c / "video").mkdir(parents=True)
    (c / "alignments").mkdir()
    (c / "corpus.json").write_text("{}")
    (c / "video" / "u1.mp4").write_bytes(b"the user's only copy")
    (c / "alignments" / "u1.lab").write_text(LAB)
    with pytest.raises(OutputError, match="lies inside .*C, which -o would replace"):
        ingest([c / "video" / "u1.mp4"], c, c / "alignments", landmarks_dir=tmp_path, overwrite=True)
    assert (c / "video" / "u1.mp4").read_bytes() == b"the user's only copy"
    assert (c / "alignments" / "u1.lab").read_text() == LAB and (c / "corpus.json").exists()


def test_check_output_equal_inside_replaces_and_suffix_rules(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    f = d / "x.lab"
    f.write_text("x")
    assert check_output(tmp_path / "y.npy", {"FILE": f}, suffixes=(".npy",)) == tmp_path / "y.npy"
    with pytest.raises(OutputError, match="is the input FILE"):
        check_output(f, {"FILE": f})
    with pytest.raises(OutputError, match="inside the input DIR"):
        check_output(d / "sub" / "o.npy", {"DIR": d})
    with pytest.raises(OutputError, match="would replace"):
        check_output(tmp_path, {"FILE": f}, replaces=True)
    with pytest.raises(OutputError, match="no suffix"):
        check_output(tmp_path / "noext", {}, suffixes=(".npz",))
    check_output(d, {}, suffixes=(".mp4", ""))  # an existing directory where one is allowed
    check_output(tmp_path / "o.npy", {"NONE": None, "LIST": [None, tmp_path / "other"]})
    assert same_file(f, d / "." / "x.lab") and not same_file(f, d / "y")


# ----------------------------------------------------------------------------- the lock

_HOLDER = textwrap.dedent("""
    import sys, time
    from talkinghead.outputs import directory_lock
    with directory_lock(sys.argv[1], "run"):
        print("held", flush=True)
        time.sleep(60)
""")


def _hold(d):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(d)], stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_writer_is_told_the_pid_and_a_dead_writers_lock_is_taken_over(tmp_path):
    d = tmp_path / "run"
    proc = _hold(d)
    try:
        with pytest.raises(DirectoryInUseError, match=rf"run: run in use by PID {proc.pid} since \d{{4}}-"):
            with directory_lock(d, "run"):
                pass
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert (d / LOCK_NAME).exists()  # a killed holder leaves its file ...
    with directory_lock(d, "run"):  # ... but not its lock: the kernel dropped it
        assert json.loads((d / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert not (d / LOCK_NAME).exists()


def test_a_lock_file_of_a_dead_pid_without_flock_is_taken_over_and_a_file_is_no_directory(tmp_path):
    d = tmp_path / "k"
    d.mkdir()
    (d / LOCK_NAME).write_text(json.dumps({"pid": 999999, "since": 0, "host": "x"}))
    with directory_lock(d):
        pass
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputError, match="not a directory"):
        with directory_lock(tmp_path / "f"):
            pass


def test_two_corpus_builds_into_one_directory_at_once_the_second_is_refused(tmp_path, capsys):
    d = tmp_path / "corpus"
    proc = _hold(d)
    try:
        err = _one_line_refusal(capsys, ["corpus", "synth", "-o", str(d), "--utterances", "1", "--no-festival",
                                         "--no-progress"], f"in use by PID {proc.pid}")
        assert err.startswith(f"talkinghead: error: {d}: corpus in use")
    finally:
        proc.kill()
        proc.wait()


def test_a_lock_that_made_its_directory_removes_it_when_nothing_was_written(tmp_path):
    with directory_lock(tmp_path / "new"):
        assert (tmp_path / "new").is_dir()
    assert not (tmp_path / "new").exists()


# ----------------------------------------------------------------------------- symlinks

def test_corpus_overwrite_through_a_video_symlink_leaving_the_corpus_keeps_the_users_files(tmp_path):
    from talkinghead.corpus.staging import open_build

    mine = tmp_path / "my_videos"
    mine.mkdir()
    (mine / "holiday.mp4").write_bytes(b"irreplaceable")
    c = tmp_path / "C"
    c.mkdir()
    (c / "corpus.json").write_text("{}")
    (c / "video").symlink_to(mine)
    with pytest.raises(OutputError, match=r"video is a symlink to .*my_videos, outside the corpus"):
        open_build(c, {"x": 1}, overwrite=True)
    assert (mine / "holiday.mp4").read_bytes() == b"irreplaceable"
    assert symlinks_leaving(c) == [(c / "video", mine.resolve())]
    os.unlink(c / "video")
    (c / "video").mkdir()
    (c / "video" / "inner").symlink_to(c / "video")  # a link inside the tree is fine
    assert symlinks_leaving(c) == []


def test_feature_cache_through_a_symlink_leaving_the_corpus_is_refused(tmp_path):
    from types import SimpleNamespace

    from talkinghead.corpus.features import FeatureExtractor

    c = tmp_path / "c"
    c.mkdir()
    corpus = SimpleNamespace(root=c, fps=25.0)  # all that the cache directory depends on
    assert FeatureExtractor().directory(corpus).parent == c / "cache" / "features"
    (tmp_path / "elsewhere").mkdir()
    (c / "cache").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(OutputError, match="outside the corpus"):
        FeatureExtractor().directory(corpus)
    assert os.listdir(tmp_path / "elsewhere") == []


@pytest.mark.parametrize("argv", [["demo", "-o", "{d}", "--quick", "--no-progress"],
                                  ["sweep", "{corpus}", "-o", "{d}", "--topologies", "F", "--nodes", "4"]])
def test_a_demo_or_sweep_into_a_directory_in_use_is_one_line(tmp_path, capsys, argv):
    d = tmp_path / "out"
    proc = _hold(d)
    try:
        _one_line_refusal(capsys, [a.format(d=d, corpus=tmp_path / "c") for a in argv], f"in use by PID {proc.pid}")
    finally:
        proc.kill()
        proc.wait()
