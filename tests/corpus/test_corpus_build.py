"""Generating the synthetic corpus (talkinghead.corpus.build)."""

import numpy as np
import pytest

from talkinghead.corpus.build import TRUTH_FORMAT, prepare_output_dir, synthesize_corpus
from talkinghead.corpus.format import Corpus
from talkinghead.errors import CorpusError
from talkinghead.fileio import load_npz
from talkinghead.video import read_frames, video_info


def test_generated_corpus_holds_its_ground_truth(tiny_corpus):
    c = Corpus.open(tiny_corpus)
    assert [u.id for u in c] == ["arctic_a0001", "arctic_a0002", "arctic_a0003"]
    u = c["arctic_a0002"]
    assert u.transcript.startswith("Not at this particular case")
    truth, meta = load_npz(u.extra and (tiny_corpus / u.extra["truth"]), TRUTH_FORMAT, 1)
    T = u.n_frames
    assert truth["params"].shape == (T, 7) and truth["head"].shape == (T, 2, 3)
    lm = u.load_landmarks()
    recon = np.einsum("tij,tnj->tni", truth["head"][:, :, :2], truth["posefree"]) + truth["head"][:, None, :, 2]
    assert np.allclose(lm, recon)
    assert video_info(u.video).n_frames == T
    assert meta["seed"] == 7 and meta["index"] == 1


def test_video_shows_the_landmarks(tiny_corpus):
    """The mouth opening seen in the video follows the ground-truth inner-lip gap."""
    c = Corpus.open(tiny_corpus, validate="none")
    u = c["arctic_a0001"]
    frames = read_frames(u.video).astype(np.float64)
    lm = u.load_landmarks()
    gap = lm[:, 66, 1] - lm[:, 62, 1]
    # brightness in a small box at the centre of the mouth, per frame: the lip line when closed,
    # the (bright) upper teeth when open
    dark = []
    for t in range(len(lm)):
        cx, cy = np.round(0.5 * (lm[t, 62] + lm[t, 66])).astype(int)
        dark.append(frames[t, cy - 1:cy + 2, cx - 2:cx + 3].mean())
    dark = np.array(dark)
    assert np.corrcoef(gap, dark)[0, 1] > 0.5  # opening shows the teeth


def test_deterministic_and_independent_of_subset(tiny_corpus, tmp_path):
    # utterance 2 alone (by id) equals utterance 2 of the 3-utterance corpus with the same seed
    m = synthesize_corpus(tmp_path / "one", ids=["arctic_a0002"], seed=7, use_festival=False, jobs=1,
                          progress=False)
    assert [u["id"] for u in m["utterances"]] == ["arctic_a0002"]
    a = np.load(tmp_path / "one" / "landmarks" / "arctic_a0002.npy")
    b = np.load(tiny_corpus / "landmarks" / "arctic_a0002.npy")
    assert np.array_equal(a, b)
    fa = read_frames(tmp_path / "one" / "video" / "arctic_a0002.mp4", max_frames=5)
    fb = read_frames(tiny_corpus / "video" / "arctic_a0002.mp4", max_frames=5)
    assert np.array_equal(fa, fb)


def test_refuses_to_clobber(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "precious.txt").write_text("keep")
    with pytest.raises(CorpusError, match="not empty"):
        prepare_output_dir(tmp_path / "x")
    with pytest.raises(CorpusError, match="no corpus.json"):
        prepare_output_dir(tmp_path / "x", overwrite=True)
    assert (tmp_path / "x" / "precious.txt").read_text() == "keep"


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError):
        synthesize_corpus(tmp_path / "a", n_utterances=0, use_festival=False)
    with pytest.raises(CorpusError, match="unknown ARCTIC ids"):
        synthesize_corpus(tmp_path / "b", ids=["arctic_b9999"], use_festival=False)


def test_with_festival_audio(tmp_path):
    from talkinghead.labels import festival_available

    if not festival_available():
        pytest.skip("festival is not installed")
    m = synthesize_corpus(tmp_path / "f", n_utterances=1, seed=0, use_festival=True, jobs=1, progress=False)
    c = Corpus.open(tmp_path / "f")
    u = c.utterances[0]
    assert u.audio is not None and u.audio.exists()
    from talkinghead.video import read_wav

    wave, sr = read_wav(u.audio)
    assert abs(len(wave) / sr - u.n_frames / c.fps) < 0.1
    assert m["source"]["festival"] is True
    # the batch runner gives the same timings as labels.festival, one call per text
    from talkinghead.corpus.build import festival_batch
    from talkinghead.labels import festival

    texts = ["Not at this particular case, Tom.", "The 29th very foggy."]
    batch = festival_batch(texts)
    for text, (wave, sr, al) in zip(texts, batch):
        w1, sr1, al1 = festival(text)
        assert sr == sr1 and len(wave) == len(w1)
        assert [(s.start, s.end, s.phone) for s in al.segments] == [(s.start, s.end, s.phone) for s in al1.segments]


def test_frames_directory_format(tmp_path):
    m = synthesize_corpus(tmp_path / "fr", ids=["arctic_a0004"], seed=0, use_festival=False, jobs=1,
                          video_format="frames", head_motion=False, blinks=False, progress=False)
    c = Corpus.open(tmp_path / "fr", validate="full")
    u = c["arctic_a0004"]
    assert u.video.is_dir() and m["utterances"][0]["video"] == "frames/arctic_a0004"
    frames = read_frames(u.video)
    assert frames.shape == (u.n_frames, 288, 360, 3)
    # no head motion, no blinks: the upper face is the photograph in every frame
    from talkinghead.corpus.synthetic import SpeakerFace

    face = SpeakerFace.builtin().image
    assert np.array_equal(frames[:, :60], np.repeat(face[None, :60], u.n_frames, 0))
