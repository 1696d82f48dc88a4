"""Speech timing (talkinghead.corpus.timing) and prosody (talkinghead.corpus.articulation)."""

import numpy as np
import pytest

from talkinghead.corpus import articulation as art
from talkinghead.corpus.timing import (SpeechTiming, UtteranceTiming, apply_timing, pad_alignment, pad_audio,
                                       stretch_alignment)
from talkinghead.labels import Alignment, Segment


def _al():
    return Alignment((Segment(0, 2_000_000, "pau"), Segment(2_000_000, 3_000_000, "m"),
                      Segment(3_000_000, 5_000_000, "aa"), Segment(5_000_000, 6_000_000, "pau")))


def test_stretch_and_pad():
    al = stretch_alignment(_al(), 1.5)
    assert [(s.start, s.end) for s in al.segments] == [(0, 3_000_000), (3_000_000, 4_500_000),
                                                     (4_500_000, 7_500_000), (7_500_000, 9_000_000)]
    p = pad_alignment(_al(), 0.5, 0.25)
    assert p.segments[0] == Segment(0, 7_000_000, "pau")  # the leading pau lengthened
    assert p.segments[1].start == 7_000_000 and p.end == 6_000_000 + 5_000_000 + 2_500_000
    # no silence at an end: one is inserted
    bare = Alignment((Segment(0, 1_000_000, "m"), Segment(1_000_000, 2_000_000, "aa")))
    q = pad_alignment(bare, 0.1, 0.1)
    assert [s.phone for s in q.segments] == ["pau", "m", "aa", "pau"] and q.end == 4_000_000
    w = pad_audio(np.ones(10, np.float32), 100, 0.05, 0.02)
    assert len(w) == 17 and w[:5].sum() == 0 and w[5:15].sum() == 10
    # festival already spoke it slower: only the silences are added
    t = UtteranceTiming(1.4, 0.5, 0.0)
    assert apply_timing(_al(), t, stretched=True).end == 6_000_000 + 5_000_000
    assert apply_timing(_al(), t).end == int(6_000_000 * 1.4) + 5_000_000


def test_draw_is_seeded_and_spread():
    st = SpeechTiming(1.4, 0.07, 0.5, 0.65)
    a = [st.draw(np.random.default_rng([0, i, 1])) for i in range(400)]
    b = [st.draw(np.random.default_rng([0, i, 1])) for i in range(400)]
    assert a == b
    s = np.array([x.stretch for x in a])
    assert np.std(np.log(s)) == pytest.approx(0.07, rel=0.15) and np.exp(np.log(s).mean()) == pytest.approx(1.4, rel=0.02)
    lead = np.array([x.lead_in for x in a])
    assert lead.min() >= 0.3 and lead.max() <= 0.7 and lead.mean() == pytest.approx(0.5, rel=0.05)
    assert SpeechTiming().draw(np.random.default_rng(0)) == UtteranceTiming()


def test_prosody_declines_over_a_phrase_and_accents_open_wider():
    phones = ["pau"] + ["b", "aa"] * 6 + ["pau"] + ["m", "aa"] * 3 + ["pau"]
    gain, accented = art.prosodic_gain(phones, np.random.default_rng(2), accent_prob=0.0)
    assert not accented.any() and gain[0] == 1.0
    first = gain[1:13]
    assert first[0] == pytest.approx(1.1) and first[-1] == pytest.approx(0.9) and np.all(np.diff(first) < 0)
    assert gain[14] == pytest.approx(1.1)  # the next phrase starts high again
    gain2, acc2 = art.prosodic_gain(phones, np.random.default_rng(2), accent_prob=1.0)
    vowels = np.array([p == "aa" for p in phones])
    assert np.array_equal(acc2, vowels) and np.all(gain2[vowels] > gain[vowels] * 1.1)
    # the accent's wider jaw spreads into the neighbouring frames in both directions (coarticulation)
    starts = np.arange(len(phones)) * 0.12
    ends = starts + 0.12
    one = np.ones(len(phones))
    boosted = one.copy()
    k = 6  # an "aa" in the middle of the first phrase
    boosted[k] = 1.4
    T = int(np.ceil(ends[-1] * 25))
    base = art.articulate(starts, ends, phones, T, 25.0, segment_gain=one)
    emph = art.articulate(starts, ends, phones, T, 25.0, segment_gain=boosted)
    d = emph[:, 0] - base[:, 0]
    c = int(0.5 * (starts[k] + ends[k]) * 25)
    assert d[c] > 0.05 and d[c - 3] > 0.005 and d[c + 3] > 0.005


def test_brows_and_drift():
    t = art.frame_times(50, 25.0)
    b = art.accent_track(t, np.array([0.5, 1.0, 1.5]), np.array([False, True, False]))
    assert b.argmax() == 24 and b[0] < 1e-3
    neutral = np.zeros((68, 2))
    neutral[45, 0] = 100.0
    shapes = np.repeat(neutral[None], 50, 0)
    out = art.apply_brows(shapes, b, neutral)
    assert out[24, 20, 1] == pytest.approx(-5.0 * b[24]) and np.array_equal(out[:, :17], shapes[:, :17])
    d = art.expression_drift(500, np.random.default_rng(0))
    assert np.abs(np.diff(d)).max() < 0.02 and d.std() > 0.05  # slow but present


def test_festival_speaks_slower_with_a_stretch():
    from talkinghead.labels import festival_available

    if not festival_available():
        pytest.skip("festival is not installed")
    from talkinghead.corpus.build import festival_batch

    (w1, sr, a1), (w2, _, a2) = festival_batch(["Not at this particular case, Tom."] * 2, stretches=[1.0, 1.4])
    assert [s.phone for s in a1.segments] == [s.phone for s in a2.segments]
    assert a2.end / a1.end == pytest.approx(1.4, rel=0.05) and len(w2) / len(w1) == pytest.approx(1.4, rel=0.05)
