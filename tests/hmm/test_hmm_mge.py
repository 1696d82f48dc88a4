"""talkinghead.hmm.mge: the banded MGE gradient against finite differences, and the descent."""

import copy

import numpy as np
import pytest

from hmm_data import PHONES, make_utterance
from talkinghead.hmm.mge import MGE, generation_error
from talkinghead.hmm.model import PhoneHMMs


@pytest.fixture(scope="module")
def system():
    rng = np.random.default_rng(5)
    data = [make_utterance(rng, n_phones=5) for _ in range(10)]
    Ls, Vs = [d[0] for d in data], [d[1] for d in data]
    return PhoneHMMs(max_iter=3, upsample=3).fit(Ls[:8], Vs[:8], PHONES), Ls, Vs


def test_gradient_matches_central_finite_differences(system):
    h, Ls, Vs = copy.deepcopy(system[0]), system[1], system[2]
    L, V = Ls[0], Vs[0]
    rng = np.random.default_rng(0)
    h.means_ = h.means_ + 0.3 * rng.normal(size=h.means_.shape)  # away from any optimum
    _, G, counts = generation_error(h, L, V)
    used = np.argwhere(counts > 0)
    assert len(used) >= 10
    checked = 0
    eps = 1e-5
    for m, s in used[rng.permutation(len(used))[:8]]:
        for e in rng.permutation(h.means_.shape[2])[:4]:  # static, delta and delta-delta entries alike
            plus, minus = copy.deepcopy(h), copy.deepcopy(h)
            plus.means_[m, s, e] += eps
            minus.means_[m, s, e] -= eps
            fd = (generation_error(plus, L, V, False)[0] - generation_error(minus, L, V, False)[0]) / (2 * eps)
            assert G[m, s, e] == pytest.approx(fd, rel=1e-6, abs=1e-8), (m, s, e)
            checked += 1
    assert checked == 32
    # a state this utterance never uses gets no gradient
    unused = np.argwhere(counts == 0)
    if len(unused):
        assert np.all(G[tuple(unused.T)] == 0)


def test_mge_lowers_the_generation_error_and_keeps_the_best_validation_epoch(system):
    h, Ls, Vs = copy.deepcopy(system[0]), system[1], system[2]
    m = MGE(epochs=4, lr=1.0, patience=2)
    m.fit(h, Ls[:8], Vs[:8], Ls[8:], Vs[8:])
    assert m.after_["train_rmse"] < m.before_["train_rmse"]
    assert m.after_["valid_rmse"] <= m.before_["valid_rmse"]
    best = min(x["valid_rmse"] for x in m.history_)
    assert m.after_["valid_rmse"] == pytest.approx(best)
    rho = [x["rho"] for x in m.history_[1:]]
    assert len(rho) >= 2 and all(a > b for a, b in zip(rho, rho[1:]))  # decaying step factor
    trains = [x["train_rmse"] for x in m.history_]
    assert all(b <= a for a, b in zip(trains, trains[1:]))  # rho < 2 along the exact line search: never up
    # the training error after each step comes from the quadratic form, not a pass: it matches one
    assert m.after_["train_rmse"] == pytest.approx(m.history_[m.best_epoch_]["train_rmse"], rel=1e-9)


def test_mge_stops_early_when_validation_stops_improving(system):
    h, Ls, Vs = copy.deepcopy(system[0]), system[1], system[2]
    m = MGE(epochs=20, lr=3.0, decay=1e9, patience=1)  # 3x the best step overshoots: the error rises
    m.fit(h, Ls[:8], Vs[:8], Ls[8:], Vs[8:])
    assert len(m.history_) < 21 and m.best_epoch_ < len(m.history_) - 1
    assert m.after_["valid_rmse"] == pytest.approx(min(x["valid_rmse"] for x in m.history_))


def test_mge_refines_tree_tied_states_too(system):
    """The states of a tree model are rows of a pool ``(P, 3D)``: the same gradient (checked by
    central differences on a few entries) and the same descent apply."""
    _, Ls, Vs = system
    h = PhoneHMMs(context="tree", max_iter=3, upsample=3, bw_iter=1, embedded_iter=1, min_occupancy=3
                  ).fit(Ls[:8], Vs[:8], PHONES)
    assert h.means_.ndim == 2
    rng = np.random.default_rng(1)
    _, G, counts = generation_error(h, Ls[0], Vs[0])
    assert G.shape == h.means_.shape and counts.shape == h.means_.shape[:1]
    eps = 1e-5
    for p in rng.choice(np.flatnonzero(counts > 0), 4, replace=False):
        e = int(rng.integers(h.means_.shape[1]))
        plus, minus = copy.deepcopy(h), copy.deepcopy(h)
        plus.means_[p, e] += eps
        minus.means_[p, e] -= eps
        fd = (generation_error(plus, Ls[0], Vs[0], False)[0] - generation_error(minus, Ls[0], Vs[0], False)[0]) / (2 * eps)
        assert G[p, e] == pytest.approx(fd, rel=1e-6, abs=1e-8)
    mge = MGE(epochs=3)
    mge.fit(h, Ls[:8], Vs[:8], Ls[8:], Vs[8:])
    assert mge.after_["train_rmse"] < mge.before_["train_rmse"]


def test_log_variance_gradient_matches_central_finite_differences_and_the_step_helps(system):
    h, Ls, Vs = copy.deepcopy(system[0]), system[1], system[2]
    rng = np.random.default_rng(2)
    h.means_ = h.means_ + 0.3 * rng.normal(size=h.means_.shape)
    h.variances_ = h.variances_ * np.exp(0.3 * rng.normal(size=h.variances_.shape))
    _, (G_mu, G_s), counts = generation_error(h, Ls[0], Vs[0], variances=True)
    _, G_only, _ = generation_error(h, Ls[0], Vs[0])
    np.testing.assert_array_equal(G_mu, G_only)
    used = np.argwhere(counts > 0)
    eps = 1e-4  # D is not quadratic in log σ²: O(eps²) truncation; below 1e-5 the solves' rounding shows
    for m, s in used[rng.permutation(len(used))[:6]]:
        for e in rng.permutation(h.means_.shape[2])[:3]:  # static, delta and delta-delta variances alike
            plus, minus = copy.deepcopy(h), copy.deepcopy(h)
            plus.variances_[m, s, e] *= np.exp(eps)
            minus.variances_[m, s, e] *= np.exp(-eps)
            fd = (generation_error(plus, Ls[0], Vs[0], False)[0] - generation_error(minus, Ls[0], Vs[0], False)[0]) / (2 * eps)
            assert G_s[m, s, e] == pytest.approx(fd, rel=1e-5, abs=1e-7), (m, s, e)
    means_only, both = copy.deepcopy(system[0]), copy.deepcopy(system[0])
    a, b = MGE(epochs=4, patience=4), MGE(epochs=4, patience=4, variances=True)
    a.fit(means_only, Ls[:8], Vs[:8])
    b.fit(both, Ls[:8], Vs[:8])
    assert b.after_["train_rmse"] <= a.after_["train_rmse"] + 1e-12
    assert not np.array_equal(both.variances_, system[0].variances_) and np.all(both.variances_ > 0)
