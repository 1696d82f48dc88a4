"""talkinghead.hmm.baum_welch: data drawn from a known HMM -> HRest recovers its parameters;
HERest (embedded) recovers phone boundaries that the labels put in the wrong place."""

import numpy as np
import pytest

from talkinghead.hmm.baum_welch import Chains, accumulate, update


def _sample(rng, means, variances, stay):
    """One pass through a left-to-right chain: (frames (T, E), frames per state (Q,))."""
    d = rng.geometric(1.0 - stay)  # P(d) = a^(d-1) (1 - a), d >= 1
    states = np.repeat(np.arange(len(stay)), d)
    return means[states] + np.sqrt(variances[states]) * rng.normal(size=(len(states), means.shape[1])), d


def _em(O, chains, params, passes, floor):
    history = []
    for _ in range(passes):
        stats = accumulate(O, chains, *params)
        history.append(stats.loglik)
        params = update(stats, *params, floor)
    return params, stats, history


def test_hrest_recovers_a_known_hmm():
    """400 segments from a 3-state HMM (E = 2).  Tolerances, about 4 standard errors at ~2,000
    frames per state: means ±0.1, variances ±10 %, self-loops ±0.03."""
    rng = np.random.default_rng(0)
    mu = np.array([[0.0, 0.0], [3.0, -2.0], [6.0, 1.0]])
    var = np.array([[1.0, 0.5], [0.7, 1.2], [1.5, 0.8]])
    stay = np.array([0.8, 0.7, 0.85])
    segs = [_sample(rng, mu, var, stay)[0] for _ in range(400)]
    O = np.concatenate(segs)
    lens = np.array([len(s) for s in segs])
    chains = Chains(np.r_[0, np.cumsum(lens)[:-1]], lens, np.tile(np.arange(3), (len(segs), 1)), np.full(len(segs), 3))
    start = (mu + np.array([1.5, -1.0]), np.full((3, 2), 3.0), np.full(3, 0.5))  # a poor start
    (m, v, a), _, history = _em(O, chains, start, 25, np.full(2, 1e-3))
    assert np.all(np.diff(history) >= -1e-9 * np.abs(history[1:]))
    np.testing.assert_allclose(m, mu, atol=0.1)
    np.testing.assert_allclose(v, var, rtol=0.1)
    np.testing.assert_allclose(a, stay, atol=0.03)


def test_herest_recovers_shifted_phone_boundaries():
    """Utterances "A B" from two known 3-state phones; the labels put every boundary 4 frames
    early or late (at random).  HRest inside the labelled segments learns blurred phones;
    embedded re-estimation over the utterances moves the boundaries back to within a frame of the
    truth on average.  (A shift in one direction only could not be undone: the data could not tell
    it from phones defined that way.)"""
    rng = np.random.default_rng(1)
    mu = np.array([[0.0], [2.0], [4.0], [7.0], [9.0], [11.0]])  # pool: A = 0-2, B = 3-5
    var, stay = np.full((6, 1), 0.3), np.full(6, 0.8)
    Os, truth, lens = [], [], []
    for _ in range(150):
        x, d = _sample(rng, mu, var, stay)
        Os.append(x)
        truth.append(d[:3].sum())
        lens.append(len(x))
    O, truth, lens = np.concatenate(Os), np.array(truth), np.array(lens)
    starts = np.r_[0, np.cumsum(lens)[:-1]]
    label = np.clip(truth + rng.choice([-4, 4], size=len(truth)), 3, lens - 3)  # each phone keeps >= 3 frames
    seg = Chains(np.r_[starts, starts + label], np.r_[label, lens - label],
                 np.r_[np.tile([0, 1, 2], (150, 1)), np.tile([3, 4, 5], (150, 1))], np.full(300, 3))
    init = (mu + rng.normal(scale=0.5, size=mu.shape), np.ones((6, 1)), np.full(6, 0.6))
    floor = np.full(1, 1e-3)
    hrest, _, _ = _em(O, seg, init, 10, floor)
    utt = Chains(starts, lens, np.tile(np.arange(6), (150, 1)), np.full(150, 6))
    herest, stats, history = _em(O, utt, hrest, 10, floor)
    assert np.all(np.diff(history) >= -1e-9 * np.abs(history[1:]))
    boundary = stats.positions[:, :3].sum(axis=1)  # expected frames in phone A
    assert np.mean(np.abs(label - truth)) > 3.0
    assert np.mean(np.abs(boundary - truth)) < 1.0
    assert np.abs(hrest[0] - mu).max() > 2 * np.abs(herest[0] - mu).max()  # the phones get better too
    np.testing.assert_allclose(herest[0], mu, atol=0.15)


def test_positions_sum_to_the_frames_and_viterbi_is_an_indicator():
    rng = np.random.default_rng(2)
    O = rng.normal(size=(30, 2))
    chains = Chains(np.array([0, 12]), np.array([12, 18]), np.array([[0, 1, 2], [2, 1, 0]]), np.array([3, 3]))
    params = (rng.normal(size=(3, 2)), np.ones((3, 2)), np.full(3, 0.7))
    for method in ("baum-welch", "viterbi"):
        s = accumulate(O, chains, *params, method=method)
        np.testing.assert_allclose(s.positions.sum(1), [12, 18])
        np.testing.assert_allclose(s.occ.sum(), 30)
        np.testing.assert_array_equal(s.visits, [2, 2, 2])
    assert np.all(s.positions == np.round(s.positions))
    with pytest.raises(ValueError, match="method"):
        accumulate(O, chains, *params, method="em")


def test_a_band_covering_everything_changes_nothing_and_a_narrow_band_only_lowers_the_likelihood():
    rng = np.random.default_rng(3)
    O = rng.normal(size=(40, 2))
    chains = Chains(np.array([0, 22]), np.array([22, 18]), np.array([[0, 1, 2, 3], [3, 2, 1, 0]]), np.array([4, 4]))
    params = (rng.normal(size=(4, 2)), np.ones((4, 2)), np.full(4, 0.7))
    free = accumulate(O, chains, *params)
    full = np.zeros((2, 4, 2), np.int64)
    full[:, :, 1] = [[22], [18]]
    chains.windows = full
    same = accumulate(O, chains, *params)
    for a in ("occ", "first", "second", "positions"):
        np.testing.assert_allclose(getattr(same, a), getattr(free, a), atol=1e-10)
    assert same.loglik == pytest.approx(free.loglik)
    band = full.copy()
    band[0, :2] = [0, 12]  # the first phone (positions 0-1) of chain 0 within frames 0-11
    band[0, 2:] = [8, 22]
    chains.windows = band
    narrow = accumulate(O, chains, *params)
    assert narrow.loglik < free.loglik
    assert narrow.positions[0, :2].sum() <= 12 + 1e-9 and narrow.positions[0, 2:].sum() <= 14 + 1e-9
    np.testing.assert_allclose(narrow.positions.sum(1), [22, 18])
