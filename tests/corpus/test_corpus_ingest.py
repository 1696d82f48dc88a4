"""Ingesting real recordings: GRID clips with their detector landmarks and word alignment."""

import shutil

import numpy as np
import pytest

from talkinghead.aam.landmarks import read_landmark_sequence
from talkinghead.corpus.format import Corpus
from talkinghead.corpus.ingest import GRID_TIME_SCALE, cut_recording, ingest, read_alignment_file
from talkinghead.errors import CorpusError
from talkinghead.video import read_frames

CLIP = "id2_vcd_swwp2s"


@pytest.fixture
def align_dir(grid_dir, tmp_path):
    d = tmp_path / "align"
    d.mkdir()
    shutil.copy(grid_dir / f"{CLIP}.align", d)
    return d


def test_ingest_grid_clip(grid_dir, align_dir, tmp_path):
    rep = ingest([grid_dir / f"{CLIP}.mpg"], tmp_path / "c", align_dir, landmarks_dir=grid_dir,
                 time_scale=GRID_TIME_SCALE, name="grid", word_alignments=True)
    assert len(rep.notes) == 1
    c = Corpus.open(tmp_path / "c", validate="full")
    u = c[CLIP]
    assert u.n_frames == 75 and c.frame_size == (360, 288)
    # landmarks are the given .pts files (1-based on disk, 0-based here), unchanged
    given = read_landmark_sequence(grid_dir / CLIP)
    assert np.array_equal(u.load_landmarks(), given)
    # the video is copied bit for bit, so frames still match the landmarks' source
    assert (tmp_path / "c" / "video" / f"{CLIP}.mpg").read_bytes() == (grid_dir / f"{CLIP}.mpg").read_bytes()
    al = u.load_alignment()
    assert al.phones[1:4] == ["s", "eh", "t"] and al.end == 74500 * GRID_TIME_SCALE  # "set", spread
    assert "set white with p" in u.transcript or u.transcript == ""


def test_wrong_time_unit_is_explained(grid_dir, align_dir, tmp_path):
    with pytest.raises(CorpusError, match="time-scale 400"):
        ingest([grid_dir / f"{CLIP}.mpg"], tmp_path / "c", align_dir, landmarks_dir=grid_dir)
    assert not (tmp_path / "c" / "corpus.json").exists()


def test_landmark_count_mismatch(grid_dir, align_dir, tmp_path):
    lm = read_landmark_sequence(grid_dir / CLIP)
    d = tmp_path / "lm"
    d.mkdir()
    np.save(d / f"{CLIP}.npy", lm[:70])
    with pytest.raises(CorpusError, match="75 frames but the landmarks have 70"):
        ingest([grid_dir / f"{CLIP}.mpg"], tmp_path / "c", align_dir, landmarks_dir=d, time_scale=GRID_TIME_SCALE,
               word_alignments=True)


def test_missing_alignment_names_the_id(grid_dir, tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(CorpusError, match="no alignment for utterance 'bbaf2n'"):
        ingest([grid_dir / "bbaf2n.mpg"], tmp_path / "c", tmp_path / "empty", landmarks_dir=grid_dir)


def test_cut_recording_into_sentences(grid_dir, tmp_path):
    """Treat the clip as a long recording of two 'sentences' (its first and second half of words)."""
    from talkinghead.labels import Alignment

    al = read_alignment_file(grid_dir / f"{CLIP}.align", GRID_TIME_SCALE, word_alignments=True)
    w = al.words

    def phones(a, b):
        return Alignment(tuple(s for s in al.segments if a.start <= s.start and s.end <= b.end))

    first, second = phones(w[0], w[2]), phones(w[3], w[-1])
    lm = read_landmark_sequence(grid_dir / CLIP)
    m = cut_recording(grid_dir / f"{CLIP}.mpg", [("s1", first), ("s2", second)], tmp_path / "cut", lm)
    c = Corpus.open(tmp_path / "cut", validate="full")
    frames = read_frames(grid_dir / f"{CLIP}.mpg")
    for uid, a in (("s1", first), ("s2", second)):
        u = c[uid]
        f0 = int(np.ceil(a.start * 1e-7 * 25 - 0.5 - 1e-9))
        assert np.array_equal(u.load_landmarks(), lm[f0:f0 + u.n_frames])
        shifted = u.load_alignment()
        assert shifted.start == max(a.start - f0 * 400_000, 0)  # one frame = 400,000 units of 100 ns
        # re-encoded frames stay close to the original ones
        got = read_frames(u.video).astype(float)
        assert np.abs(got - frames[f0:f0 + u.n_frames]).mean() < 6
        assert u.audio is not None
    assert len(m["utterances"]) == 2


def test_missing_or_unreadable_video_is_named_once_and_makes_no_corpus(grid_dir, align_dir, tmp_path):
    with pytest.raises(CorpusError, match=r"^\S*nothere\.mpg: no such video file$"):
        ingest([tmp_path / "nothere.mpg"], tmp_path / "c", align_dir, landmarks_dir=grid_dir)
    assert not (tmp_path / "c").exists()
    bad = tmp_path / f"{CLIP}.mp4"
    bad.write_text("not a video")
    with pytest.raises(CorpusError, match="cannot open video") as exc:
        ingest([bad], tmp_path / "d", align_dir, landmarks_dir=grid_dir, time_scale=GRID_TIME_SCALE,
               word_alignments=True)
    assert str(exc.value).count(str(bad)) == 1


# ----------------------------------------------------------------------------- word-level alignments (issue 13.8)

def test_word_level_alignment_is_refused_at_ingest_naming_the_words_and_the_option(grid_dir, align_dir, tmp_path):
    with pytest.raises(CorpusError, match=r"not arpabet phones: \['set', 'soon', 'two', 'white', 'with'\].*"
                       "--word-alignments") as e:
        ingest([grid_dir / f"{CLIP}.mpg"], tmp_path / "c", align_dir, landmarks_dir=grid_dir,
               time_scale=GRID_TIME_SCALE)
    assert f"{CLIP}.align" in str(e.value) and "mapping=" not in str(e.value)
    assert not (tmp_path / "c" / "corpus.json").exists()


@pytest.mark.parametrize("festival", [False, "auto"])
def test_word_alignments_spread_phones_over_each_word_by_the_duration_model(grid_dir, festival):
    from talkinghead.labels import ARPABET, read_alignment
    from talkinghead.labels.durations import mean_durations
    from talkinghead.labels.words import spread_words, unknown_symbols

    raw = read_alignment(grid_dir / f"{CLIP}.align")
    al = spread_words(raw, festival=festival)
    assert unknown_symbols(al) == [] and unknown_symbols(raw) != []
    # every word keeps its interval exactly and is tiled by its phones, in order, without gaps
    assert [w.phone for w in al.words] == ["set", "white", "with", "p", "two", "soon"]
    assert al.start == raw.start and al.end == raw.end
    for w in al.words:
        inside = [s for s in al.segments if w.start <= s.start < w.end]
        assert inside[0].start == w.start and inside[-1].end == w.end
        assert all(a.end == b.start for a, b in zip(inside, inside[1:]))
    assert [s.phone for s in al.segments if al.words[3].start <= s.start < al.words[3].end] == ["p", "iy"]
    # lengths in proportion to the mean phone durations (to rounding)
    means = mean_durations(ARPABET)
    soon = [s for s in al.segments if al.words[5].start <= s.start < al.words[5].end]
    total = sum(means[ARPABET.normalise(s.phone)] for s in soon)
    for s in soon:
        want = al.words[5].duration * means[ARPABET.normalise(s.phone)] / total
        assert abs(s.duration - want) <= 1.0


def test_unknown_words_without_festival_are_named():
    from talkinghead.errors import TTSError
    from talkinghead.labels import Alignment, Segment
    from talkinghead.labels.words import spread_words

    al = Alignment((Segment(0, 1000, "sil"), Segment(1000, 5000, "zorkmid"), Segment(5000, 9000, "blorb")))
    with pytest.raises(TTSError, match=r"\['blorb', 'zorkmid'\].*install Festival"):
        spread_words(al, festival=False)


def test_a_corpus_with_word_alignments_fails_to_open_not_at_training(grid_dir, align_dir, tmp_path):
    """A corpus ingested before the check (words in its .lab files) is refused when opened."""
    import json

    from talkinghead.labels import read_alignment, write_lab
    from talkinghead.labels.alignment import scale_alignment

    ingest([grid_dir / f"{CLIP}.mpg"], tmp_path / "c", align_dir, landmarks_dir=grid_dir,
           time_scale=GRID_TIME_SCALE, word_alignments=True)
    m = json.loads((tmp_path / "c" / "corpus.json").read_text())
    write_lab(scale_alignment(read_alignment(grid_dir / f"{CLIP}.align"), GRID_TIME_SCALE),
              tmp_path / "c" / m["utterances"][0]["alignment"])
    with pytest.raises(CorpusError, match="not arpabet phones.*--word-alignments"):
        Corpus.open(tmp_path / "c")


@pytest.mark.parametrize("stem", ["my clip", ".hidden", "caf\u00e9"])
def test_a_video_whose_stem_is_not_a_safe_id_is_refused_before_any_work(grid_dir, align_dir, tmp_path, stem):
    """Issue 13.4: the file stem becomes the utterance id, which names files in the corpus."""
    video = tmp_path / f"{stem}.mpg"
    shutil.copy(grid_dir / f"{CLIP}.mpg", video)
    with pytest.raises(CorpusError, match="is not allowed") as e:
        ingest([video], tmp_path / "c", align_dir, landmarks_dir=grid_dir, time_scale=GRID_TIME_SCALE,
               word_alignments=True)
    assert repr(stem) in str(e.value) and not (tmp_path / "c").exists()


def test_ingest_takes_one_htk_master_label_file_for_all_utterances(grid_dir, tmp_path):
    lines = (grid_dir / f"{CLIP}.align").read_text().split("\n")
    mlf = tmp_path / "all.mlf"
    mlf.write_text('#!MLF!#\n"*/other.lab"\n0 100 sil\n.\n' + f'"*/{CLIP}.lab"\n' +
                   "\n".join(ln for ln in lines if ln.strip()) + "\n.\n")
    rep = ingest([grid_dir / f"{CLIP}.mpg"], tmp_path / "c", mlf, landmarks_dir=grid_dir,
                 time_scale=GRID_TIME_SCALE, word_alignments=True)
    from_dir = read_alignment_file(grid_dir / f"{CLIP}.align", GRID_TIME_SCALE, True)
    got = Corpus.open(tmp_path / "c")[CLIP].load_alignment()
    assert len(rep.manifest["utterances"]) == 1
    assert [(s.start, s.end, s.phone) for s in got.segments] == [(s.start, s.end, s.phone) for s in from_dir.segments]
    with pytest.raises(CorpusError, match=r"no alignment for utterance 'bbaf2n' in the MLF file"):
        ingest([grid_dir / "bbaf2n.mpg"], tmp_path / "d", mlf, landmarks_dir=grid_dir)
    (tmp_path / "notmlf.txt").write_text("hello")
    with pytest.raises(CorpusError, match="not an HTK master label file"):
        ingest([grid_dir / "bbaf2n.mpg"], tmp_path / "e", tmp_path / "notmlf.txt", landmarks_dir=grid_dir)
    assert not (tmp_path / "e").exists()  # refused before the corpus directory is made


def test_ingest_caps_an_alignment_at_an_hour_with_the_labels_message_and_takes_max_seconds(grid_dir, tmp_path, capsys):
    from talkinghead.cli import main

    d = tmp_path / "huge"
    d.mkdir()
    (d / f"{CLIP}.lab").write_text("0 1000000000000000 sil\n")   # 1e8 s in 100 ns units
    base = ["corpus", "ingest", str(grid_dir / f"{CLIP}.mpg"), "--alignments", str(d),
            "--landmarks", str(grid_dir), "--no-progress"]
    assert main(base + ["-o", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and f"{d / CLIP}.lab:1: the alignment lasts 1e+08 s" in err
    assert "maximum of 3600 s" in err and "--max-seconds allows more" in err
    # a 3 s GRID clip with its own alignment is refused below a 1 s cap: the option reaches the check
    assert main(["corpus", "ingest", str(grid_dir / f"{CLIP}.mpg"), "--alignments", str(grid_dir),
                 "--landmarks", str(grid_dir), "--time-scale", str(GRID_TIME_SCALE), "--word-alignments",
                 "--no-progress", "--max-seconds", "1", "-o", str(tmp_path / "d")]) == 2
    assert "maximum of 1 s" in capsys.readouterr().err
