"""talkinghead.hmm.train: Viterbi re-estimation within phone boundaries."""

import numpy as np
import pytest

from hmm_data import PHONES, make_utterance
from talkinghead.hmm.features import delta_features, upsample
from talkinghead.hmm.model import GLOBAL, PhoneHMMs
from talkinghead.hmm.train import uniform_paths, viterbi_segments


def _brute_force(logb, log_stay, log_next):
    """Best path by enumerating every monotone path 0..S-1 of T frames."""
    import itertools

    T, S = logb.shape
    best = (-np.inf, None)
    for cuts in itertools.combinations(range(1, T), S - 1):
        path = np.repeat(np.arange(S), np.diff([0, *cuts, T]))
        score = logb[np.arange(T), path].sum() + log_next[S - 1]
        for t in range(1, T):
            score += log_stay[path[t]] if path[t] == path[t - 1] else log_next[path[t - 1]]
        best = max(best, (score, tuple(path)), key=lambda x: x[0])
    return best


def test_viterbi_finds_the_best_path_of_each_padded_segment():
    rng = np.random.default_rng(0)
    S, lengths = 3, np.array([3, 6, 5])
    logb = rng.normal(size=(3, 6, S))
    stay = rng.uniform(0.2, 0.8, size=(3, S))
    paths, scores = viterbi_segments(logb, lengths, np.log(stay), np.log1p(-stay))
    for n, T in enumerate(lengths):
        score, path = _brute_force(logb[n, :T], np.log(stay[n]), np.log1p(-stay[n]))
        assert scores[n] == pytest.approx(score)
        assert tuple(paths[n, :T]) == path


def test_uniform_segmentation():
    assert [p.tolist() for p in uniform_paths(np.array([5, 7]), 5)] == [[0, 1, 2, 3, 4], [0, 0, 1, 2, 2, 3, 4]]


@pytest.mark.parametrize("context", ["mono", "tri", "tree"])
def test_likelihood_never_falls_within_each_stage(tiny_data, context):
    """Viterbi (HInit), HRest, HERest and the tied-state passes each maximise their own
    objective: within a stage the log-likelihood never falls, and it rises."""
    Ls, Vs = tiny_data
    h = PhoneHMMs(context=context, training="baum-welch", min_count=3, max_iter=15, tol=0.0,
                  min_occupancy=5).fit(Ls, Vs, PHONES)
    stages = {}
    for x in h.history_:
        stages.setdefault(x["stage"], []).append(x["loglik"])
    want = {"mono": {"viterbi", "hrest", "herest"}, "tri": {"viterbi", "hrest", "herest"},
            "tree": {"mono-viterbi", "mono-hrest", "mono-herest", "tree-baum-welch"}}[context]
    assert set(stages) == want
    for stage, ll in stages.items():
        assert len(ll) >= 5, stage
        assert np.all(np.diff(ll) >= -1e-9 * np.abs(ll[1:])), (stage, ll)
        assert ll[-1] > ll[0], stage  # and it does rise


def test_models_variance_floor_and_durations(tiny_data):
    Ls, Vs = tiny_data
    h = PhoneHMMs(var_floor=0.05, max_iter=3, training="viterbi").fit(Ls, Vs, PHONES)
    assert set(h.names_) == {GLOBAL, *PHONES}
    O = np.concatenate([delta_features(upsample(V, 5)) for V in Vs])
    assert np.all(h.variances_ >= 0.05 * O.var(axis=0) * (1 - 1e-12))
    assert h.means_.shape == (6, 5, 9) and h.stay_.shape == (6, 5)
    # durations: every state holds >= 1 HMM frame and a phone's states add up to its mean length
    assert np.all(h.dur_mean_ >= 1)
    r = 5
    i = h.index_["aa"]
    k = PHONES.index("aa")
    lens = []
    for L in Ls:
        cur = L[:, len(PHONES):2 * len(PHONES)].argmax(1)
        edges = np.flatnonzero(np.diff(np.r_[-1, cur, -1]))
        lens += [r * (b - a) for a, b in zip(edges[:-1], edges[1:]) if cur[a] == k]
    assert h.dur_mean_[i].sum() == pytest.approx(np.mean(lens))


def test_triphones_back_off_to_monophones_below_the_count(tiny_data):
    Ls, Vs = tiny_data
    lo = PhoneHMMs(context="tri", min_count=1, max_iter=2).fit(Ls, Vs, PHONES)
    hi = PhoneHMMs(context="tri", min_count=4, max_iter=2).fit(Ls, Vs, PHONES)
    tri_lo = [n for n in lo.names_ if "+" in n]
    tri_hi = [n for n in hi.names_ if "+" in n]
    assert set(tri_hi) < set(tri_lo) and all(hi.counts_[hi.index_[n]] >= 4 for n in tri_hi)
    assert set(PHONES) <= set(hi.names_)
    # a triphone without its own model synthesises with its monophone
    from talkinghead.hmm.model import PhoneSegment

    missing = next(n for n in tri_lo if n not in tri_hi)
    l, c, r = (PHONES.index(p) for p in missing.replace("+", "-").split("-"))
    assert hi.lookup(PhoneSegment(0, 1, l, c, r)) == hi.index_[PHONES[c]]
    assert lo.lookup(PhoneSegment(0, 1, l, c, r)) == lo.index_[missing]


def test_bad_context_and_training_are_refused(tiny_data):
    with pytest.raises(ValueError, match="mono"):
        PhoneHMMs(context="quin").fit(*tiny_data, PHONES)
    with pytest.raises(ValueError, match="baum-welch"):
        PhoneHMMs(training="em").fit(*tiny_data, PHONES)


@pytest.mark.parametrize("context", ["mono", "tri"])
def test_gathering_o_in_chunks_gives_the_same_models(tiny_data, context, monkeypatch):
    """The M and E steps gather the rows of O a chunk at a time (memory O(chunk), not 2–3 copies
    of O): chunks of 7 rows give the models of one chunk, to rounding."""
    import talkinghead.hmm.train as T

    Ls, Vs = tiny_data
    whole = PhoneHMMs(context=context, min_count=2, training="viterbi").fit(Ls, Vs, PHONES)
    monkeypatch.setattr(T, "_GATHER_ROWS", 7)
    chunked = PhoneHMMs(context=context, min_count=2, training="viterbi").fit(Ls, Vs, PHONES)
    assert chunked.names_ == whole.names_
    assert len(chunked.history_) == len(whole.history_)
    for a in ("means_", "variances_", "stay_", "dur_mean_", "dur_var_"):
        np.testing.assert_allclose(getattr(chunked, a), getattr(whole, a), rtol=1e-10, atol=1e-12, err_msg=a)
