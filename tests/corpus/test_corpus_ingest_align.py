"""``corpus ingest`` of a real GRID clip from its transcript alone (pocketsphinx alignment), and bad
input: each a one-line error, with nothing written."""

import subprocess
import sys

import numpy as np
import pytest

from talkinghead.corpus.format import Corpus
from talkinghead.corpus.ingest import ingest
from talkinghead.errors import CorpusError

pytest.importorskip("pocketsphinx")

CLIP = "id2_vcd_swwp2s"


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "talkinghead", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_ingest_from_a_transcript_alone_gives_a_corpus_that_full_validation_accepts(grid_dir, tmp_path):
    out = tmp_path / "c"
    r = _cli("corpus", "ingest", grid_dir / f"{CLIP}.mpg", "-o", out, "--transcript", "Set white with P two soon.",
             "--landmarks", grid_dir, "--no-progress")
    assert r.returncode == 0, r.stderr + r.stdout
    assert "aligned: 6 words" in r.stdout and "mismatch" in r.stdout
    # the summary: 1.7 s of speech between the silences; 12 distinct phones (s eh t hh w ay ih th p iy uw n)
    speech = [ln for ln in r.stdout.splitlines() if ln.startswith("speech: ")]
    assert speech and speech[0].startswith("speech: 0.03 min (of 0.05 min of video); phones covered: 12 of 39"), speech
    assert "warning: 0.03 min of speech is too little to train on" in r.stdout
    info = _cli("corpus", "info", out, "--check", "full")
    assert info.returncode == 0 and "validation: full" in info.stdout, info.stderr
    c = Corpus.open(out, validate="full")
    u = c[CLIP]
    assert u.transcript == "set white with p two soon"
    assert (out / "alignments" / f"{CLIP}.lab").exists() and u.extra["alignment_mismatch"] < 13
    al = u.load_alignment()
    assert [w for w in al.segments if w.phone != "sil"][0].phone == "s"
    # the stored .lab becomes a Praat TextGrid through `talkinghead labels`
    tg = tmp_path / "a.TextGrid"
    r = _cli("labels", out / "alignments" / f"{CLIP}.lab", "--textgrid", tg)
    assert r.returncode == 0, r.stderr
    assert 'class = "IntervalTier"' in tg.read_text() and '"s"' in tg.read_text()


def _refused(tmp_path, match, **kw):
    out = tmp_path / "out"
    with pytest.raises(CorpusError, match=match) as e:
        ingest(out=out, **kw)
    assert "\n" not in str(e.value)
    assert not out.exists(), "a refused ingest wrote its output directory"
    return e


def test_a_clip_without_audio_is_refused(grid_dir, tmp_path):
    from talkinghead.video import read_frames, write_video

    silent = tmp_path / f"{CLIP}.mp4"
    write_video(silent, read_frames(grid_dir / f"{CLIP}.mpg"), fps=25)
    _refused(tmp_path, rf"^\S*{CLIP}\.mp4: no audio track to align", videos=[silent],
             transcripts="set white with p two soon", landmarks_dir=grid_dir)


def test_an_empty_transcript_is_refused(grid_dir, tmp_path):
    d = tmp_path / "txt"
    d.mkdir()
    (d / f"{CLIP}.txt").write_text("  \n")
    _refused(tmp_path, rf"^\S*{CLIP}\.txt: the transcript is empty", videos=[grid_dir / f"{CLIP}.mpg"],
             transcripts=d, landmarks_dir=grid_dir)


def test_a_transcript_of_a_different_sentence_is_refused(grid_dir, tmp_path):
    _refused(tmp_path, rf"^\S*{CLIP}\.mpg: the transcript does not fit the audio",
             videos=[grid_dir / f"{CLIP}.mpg"], transcripts="lay blue at x four now", landmarks_dir=grid_dir)


def test_unknown_words_without_festival_are_refused_naming_them(grid_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("TALKINGHEAD_FESTIVAL", str(tmp_path / "no-festival"))
    _refused(tmp_path, r"words not in the pronunciation dictionary \(CMUdict\): \['quuxly'\]",
             videos=[grid_dir / f"{CLIP}.mpg"], transcripts="set white with p two quuxly", landmarks_dir=grid_dir)


def test_a_video_with_no_face_is_refused(grid_dir, tmp_path):
    pytest.importorskip("mediapipe")
    from talkinghead.video import read_audio, write_video

    blank = tmp_path / "noface.mp4"
    frames = [np.full((288, 360, 3), (40, 60, 160), np.uint8)] * 75  # GRID's blue backdrop, nobody in front
    write_video(blank, frames, fps=25, audio=read_audio(grid_dir / f"{CLIP}.mpg"))
    _refused(tmp_path, r"^\S*noface\.mp4: no face found in any of the 75 frames", videos=[blank],
             transcripts="set white with p two soon", tracker="mediapipe")


def test_ingest_with_the_tracker_stores_the_pose_and_confidence(grid_dir, tmp_path):
    pytest.importorskip("mediapipe")
    from talkinghead.fileio import load_npz

    rep = ingest([grid_dir / f"{CLIP}.mpg"], tmp_path / "c", transcripts="set white with p two soon",
                 tracker="mediapipe")
    u = Corpus.open(tmp_path / "c", validate="full")[CLIP]
    arrays, meta = load_npz(tmp_path / "c" / u.extra["tracking"], "talkinghead-tracking", (1,))
    assert meta["pose"] == "3d" and arrays["mesh"].shape == (75, 478, 3) and arrays["found"].all()
    assert u.extra["interpolated_frames"] == 0 and u.extra["turned_frames"] == []
    angles = np.degrees(np.arcsin(np.clip(-arrays["pose_rotation"][:, 2, 0], -1, 1)))
    assert np.abs(angles).max() < 20  # a frontal GRID speaker
    assert "turned" not in rep.notes[0]
