"""talkinghead.hmm.forward_backward: occupancies against brute-force enumeration of all paths."""

import itertools

import numpy as np
import pytest
from scipy.special import logsumexp

from talkinghead.hmm.forward_backward import forward_backward


def _enumerate(logb, log_stay, log_next):
    """γ and log P(O) by summing over every monotone path 0..Q-1 of T frames (exit included)."""
    T, Q = logb.shape
    paths, scores = [], []
    for cuts in itertools.combinations(range(1, T), Q - 1):
        path = np.repeat(np.arange(Q), np.diff([0, *cuts, T]))
        s = logb[np.arange(T), path].sum() + log_next[Q - 1]
        s += sum(log_stay[path[t]] if path[t] == path[t - 1] else log_next[path[t - 1]] for t in range(1, T))
        paths.append(path)
        scores.append(s)
    ll = logsumexp(scores)
    w = np.exp(np.array(scores) - ll)
    gamma = np.zeros((T, Q))
    for p, wk in zip(paths, w):
        gamma[np.arange(T), p] += wk
    return gamma, ll


def test_occupancies_equal_brute_force_for_padded_chains_of_several_sizes():
    rng = np.random.default_rng(0)
    lengths, n_states = np.array([3, 7, 6, 4, 1]), np.array([3, 4, 2, 4, 1])
    N, T, Q = 5, 7, 4
    logb = rng.normal(scale=2.0, size=(N, T, Q))
    stay = rng.uniform(0.1, 0.9, size=(N, Q))
    gamma, ll = forward_backward(logb, lengths, n_states, np.log(stay), np.log1p(-stay))
    for n in range(N):
        Tn, Qn = lengths[n], n_states[n]
        g, l = _enumerate(logb[n, :Tn, :Qn], np.log(stay[n, :Qn]), np.log1p(-stay[n, :Qn]))
        assert ll[n] == pytest.approx(l, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(gamma[n, :Tn, :Qn], g, atol=1e-12)
        assert np.all(gamma[n, Tn:] == 0) and np.all(gamma[n, :, Qn:] == 0)
    np.testing.assert_allclose(gamma.sum(2)[np.arange(T)[None] < lengths[:, None]], 1.0, atol=1e-12)


def test_occupancies_sum_to_one_per_frame_on_long_chains_without_underflow():
    """Long chains with log densities of −1e3 per frame: linear-domain recursions underflow, the
    log-space ones do not."""
    rng = np.random.default_rng(1)
    N, T, Q = 3, 600, 40
    logb = -1e3 + rng.normal(scale=30.0, size=(N, T, Q))
    lengths, n_states = np.array([600, 450, 41]), np.array([40, 17, 40])
    stay = np.full((N, Q), 0.8)
    gamma, ll = forward_backward(logb, lengths, n_states, np.log(stay), np.log1p(-stay))
    assert np.all(np.isfinite(ll)) and np.all(ll < -1e4 * 4)
    for n in range(N):
        np.testing.assert_allclose(gamma[n, :lengths[n]].sum(1), 1.0, atol=1e-9)
        # left to right: the first frame is in state 0, the last in the chain's last state
        assert gamma[n, 0, 0] == pytest.approx(1.0) and gamma[n, lengths[n] - 1, n_states[n] - 1] == pytest.approx(1.0)


def test_too_short_chain_is_refused():
    with pytest.raises(ValueError, match="as many frames as states"):
        forward_backward(np.zeros((1, 3, 4)), np.array([3]), np.array([4]), np.zeros((1, 4)) - 1, np.zeros((1, 4)) - 1)
