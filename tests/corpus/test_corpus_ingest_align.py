"""``corpus ingest`` of a real GRID clip from its transcript alone (pocketsphinx alignment), and bad
input: each a one-line error, with nothing written."""

import subprocess
import sys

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
