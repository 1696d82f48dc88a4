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
                 time_scale=GRID_TIME_SCALE, name="grid")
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
    assert al.segments[1].phone == "set" and al.end == 74500 * GRID_TIME_SCALE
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
        ingest([grid_dir / f"{CLIP}.mpg"], tmp_path / "c", align_dir, landmarks_dir=d, time_scale=GRID_TIME_SCALE)


def test_missing_alignment_names_the_id(grid_dir, tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(CorpusError, match="no alignment for utterance 'bbaf2n'"):
        ingest([grid_dir / "bbaf2n.mpg"], tmp_path / "c", tmp_path / "empty", landmarks_dir=grid_dir)


def test_cut_recording_into_sentences(grid_dir, tmp_path):
    """Treat the clip as a long recording of two 'sentences' (its first and second half of words)."""
    from talkinghead.labels import Alignment

    al = read_alignment_file(grid_dir / f"{CLIP}.align", GRID_TIME_SCALE)
    words = [s for s in al.segments if s.phone != "sil"]
    first = Alignment(tuple(words[:3]))
    second = Alignment(tuple(words[3:]))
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
        ingest([bad], tmp_path / "d", align_dir, landmarks_dir=grid_dir, time_scale=GRID_TIME_SCALE)
    assert str(exc.value).count(str(bad)) == 1
