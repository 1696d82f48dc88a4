"""talkinghead.system.synthesis: ``synthesize`` and ``talkinghead synthesize`` from text and from
alignments, with the quick demo's run (the session fixture ``demo_dir``)."""

import shutil
from pathlib import Path

import numpy as np
import pytest
from quick_demo import TEXT, frames

from talkinghead.cli import main
from talkinghead.errors import AAMError
from talkinghead.labels import festival_available, frame_count, read_alignment
from talkinghead.system import load_run, open_corpus, synthesize
from talkinghead.video import read_audio

GRID = Path(__file__).resolve().parents[1] / "data" / "faces" / "grid"


def test_synthesize_from_text(demo_dir, tmp_path):
    model, aam = load_run(demo_dir / "run")
    c = open_corpus(demo_dir / "corpus")
    bg = c.split("train")[0]
    r = synthesize(model, aam, TEXT, bg, tmp_path / "hello.mp4")
    n, w, h = frames(r.path)
    assert n == r.n_frames == frame_count(r.alignment, c.fps) == len(r.V)
    assert (w, h) == tuple(c.frame_size) and r.V.shape[1] == aam.n_appearance_
    assert r.audio == festival_available()
    if r.audio:
        wave, sr = read_audio(r.path)
        assert abs(len(wave) / sr - n / c.fps) < 0.1


def test_synthesize_natural_alignment_side_by_side_with_truth(demo_dir, tmp_path):
    model, aam = load_run(demo_dir / "run")
    c = open_corpus(demo_dir / "corpus")
    u = c.split("test")[0]
    r = synthesize(model, aam, u.alignment, c.split("train")[0], tmp_path / "nat.mp4", audio=u.audio,
                   truth=u.video, captions=["recorded", "FBB-8"])
    n, w, _ = frames(r.path)
    assert n == u.n_frames == frame_count(read_alignment(u.alignment), c.fps)
    assert w >= 2 * c.frame_size[0]


def test_synthesize_refuses_an_aam_the_model_was_not_trained_with(demo_dir, tmp_path):
    from talkinghead.aam import AAM
    from talkinghead.video import read_frames

    model, _ = load_run(demo_dir / "run")
    u = open_corpus(demo_dir / "corpus").split("train")[0]
    other = AAM.build(iter(read_frames(u.video, max_frames=20)), u.load_landmarks()[:20], n_shape=2,
                      n_texture=3, n_appearance=0.98)
    with pytest.raises(AAMError, match="AAM"):
        synthesize(model, other, TEXT, u, tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


def test_synthesize_writes_a_gif_by_name(demo_dir, tmp_path):
    model, aam = load_run(demo_dir / "run")
    r = synthesize(model, aam, TEXT, open_corpus(demo_dir / "corpus").split("train")[0], tmp_path / "s.gif",
                   tts="durations")
    from talkinghead.video import read_frames

    assert read_frames(r.path).shape[0] == r.n_frames == len(r.V)


def test_text_is_never_taken_for_a_file_name(demo_dir, tmp_path, monkeypatch, capsys):
    """Issue 13.6: --text over 255 bytes, and --text that names an existing file, are spoken."""
    run = demo_dir / "run"
    monkeypatch.chdir(tmp_path)
    (tmp_path / TEXT).write_text("this is not an alignment\n")
    out = tmp_path / "named.mp4"
    assert main(["synthesize", str(run), "--text", TEXT, "--tts", "durations", "-o", str(out)]) == 0
    long_text = " ".join([TEXT] * 12)
    assert len(long_text.encode()) > 255
    assert main(["synthesize", str(run), "--text", long_text, "--tts", "durations", "-o", str(tmp_path / "long.mp4")]) == 0
    n_named, n_long = frames(out)[0], frames(tmp_path / "long.mp4")[0]
    assert n_long > 10 * n_named > 0
    # the library: a str is text, a Path is an alignment file
    model, aam = load_run(run)
    bg = open_corpus(demo_dir / "corpus").split("train")[0]
    r = synthesize(model, aam, TEXT, bg, tmp_path / "lib.gif", tts="durations")
    assert r.n_frames == n_named


def test_typographic_text_is_spoken_with_and_without_festival(demo_dir, tmp_path):
    """Issue 13.7: curly quotes, dashes and ellipses become ASCII before timing (either TTS)."""
    model, aam = load_run(demo_dir / "run")
    bg = open_corpus(demo_dir / "corpus").split("train")[0]
    fancy = "\u201cAuthor\u201d of the danger trail\u2026"
    r = synthesize(model, aam, fancy, bg, tmp_path / "d.gif", tts="durations")
    assert r.n_frames > 10 and [w.phone for w in r.alignment.words] == ["Author", "of", "the", "danger", "trail"]
    if festival_available():
        r = synthesize(model, aam, "Caf\u00e9 na\u00efve \u2014 \u201cyes\u201d.", bg, tmp_path / "f.gif", tts="festival")
        assert r.n_frames > 10 and r.audio


def test_synthesize_grid_alignment_needs_its_time_scale_and_never_writes_a_stub(demo_dir, tmp_path, capsys, caplog):
    """Issue 13.8: a GRID .align read as 100 ns units lasts 7 ms; refuse it, and accept it with
    --time-scale 400 --word-alignments.  Issue 13.11: its background is another speaker: a warning."""
    import logging

    run, align = demo_dir / "run", GRID / "id2_vcd_swwp2s.align"
    bg = GRID / "id2_vcd_swwp2s.mpg"
    out = tmp_path / "grid.mp4"
    assert main(["synthesize", str(run), "--alignment", str(align), "--background", str(bg), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--time-scale" in err and not out.exists()
    with caplog.at_level(logging.WARNING):
        assert main(["synthesize", str(run), "--alignment", str(align), "--time-scale", "400", "--word-alignments",
                     "--background", str(bg), "-o", str(out), "--save-params", str(tmp_path / "V.npy")]) == 0
    assert frames(out)[0] == 75
    assert "not from the model FBB-8's training corpus" in caplog.text
    # the same warning from `talkinghead render` with the run's AAM (aam.json names its corpus)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        assert main(["render", "--aam", str(run / "aam.npz"), "--params", str(tmp_path / "V.npy"), "--background",
                     str(bg), "-o", str(tmp_path / "r.gif"), "--no-progress"]) == 0
    assert "not from the AAM" in caplog.text and "training corpus" in caplog.text
    # and none for the speaker's own video
    caplog.clear()
    c = open_corpus(demo_dir / "corpus")
    with caplog.at_level(logging.WARNING):
        synthesize(load_run(run)[0], load_run(run)[1], TEXT, c.split("train")[0], tmp_path / "own.gif", tts="durations")
    assert "training corpus" not in caplog.text


def test_an_alignment_that_does_not_fit_its_audio_is_refused(demo_dir, tmp_path):
    from talkinghead.errors import AlignmentError

    c = open_corpus(demo_dir / "corpus")
    if not any(u.audio for u in c):
        pytest.skip("the demo corpus has no audio (no Festival)")
    us = sorted(c, key=lambda u: u.n_frames)
    short, long_ = us[0], us[-1]
    model, aam = load_run(demo_dir / "run")
    with pytest.raises(AlignmentError, match="lasts .* but the audio"):
        synthesize(model, aam, Path(short.alignment), short, tmp_path / "x.gif", audio=long_.audio)
    assert not (tmp_path / "x.gif").exists()


def test_cli_synthesize_default_background_and_params(demo_dir, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(demo_dir / "run", run)
    out, params = tmp_path / "cli.mp4", tmp_path / "V.npy"
    assert main(["synthesize", str(run), "--text", TEXT, "--tts", "durations", "-o", str(out),
                 "--save-params", str(params)]) == 0
    V = np.load(params)
    assert frames(out)[0] == len(V) and "without audio" in capsys.readouterr().out


def test_synthesize_refuses_an_output_over_its_inputs_and_takes_an_empty_directory(demo_dir, tmp_path, capsys):
    run = demo_dir / "run"
    c = open_corpus(demo_dir / "corpus")
    longest = max(c.split("train"), key=lambda u: u.n_frames)        # the default background
    video = Path(longest.video)
    before = video.read_bytes()
    lab = tmp_path / "a.lab"
    lab.write_text("0 2000000 sil\n2000000 4000000 ae\n4000000 6000000 sil\n")
    for out, says in [(video, "lies inside the input --corpus"), (lab, "is the input --alignment"),
                      (run / "model.npz", "is the input RUN")]:
        assert main(["synthesize", str(run), "--alignment", str(lab), "-o", str(out), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.splitlines() == [err] and says in err, err
    assert video.read_bytes() == before
    empty = tmp_path / "frames"
    empty.mkdir()
    assert main(["synthesize", str(run), "--alignment", str(lab), "-o", str(empty), "--no-progress"]) == 0
    assert len(list(empty.glob("*.png"))) == 15


def test_synthesize_caps_an_alignment_at_an_hour_with_the_labels_message_and_takes_max_seconds(
        demo_dir, tmp_path, capsys):
    run, out = demo_dir / "run", tmp_path / "o.mp4"
    huge = tmp_path / "huge.lab"
    huge.write_text("0 1000000000000000 sil\n")   # 1e8 s: 2.5e9 frames if nothing refused it
    assert main(["synthesize", str(run), "--alignment", str(huge), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and f"{huge}:1: the alignment lasts 1e+08 s" in err
    assert "maximum of 3600 s" in err and "--max-seconds allows more" in err and not out.exists()
    speech = tmp_path / "short.lab"
    speech.write_text("0 5000000 sil\n5000000 9000000 hh\n9000000 14000000 ax\n14000000 20000000 sil\n")
    assert main(["synthesize", str(run), "--alignment", str(speech), "--max-seconds", "1", "-o", str(out)]) == 2
    assert "maximum of 1 s" in capsys.readouterr().err and not out.exists()
