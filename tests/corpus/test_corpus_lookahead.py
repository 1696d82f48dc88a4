"""The long-range articulation model (corpus/lookahead.py) and the oracle trajectories."""

import numpy as np
import pytest

from talkinghead.corpus import articulation as art
from talkinghead.corpus import coarticulation as coart
from talkinghead.corpus import lookahead as la

FPS = 25.0
J, A, S, R, C, U, T = range(art.P)
CONSONANTS = ["s", "t", "n", "s", "t", "k"]


def segs(phones, dur=0.12, lead=0.3):
    """Phones of equal length between silences; returns starts, ends, phones, n_frames."""
    ph = ["pau"] + list(phones) + ["pau"]
    durs = [lead] + [dur] * len(phones) + [lead]
    ends = np.cumsum(durs)
    return ends - durs, ends, ph, int(np.ceil(ends[-1] * FPS))


def segment_of_frames(ends, n):
    return np.searchsorted(ends, art.frame_times(n, FPS), side="right")


@pytest.mark.parametrize("k", range(1, 7))
def test_rounding_starts_at_the_first_consonant(k):
    # unrounded /iy/, k consonants, rounded /uw/: Henke's look-ahead, counted in segments
    s, e, ph, n = segs(["iy"] + CONSONANTS[:k] + ["uw"])
    p = coart.oracle_params(s, e, ph, n, FPS, "lookahead")
    seg = segment_of_frames(e, n)
    rounded = p[:, R] > 0.05
    assert seg[np.argmax(rounded)] == 2  # the first frame with protrusion lies in the first consonant
    assert not rounded[seg <= 1].any()  # none in the vowel before it
    assert p[seg == 2, R].max() > 0.5 * art.phone_visual_targets()["uw"][R]
    for c in range(3, 2 + k):  # every later consonant fully rounded
        assert p[seg == c, R].min() > 0.75
    # the spread (+) of /iy/ is gone at the first consonant's end, not only near the vowel
    assert p[seg == 2, S][-1] < 0


def test_an_unrounded_vowel_stops_the_look_ahead():
    s, e, ph, n = segs(["uw", "s", "t", "iy", "s", "t", "uw"])
    p = coart.oracle_params(s, e, ph, n, FPS, "lookahead")
    seg = segment_of_frames(e, n)
    # /s t/ before /iy/ take its unrounded lips (no carry-over of /uw/'s rounding past them)
    assert p[seg == 3, R].max() < 0.05 and p[seg == 4, R].max() < 0.05
    # /s t/ after /iy/ anticipate the second /uw/ from the /s/ on
    assert p[seg == 5, R].max() > 0.5 and p[seg == 6, R].min() > 0.75


def test_the_pm1_oracle_differs_only_where_longer_context_acts():
    s, e, ph, n = segs(["iy"] + CONSONANTS[:4] + ["uw"])
    full = coart.oracle_params(s, e, ph, n, FPS, "lookahead")
    near = coart.oracle_params(s, e, ph, n, FPS, "lookahead", context=1)
    seg = segment_of_frames(e, n)
    # the consonant next to /uw/ sees it: same rounding; the ones further away do not
    assert np.allclose(near[seg == 5, R], full[seg == 5, R])
    assert near[seg == 2, R].max() < 0.01 < full[seg == 2, R].max()
    # a frame's ±1 oracle is unchanged when a phone two segments away changes (full: changed)
    s2, e2, ph2, n2 = segs(["iy"] + CONSONANTS[:4] + ["iy"])
    near2 = coart.oracle_params(s2, e2, ph2, n2, FPS, "lookahead", context=1)
    full2 = coart.oracle_params(s2, e2, ph2, n2, FPS, "lookahead")
    far = seg <= 3
    assert np.array_equal(near[far], near2[far])
    assert not np.allclose(full[far], full2[far])
    # a three-segment utterance has no context beyond one phone: both agree on the middle one
    s3, e3, ph3, n3 = segs(["aa"])
    mid = segment_of_frames(e3, n3) == 1
    assert np.allclose(coart.oracle_params(s3, e3, ph3, n3, FPS, "cohen-massaro", context=1)[mid],
                       coart.oracle_params(s3, e3, ph3, n3, FPS, "cohen-massaro")[mid])


def test_vowel_to_vowel_carrier_reaches_through_consonants():
    # /k/ between two vowels takes its jaw from them (Öhman 1966): the vowel on the far side matters
    base = segs(["iy", "k", "iy"])
    other = segs(["iy", "k", "aa"])
    f = segment_of_frames(base[1], base[3]) == 2
    j0 = coart.oracle_params(*base[:3], base[3], FPS, "lookahead")[f, J].mean()
    j1 = coart.oracle_params(*other[:3], other[3], FPS, "lookahead")[f, J].mean()
    assert j1 > j0 + 0.1
    # bilabials still seal the lips on top of the carrier
    s, e, ph, n = segs(["aa", "m", "aa"])
    p = coart.oracle_params(s, e, ph, n, FPS, "lookahead")
    assert p[segment_of_frames(e, n) == 2, C].max() > 0.95


def test_speaking_rate_from_durations():
    # a short vowel undershoots (Lindblom 1963): less jaw opening than the same vowel long
    slow = segs(["t", "aa", "t"], dur=0.2)
    fast = segs(["t", "aa", "t"], dur=0.06)
    js = coart.oracle_params(*slow[:3], slow[3], FPS, "lookahead")[:, J].max()
    jf = coart.oracle_params(*fast[:3], fast[3], FPS, "lookahead")[:, J].max()
    assert js > jf + 0.1
    assert la.undershoot(np.array([0.05]))[0] == pytest.approx(1 - np.exp(-1))


def test_phrase_position_declination_and_final_gain():
    ph = ["pau"] + ["t", "aa"] * 6 + ["pau"]
    centres = np.arange(len(ph), dtype=float)
    g = la.phrase_gain(ph, centres)
    vowels = [i for i, p in enumerate(ph) if p == "aa"]
    assert all(np.diff(g[vowels[:-1]]) < 0)  # declines over the phrase
    assert g[vowels[-1]] > g[vowels[-2]]  # the final (lengthened) syllable opens wider
    assert g[0] == g[-1] == 1.0


def test_lookahead_is_deterministic_and_in_range():
    s, e, ph, n = segs(["hh", "eh", "l", "ow", "w", "er", "l", "d"])
    a = coart.articulate(s, e, ph, n, FPS, art.speaking_style(np.random.default_rng(1)), np.random.default_rng(2),
                       model="lookahead")
    b = coart.articulate(s, e, ph, n, FPS, art.speaking_style(np.random.default_rng(1)), np.random.default_rng(2),
                       model="lookahead")
    assert np.array_equal(a, b) and a.shape == (n, art.P)
    assert a[:, S].min() >= -1 and a[:, J].min() >= 0 and a[:, C].max() <= 1
    with pytest.raises(ValueError, match="unknown coarticulation model 'x'"):
        coart.oracle_params(s, e, ph, n, FPS, "x")


@pytest.mark.parametrize("model", ["lookahead", "cohen-massaro"])
def test_full_oracle_is_the_truth_of_a_corpus_without_variation(tmp_path, model):
    from talkinghead.corpus.build import TRUTH_FORMAT, synthesize_corpus
    from talkinghead.corpus.format import Corpus
    from talkinghead.corpus.presets import speaker_options
    from talkinghead.fileio import load_npz

    speech = speaker_options(prosody=True, coarticulation=model, variation=False)
    synthesize_corpus(tmp_path / "c", n_utterances=1, seed=1, use_festival=False, jobs=1, progress=False,
                      speech=speech)
    c = Corpus.open(tmp_path / "c")
    for u in c.utterances:
        truth, meta = load_npz(c.root / u.extra["truth"], TRUTH_FORMAT, (1,))
        assert meta["coarticulation"] == model and meta["variation"] is False
        # the stored truth is the label-driven trajectory: the full oracle to float32 precision
        np.testing.assert_allclose(truth["oracle_params"], truth["params"], atol=1e-6)
        np.testing.assert_allclose(truth["oracle_posefree"], truth["posefree"], atol=1e-4)
        # and it is the oracle recomputed from the stored labels alone
        al = u.load_alignment().phone_level()
        st = np.array([s.start for s in al.segments]) * 1e-7
        en = np.array([s.end for s in al.segments]) * 1e-7
        again = coart.oracle_params(st, en, [s.phone for s in al.segments], u.n_frames, c.fps, model, True)
        np.testing.assert_allclose(again, truth["params"], atol=1e-6)
        # the ±1-phone oracle departs from it (where it departs: the constructed cases above)
        assert np.abs(truth["oracle1_params"] - truth["params"]).max() > 1e-2
