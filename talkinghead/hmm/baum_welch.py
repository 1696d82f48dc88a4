"""Baum–Welch re-estimation of tied-state Gaussian HMMs over chains (Rabiner 1989, Eqs. 40 and
52–53; the HTK Book, Sects. 8.4 HRest and 8.5 HERest).

The parameters are a *pool* of P states, each with one diagonal Gaussian ``μ_p``, ``σ²_p``
``(E,)`` and a self-loop ``a_pp``.  A chain (:mod:`talkinghead.hmm.forward_backward`) is a run of
frames of the observation matrix ``O`` ``(F, E)`` with a sequence of pool states:

* **HRest** (within segments): one phone segment and the S states of one model;
* **HERest** (embedded): one whole utterance and the states of its phones' models concatenated,
  so the phone boundaries inside the utterance are free;
* **Viterbi** (segmental k-means, HInit): as HRest, with γ the indicator of the best path.

The E-step (:func:`accumulate`) sums, per pool state, the occupancy ``Γ_p = Σ γ_t``, the first and
second moments ``Σ γ_t o_t``, ``Σ γ_t o_t²`` and the visits (a chain without skips passes each of
its positions exactly once), and the total log-likelihood.  The M-step (:func:`update`):

    μ_p = Σ γ o / Γ_p,   σ²_p = max(Σ γ o² / Γ_p − μ_p², floor),   a_pp = 1 − visits_p / Γ_p

(the transition re-estimate ``Σ ξ_t(p, p) / Σ γ_t(p)`` of a no-skip chain, clipped to
``[1e-3, 1 − 1e-3]``).  The floored variance and the clipped self-loop are the constrained maxima
of EM's auxiliary function (it is unimodal in each), so the log-likelihood never falls from one
pass to the next.  Pure NumPy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from talkinghead.hmm.forward_backward import forward_backward

__all__ = ["Chains", "Statistics", "accumulate", "chain_loglik_matrix", "update"]

STAY_CLIP = 1e-3
#: Cells (chains × frames × max(states, features)) of one vectorised chunk (≈ 32 MB per array).
CHUNK_CELLS = 4_000_000


@dataclass
class Chains:
    """N chains over the rows of ``O``: chain n covers rows ``start[n] : start[n] + length[n]``
    and passes the pool states ``states[n, :n_states[n]]`` in order (``states`` ``(N, Q)`` int,
    padded with 0).  ``targets`` ``(N, Q)`` (optional): where each position's statistics go, if
    not to its own pool state (the per-triphone statistics of tree building, gathered under the
    monophones)."""

    start: np.ndarray
    length: np.ndarray
    states: np.ndarray
    n_states: np.ndarray
    targets: np.ndarray | None = None

    @staticmethod
    def _pad(lists) -> np.ndarray:
        Q = max((len(s) for s in lists), default=1)
        out = np.zeros((len(lists), Q), np.int64)
        for k, s in enumerate(lists):
            out[k, :len(s)] = s
        return out

    @classmethod
    def from_lists(cls, start, length, state_lists, target_lists=None) -> "Chains":
        """Chains from per-chain sequences of pool states (ragged), and optionally of targets."""
        n = np.array([len(s) for s in state_lists], np.int64)
        return cls(np.asarray(start, np.int64), np.asarray(length, np.int64), cls._pad(state_lists), n,
                   None if target_lists is None else cls._pad(target_lists))


@dataclass
class Statistics:
    """Accumulated E-step statistics of P pool states: ``occ`` ``(P,)`` Γ, ``first`` / ``second``
    ``(P, E)`` Σγo / Σγo², ``visits`` ``(P,)``, ``loglik`` (total), ``positions`` ``(N, Q)`` the
    occupancy of each chain position (expected state durations, in frames)."""

    occ: np.ndarray
    first: np.ndarray
    second: np.ndarray
    visits: np.ndarray
    loglik: float
    positions: np.ndarray


def chain_loglik_matrix(O: np.ndarray, means: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """Diagonal-Gaussian log densities of a batch: ``O`` ``(n, T, E)``, ``means`` / ``variances``
    ``(n, Q, E)`` -> ``(n, T, Q)`` (one batched matrix product per term)."""
    iv = 1.0 / variances
    quad = (O * O) @ iv.transpose(0, 2, 1) - 2.0 * O @ (means * iv).transpose(0, 2, 1) \
        + np.sum(means * means * iv, axis=2)[:, None, :]
    return -0.5 * (quad + np.sum(np.log(2 * np.pi * variances), axis=2)[:, None, :])


def _chunks(chains: Chains, E: int):
    """Index arrays of chains grouped by length so that one chunk holds about ``CHUNK_CELLS``."""
    order = np.argsort(chains.length, kind="stable")
    a = 0
    while a < len(order):
        b = a + 1
        width = max(int(chains.n_states[order[a]]), E)
        while b < len(order):
            w = max(width, int(chains.n_states[order[b]]))
            if (b + 1 - a) * int(chains.length[order[b]]) * w > CHUNK_CELLS:
                break
            width, b = w, b + 1
        yield order[a:b]
        a = b


def _viterbi_gamma(logb, lengths, n_states, log_stay, log_next):
    """γ as the indicator of each chain's best path (``n_states`` must all be Q)."""
    from talkinghead.hmm.train import viterbi_segments

    N, T, Q = logb.shape
    if np.any(n_states != Q):
        raise ValueError("Viterbi chains must all have the same number of states")
    paths, scores = viterbi_segments(logb, lengths, log_stay, log_next)
    gamma = np.zeros((N, T, Q))
    valid = np.arange(T)[None, :] < lengths[:, None]
    n_idx, t_idx = np.nonzero(valid)
    gamma[n_idx, t_idx, paths[n_idx, t_idx]] = 1.0
    return gamma, scores


def accumulate(O: np.ndarray, chains: Chains, means: np.ndarray, variances: np.ndarray, stay: np.ndarray,
               method: str = "baum-welch", n_targets: int | None = None) -> Statistics:
    """The E-step over every chain: ``O`` ``(F, E)``; pool ``means`` / ``variances`` ``(P, E)``,
    ``stay`` ``(P,)``; ``method`` "baum-welch" (forward–backward occupancies) or "viterbi" (best
    path).  Returns the :class:`Statistics` of the pool (module text), or of ``n_targets``
    targets when the chains carry ``targets``."""
    if method not in ("baum-welch", "viterbi"):
        raise ValueError(f"method must be 'baum-welch' or 'viterbi', got {method!r}")
    E = means.shape[1]
    P = means.shape[0] if chains.targets is None else int(n_targets)
    occ, visits = np.zeros(P), np.zeros(P)
    first, second = np.zeros((P, E)), np.zeros((P, E))
    positions = np.zeros(chains.states.shape)
    total = 0.0
    log_stay_all, log_next_all = np.log(stay), np.log1p(-stay)
    for idx in _chunks(chains, E):
        lens, ns = chains.length[idx], chains.n_states[idx]
        T, Q = int(lens.max()), int(ns.max())
        st = chains.states[idx, :Q]                                                    # (n, Q)
        rows = chains.start[idx][:, None] + np.minimum(np.arange(T)[None, :], lens[:, None] - 1)
        Ob = O[rows]                                                                   # (n, T, E)
        logb = chain_loglik_matrix(Ob, means[st], variances[st])
        if method == "viterbi":
            gamma, ll = _viterbi_gamma(logb, lens, ns, log_stay_all[st], log_next_all[st])
        else:
            gamma, ll = forward_backward(logb, lens, ns, log_stay_all[st], log_next_all[st])
        total += float(ll.sum())
        real = np.arange(Q)[None, :] < ns[:, None]
        g = gamma.sum(axis=1)                                                          # (n, Q)
        positions[idx, :Q] = g
        key = st[real] if chains.targets is None else chains.targets[idx, :Q][real]
        occ += np.bincount(key, g[real], minlength=P)
        visits += np.bincount(key, minlength=P)
        A = sp.csr_matrix((np.ones(key.size), (key, np.arange(key.size))), shape=(P, key.size))
        gT = gamma.transpose(0, 2, 1)                                                  # (n, Q, T)
        first += A @ (gT @ Ob)[real]
        second += A @ (gT @ (Ob * Ob))[real]
    return Statistics(occ, first, second, visits, total, positions)


def update(stats: Statistics, means: np.ndarray, variances: np.ndarray, stay: np.ndarray, floor: np.ndarray,
           min_occ: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The M-step (module text): new ``(means (P, E), variances (P, E), stay (P,))``; a pool state
    with occupancy below ``min_occ`` keeps its parameters.  ``floor`` ``(E,)``."""
    seen = stats.occ >= min_occ
    n = np.where(seen, stats.occ, 1.0)[:, None]
    mu = stats.first / n
    var = np.maximum(stats.second / n - mu * mu, floor)
    a = np.clip(1.0 - stats.visits / n[:, 0], STAY_CLIP, 1 - STAY_CLIP)
    return (np.where(seen[:, None], mu, means), np.where(seen[:, None], var, variances), np.where(seen, a, stay))
