"""End-to-end ``talkinghead render`` on a GRID clip (tests/data/faces/grid, read-only)."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from talkinghead.aam.landmarks import read_landmark_sequence
from talkinghead.aam.model import AAM
from talkinghead.cli import main
from talkinghead.render.cli import load_params, output_kind
from talkinghead.errors import FileFormatError, RenderError
from talkinghead.video import media_duration, read_audio, read_frames, video_info, write_wav

GRID = Path(__file__).parents[1] / "data" / "faces" / "grid"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    clip = GRID / "bbaf2n.mpg"
    if not clip.exists():
        pytest.skip("GRID fixture missing")
    d = tmp_path_factory.mktemp("render_cli")
    frames = read_frames(clip)
    lm = read_landmark_sequence(GRID / "bbaf2n")
    aam = AAM(n_shape=0.98, n_texture=0.95, n_appearance=0.98).fit(frames, lm)
    aam.save(d / "aam.npz")
    V = aam.project_sequence(frames, lm)
    np.save(d / "V.npy", V[:40])
    t = np.arange(int(2.0 * 16000)) / 16000
    write_wav(d / "a.wav", 0.3 * np.sin(2 * np.pi * 220 * t), 16000)
    return d


def _base(d):
    return ["render", "--aam", str(d / "aam.npz"), "--params", str(d / "V.npy"),
            "--background", str(GRID / "bbaf2n.mpg")]


def test_render_mp4_with_audio(files, capsys):
    out = files / "out.mp4"
    assert main(_base(files) + ["--audio", str(files / "a.wav"), "-o", str(out)]) == 0
    assert "40 frames" in capsys.readouterr().out
    n, secs = media_duration(out)
    assert n == 40 and abs(secs - 1.6) < 1e-6
    wave, sr = read_audio(out)
    assert abs(len(wave) / sr - 1.6) <= 1 / 25
    frames = read_frames(out)
    bg = read_frames(GRID / "bbaf2n.mpg", max_frames=40)
    # the upper face comes from the background unchanged (up to the codec)
    assert np.abs(frames[:, :80].astype(int) - bg[:, :80]).mean() < 3


def test_render_gif_frames_and_side_by_side(files):
    gif = files / "out.gif"
    assert main(_base(files) + ["--blend", "colour", "-o", str(gif)]) == 0
    assert gif.stat().st_size > 0
    d = files / "frames"
    assert main(_base(files) + ["--blend", "poisson", "--selection", "pingpong", "-o", str(d) + "/"]) == 0
    assert video_info(d).n_frames == 40
    sbs = files / "sbs.mp4"
    np.save(files / "V2.npy", np.load(files / "V.npy")[::-1].copy())
    assert main(_base(files) + ["--compare", str(files / "V2.npy"), "--captions", "BLSTM,reversed", "-o", str(sbs)]) == 0
    info = video_info(sbs)
    assert info.n_frames == 40 and info.width == 2 * 360 + 4 and info.height == 288 + 24


def test_render_errors_exit_2_with_a_message(files, tmp_path, capsys):
    lonely = tmp_path / "clip.mpg"
    shutil.copy(GRID / "bbaf2n.mpg", lonely)
    base = ["render", "--aam", str(files / "aam.npz"), "--params", str(files / "V.npy")]
    assert main(base + ["--background", str(lonely), "-o", str(tmp_path / "x.mp4")]) == 2
    assert "no landmarks" in capsys.readouterr().err
    # 51-point landmarks do not fit the 68-point AAM
    lm = read_landmark_sequence(GRID / "bbaf2n")[:, 17:]
    np.save(tmp_path / "lm51.npy", lm)
    assert main(base + ["--background", str(GRID / "bbaf2n.mpg"), "--landmarks", str(tmp_path / "lm51.npy"),
                        "-o", str(tmp_path / "x.mp4")]) == 2
    assert "51 points" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(_base(files) + ["-o", str(blocker / "x.mp4")]) == 2
    assert "cannot write" in capsys.readouterr().err
    assert main(_base(files) + ["--truth", str(GRID / "bbaf2n.mpg"), "-o", str(tmp_path / "t.mp4")]) == 2
    assert "ended after 40 frames" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob(".*"))


def test_load_params_and_output_kind(tmp_path):
    np.savez(tmp_path / "p.npz", V=np.zeros((3, 4)), other=np.ones(2))
    assert load_params(tmp_path / "p.npz").shape == (3, 4)
    np.savez(tmp_path / "q.npz", a=np.zeros((3, 4)), b=np.zeros((3, 4)))
    with pytest.raises(FileFormatError, match="q.npz"):
        load_params(tmp_path / "q.npz")
    np.save(tmp_path / "r.npy", np.zeros(5))
    with pytest.raises(FileFormatError, match=r"\(T, n_a\)"):
        load_params(tmp_path / "r.npy")
    (tmp_path / "t.npy").write_text("V = 1 2 3\n")
    with pytest.raises(FileFormatError, match=r"t\.npy: not a \.npy or \.npz file"):
        load_params(tmp_path / "t.npy")
    assert output_kind("a.mp4") == "video" and output_kind("a.gif") == "gif" and output_kind("dir/") == "frames"
    with pytest.raises(RenderError, match="unknown output type"):
        output_kind("a.avi")


def test_render_with_a_corpus_utterance_as_background(files, tmp_path, capsys):
    from talkinghead.corpus.build import write_utterance
    from talkinghead.corpus.format import write_manifest
    from talkinghead.labels.alignment import Alignment, Segment

    frames = read_frames(GRID / "bbaf2n.mpg", max_frames=30)
    lm = read_landmark_sequence(GRID / "bbaf2n")[:30]
    al = Alignment(segments=(Segment(0, 30 * 400_000, "pau"),))
    root = tmp_path / "corpus"
    entry = write_utterance(root, "u1", frames, lm, al, fps=25)
    write_manifest(root, "grid-one", 25, (360, 288), "arpabet", [entry])
    out = tmp_path / "c.mp4"
    assert main(_base(files)[:-1] + [str(root), "--utterance", "u1", "-o", str(out)]) == 0
    assert media_duration(out)[0] == 40  # 40 parameter frames on a 30-frame background: ping-pong
    assert main(_base(files)[:-1] + [str(root), "--utterance", "nope", "-o", str(out)]) == 2
    assert "no utterance 'nope'" in capsys.readouterr().err


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_stop_a_render_like_ctrl_c_leaving_no_temporary_files(files, tmp_path, sig):
    import os
    import signal
    import subprocess
    import sys
    import time

    V = np.load(files / "V.npy")
    np.save(tmp_path / "long.npy", np.tile(V, (50, 1)))  # 2000 frames: still rendering when the signal comes
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    cmd = [sys.executable, "-m", "talkinghead", "render", "--aam", str(files / "aam.npz"), "--params",
           str(tmp_path / "long.npy"), "--background", str(GRID / "bbaf2n.mpg"), "--audio", str(files / "a.wav"),
           "--no-progress", "-o", str(out_dir / "out.mp4")]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 60
    while not any(p.name.startswith("talkinghead-mux-") for p in out_dir.iterdir()):  # encoding has begun
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() else "slow"
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + getattr(signal, sig), err
    assert err.strip().splitlines()[-1] == f"talkinghead: terminated ({sig})", err
    assert list(out_dir.iterdir()) == []  # neither .out.*.tmp.mp4 nor talkinghead-mux-*/


def test_huge_finite_parameters_are_clipped_with_a_warning_naming_the_frames(files, tmp_path, caplog):
    V = np.load(files / "V.npy")[:6].copy()
    V[2] = 1e12
    V[4, 0] = -1e9
    np.save(tmp_path / "huge.npy", V)
    with caplog.at_level("WARNING"):
        assert main(_base(files)[:4] + [str(tmp_path / "huge.npy")] + _base(files)[5:] +
                    ["--no-progress", "-o", str(tmp_path / "o.mp4")]) == 0
    assert "2 frame(s) (2, 4)" in caplog.text and "clipped to +/-10 sd" in caplog.text
    frames = read_frames(tmp_path / "o.mp4")
    assert len(frames) == 6 and np.isfinite(frames).all()
