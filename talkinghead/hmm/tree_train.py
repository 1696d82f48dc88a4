"""Training of tree-clustered triphone states (``context="tree"``), the HTS recipe on the
baseline's data (Young, Odell & Woodland 1994; Shinoda & Watanabe 2000; the HTK Book, Sect. 10.5):

1. **Monophones** trained exactly as ``context="mono"`` with the same ``training``
   (:func:`talkinghead.hmm.train.fit_hmms`).
2. **Triphone-state statistics**: one more E-step under the monophones — embedded over whole
   utterances for ``training="baum-welch"``, best paths within the segments for ``"viterbi"`` —
   whose occupancies are summed per (triphone, state position) instead of per monophone state: the
   ``Γ``, ``Σγo``, ``Σγo²`` of every triphone state seen in training (the statistics the
   single-Gaussian clustering needs, as Kaldi's tree building takes them from a monophone
   alignment; HTS takes them from one pass over untied full-context models).
3. **Clustering**: per state position one tree over all triphones (questions about the left,
   current and right phone, :mod:`talkinghead.hmm.questions`), grown by the MDL criterion
   (:func:`talkinghead.hmm.tree.build_tree`, ``mdl_factor``, ``min_occupancy``).  The leaves are
   the tied states, initialised from their pooled statistics.
4. **Re-estimation of the tied states**: ``embedded_iter`` HERest passes (Baum–Welch), or
   ``max_iter`` Viterbi passes within the segments.
5. **Durations**: each segment's expected state durations in the last pass (``(S,)``), pooled per
   triphone, clustered by a separate duration tree (a Gaussian of S dimensions per leaf, MDL with
   the phone instances as the data count), as HTS clusters its duration models.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from talkinghead.errors import NetworkError
from talkinghead.hmm.baum_welch import STAY_CLIP, Chains, accumulate
from talkinghead.hmm.segments import GLOBAL, TRAINING
from talkinghead.hmm.questions import questions_for
from talkinghead.hmm.train import (_em_passes, _segment_positions, _utterance_chains, fit_hmms, prepare)
from talkinghead.hmm.tree import build_tree

if TYPE_CHECKING:  # annotations only: PhoneHMMs.fit calls this trainer, never the reverse
    from talkinghead.hmm.model import PhoneHMMs

log = logging.getLogger(__name__)

__all__ = ["fit_tree_hmms", "triphone_statistics"]


def _pooled(key: np.ndarray, n: int, occ, first, second, visits):
    """Sum item statistics into ``n`` groups by ``key`` ``(items,)``."""
    A = np.zeros((n, len(key)))
    A[key, np.arange(len(key))] = 1.0
    return A @ occ, A @ first, A @ second, A @ visits


def _chains(data, training: str, S: int, seg_states: np.ndarray, targets: np.ndarray | None = None,
            slack: int | None = None):
    """The E-step's chains: utterances (Baum–Welch) or the segments of at least S frames (Viterbi).
    Returns ``(chains, method, seg_of_position)`` where the last maps the pass's positions back
    to per-segment durations ``(N, S)``."""
    if training == "baum-welch":
        chains, keep = _utterance_chains(data, seg_states, slack)
        if targets is not None:
            chains.targets = _utterance_chains(data, targets)[0].states
        return chains, "baum-welch", lambda pos: _segment_positions(data, keep, pos, S)
    ok = np.flatnonzero(data.length >= S)
    chains = Chains(data.start[ok], data.length[ok], seg_states[ok], np.full(len(ok), S, np.int64),
                    None if targets is None else targets[ok])

    def back(pos):
        out = np.full((len(data.length), S), np.nan)
        out[ok] = pos
        return out
    return chains, "viterbi", back


def triphone_statistics(mono: PhoneHMMs, data, training: str):
    """Step 2 of the module text: the distinct contexts ``(C, 3)``, each segment's context row
    ``(N,)``, and the occupancy statistics of every (context, state) under the monophones
    (:class:`talkinghead.hmm.baum_welch.Statistics` over ``C·S`` targets, row ``c·S + j``)."""
    S = mono.n_states
    contexts, ctx_of_seg = np.unique(data.context, axis=0, return_inverse=True)
    ctx_of_seg = ctx_of_seg.ravel()
    phones = mono.phones_
    rows = np.array([mono.index_.get(phones[c], mono.index_[GLOBAL]) for c in data.context[:, 1]], np.int64)
    chains, method, _ = _chains(data, training, S, rows[:, None] * S + np.arange(S),
                                ctx_of_seg[:, None] * S + np.arange(S), mono.slack_frames)
    E = mono.means_.shape[-1]
    stats = accumulate(data.O, chains, mono.means_.reshape(-1, E), mono.variances_.reshape(-1, E),
                       mono.stay_.reshape(-1), method, n_targets=len(contexts) * S)
    return contexts, ctx_of_seg, stats


def fit_tree_hmms(est: PhoneHMMs, Ls, Vs, phones) -> PhoneHMMs:
    """Train ``est`` (``context="tree"``) on ``Ls`` ``[(T_k, 3K+3)]`` / ``Vs`` ``[(T_k, D)]`` by
    the recipe of the module text; ``phones``: the K phone names of L.  Returns ``est``."""
    if est.training not in TRAINING:
        raise ValueError(f"training must be one of {TRAINING}, got {est.training!r}")
    phones = list(phones)
    S = est.n_states
    mono = fit_hmms(type(est)(**{**est.get_params(), "context": "mono"}), Ls, Vs, phones)
    data = prepare(Ls, Vs, len(phones), est.upsample, est.windows)
    floor = np.maximum(est.var_floor * data.O.var(axis=0), 1e-12)
    contexts, ctx_of_seg, stats = triphone_statistics(mono, data, est.training)
    C, E = len(contexts), data.O.shape[1]
    questions = questions_for(phones)

    means, variances, stay, counts, trees, names = [], [], [], [], [], []
    occ, first = stats.occ.reshape(C, S), stats.first.reshape(C, S, E)
    second, visits = stats.second.reshape(C, S, E), stats.visits.reshape(C, S)
    for j in range(S):
        seen = np.flatnonzero(visits[:, j] > 0)
        tree, leaf = build_tree(contexts[seen], occ[seen, j], first[seen, j], second[seen, j], questions, floor,
                                est.mdl_factor, est.min_occupancy, first_leaf=len(names))
        n = tree.n_leaves
        o, f, s2, v = _pooled(leaf - len(names), n, occ[seen, j], first[seen, j], second[seen, j], visits[seen, j])
        if np.any(o <= 0):
            raise NetworkError(f"state {j + 1}: a tree leaf has no occupancy")
        mu = f / o[:, None]
        means.append(mu)
        variances.append(np.maximum(s2 / o[:, None] - mu * mu, floor))
        stay.append(np.clip(1.0 - v / o, STAY_CLIP, 1 - STAY_CLIP))
        counts.append(np.bincount(leaf - len(names), minlength=n))
        names += [f"s{j + 1}.{k}" for k in range(n)]
        trees.append(tree)
        log.info("state %d: %d triphones in %d leaves", j + 1, len(seen), n)
    est.means_, est.variances_ = np.concatenate(means), np.concatenate(variances)
    est.stay_, est.counts_ = np.concatenate(stay), np.concatenate(counts).astype(np.int64)
    est.questions_, est.trees_, est.names_ = questions, trees, names
    est.index_ = {n: i for i, n in enumerate(names)}
    est.phones_ = phones

    # 4. re-estimate the tied states
    seg_states = np.stack([t.leaves(data.context, questions) for t in trees], axis=1)   # (N, S)
    chains, method, back = _chains(data, est.training, S, seg_states, slack=est.slack_frames)
    history = [dict(h, stage="mono-" + h["stage"]) for h in mono.history_]
    passes = est.embedded_iter if method == "baum-welch" else est.max_iter
    pos = _em_passes(est, history, "tree-" + method, data.O, chains, floor, max(passes, 1), method,
                     int(chains.length.sum()))
    est.history_ = history

    # 5. durations: a duration tree over the triphones' state durations
    d = back(pos)                                                      # (N, S), NaN where left out
    ok = ~np.isnan(d).any(axis=1)
    n_c = np.bincount(ctx_of_seg[ok], minlength=C).astype(np.float64)
    dsum, dsq = np.zeros((C, S)), np.zeros((C, S))
    np.add.at(dsum, ctx_of_seg[ok], d[ok])
    np.add.at(dsq, ctx_of_seg[ok], d[ok] ** 2)
    dfloor = np.full(S, max(est.var_floor * float(d[ok].var()), 1e-3))
    have = np.flatnonzero(n_c > 0)
    dtree, dleaf = build_tree(contexts[have], n_c[have], dsum[have], dsq[have], questions, dfloor, est.mdl_factor,
                              est.min_occupancy)
    o, f, s2, _ = _pooled(dleaf, dtree.n_leaves, n_c[have], dsum[have], dsq[have], np.zeros(len(have)))
    est.dur_mean_ = f / o[:, None]
    est.dur_var_ = np.maximum(s2 / o[:, None] - est.dur_mean_ ** 2, dfloor)
    est.trees_ = trees + [dtree]
    log.info("trained %d tied states (%s) and %d duration leaves from %d triphones", len(names), est.training,
             dtree.n_leaves, C)
    return est
