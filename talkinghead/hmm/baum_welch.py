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

from talkinghead.hmm.forward_backward import forward_backward, viterbi_segments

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
    monophones).  ``windows`` ``(N, Q, 2)`` (optional): the frames ``[lo, hi)`` of the chain
    where each position may be occupied (a pruning band around the labelled boundaries; runs of
    positions with the same window are computed together), outside which ``b = 0``."""

    start: np.ndarray
    length: np.ndarray
    states: np.ndarray
    n_states: np.ndarray
    targets: np.ndarray | None = None
    windows: np.ndarray | None = None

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
    ``(n, Q, E)`` -> ``(n, T, Q)`` (reference form; :func:`accumulate` computes the same by
    plain matrix products, :func:`_emissions`)."""
    iv = 1.0 / variances
    quad = np.einsum("nte,nqe->ntq", O * O, iv) - 2.0 * np.einsum("nte,nqe->ntq", O, means * iv) \
        + np.sum(means * means * iv, axis=2)[:, None, :]
    return -0.5 * (quad + np.sum(np.log(2 * np.pi * variances), axis=2)[:, None, :])


def _gauss(O: np.ndarray, mu: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``log N(o_t; μ_k, diag σ²_k)``: ``O`` ``(F, E)``, ``mu`` / ``var`` ``(K, E)`` -> ``(F, K)``,
    two BLAS products."""
    iv = 1.0 / var
    quad = (O * O) @ iv.T - 2.0 * (O @ (mu * iv).T) + np.sum(mu * mu * iv, axis=1)
    return -0.5 * (quad + np.sum(np.log(2 * np.pi * var), axis=1))


def _runs(win: np.ndarray) -> list[tuple[int, int, int, int]]:
    """``(a, b, lo, hi)``: positions ``a:b`` sharing the window ``[lo, hi)`` (``win`` ``(q, 2)``)."""
    cut = np.flatnonzero(np.any(win[1:] != win[:-1], axis=1)) + 1
    edges = np.r_[0, cut, len(win)]
    return [(int(a), int(b), int(win[a, 0]), int(win[a, 1])) for a, b in zip(edges[:-1], edges[1:])]


def _per_chain(n: int, Q: int, n_unique: int) -> bool:
    """Few long chains (HERest): one product per chain; many short chains over few states
    (HRest): one product per chunk against the chunk's distinct states."""
    return n <= 16 or n_unique > 8 * Q


def _chunks(chains: Chains, E: int):
    """Index arrays of chains grouped by first state, then length (so that the many short chains
    of HRest share a few models per chunk), each chunk about ``CHUNK_CELLS``."""
    order = np.lexsort((chains.length, chains.states[:, 0]))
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
        n, T, Q = len(idx), int(lens.max()), int(ns.max())
        st = chains.states[idx, :Q]                                                    # (n, Q)
        rows = chains.start[idx][:, None] + np.minimum(np.arange(T)[None, :], lens[:, None] - 1)
        Ob = O[rows.ravel()]                                                           # (n·T, E)
        uniq, loc = np.unique(st, return_inverse=True)
        loc = loc.reshape(n, Q)
        per_chain = _per_chain(n, Q, len(uniq)) or chains.windows is not None
        runs = None
        if chains.windows is not None:  # banded: emissions only inside each run's window
            runs = [_runs(chains.windows[i, :ns[k]]) for k, i in enumerate(idx)]
            logb = np.full((n, T, Q), -np.inf)
            for k in range(n):
                for a, b, lo, hi in runs[k]:
                    sk = st[k, a:b]
                    logb[k, lo:hi, a:b] = _gauss(Ob[k * T + lo:k * T + hi], means[sk], variances[sk])
        elif per_chain:
            logb = np.stack([_gauss(Ob[k * T:(k + 1) * T], means[st[k]], variances[st[k]]) for k in range(n)])
        else:
            G = _gauss(Ob, means[uniq], variances[uniq]).reshape(n, T, len(uniq))
            logb = np.take_along_axis(G, np.broadcast_to(loc[:, None, :], (n, T, Q)), axis=2)
        if method == "viterbi":
            gamma, ll = _viterbi_gamma(logb, lens, ns, log_stay_all[st], log_next_all[st])
        else:
            gamma, ll = forward_backward(logb, lens, ns, log_stay_all[st], log_next_all[st])
        total += float(ll.sum())
        real = np.arange(Q)[None, :] < ns[:, None]
        g = gamma.sum(axis=1)                                                          # (n, Q)
        positions[idx, :Q] = g
        key = st if chains.targets is None else chains.targets[idx, :Q]
        occ += np.bincount(key[real], g[real], minlength=P)
        visits += np.bincount(key[real], minlength=P)
        O2 = Ob * Ob
        if runs is not None:
            for k in range(n):  # per run of positions: (b − a, hi − lo) @ (hi − lo, E)
                for a, b, lo, hi in runs[k]:
                    gk = np.ascontiguousarray(gamma[k, lo:hi, a:b].T)
                    np.add.at(first, key[k, a:b], gk @ Ob[k * T + lo:k * T + hi])
                    np.add.at(second, key[k, a:b], gk @ O2[k * T + lo:k * T + hi])
        elif per_chain or chains.targets is not None:
            for k in range(n):  # (Q, T) @ (T, E) per chain
                q = ns[k]
                gk = np.ascontiguousarray(gamma[k, :, :q].T)
                np.add.at(first, key[k, :q], gk @ Ob[k * T:(k + 1) * T])
                np.add.at(second, key[k, :q], gk @ O2[k * T:(k + 1) * T])
        else:  # scatter γ onto the chunk's distinct states, then one (U, n·T) @ (n·T, E) product
            Wt = np.zeros((n, T, len(uniq)))
            np.add.at(Wt, (np.arange(n)[:, None, None], np.arange(T)[None, :, None], loc[:, None, :]), gamma)
            Wt = Wt.reshape(n * T, len(uniq)).T
            first[uniq] += Wt @ Ob
            second[uniq] += Wt @ O2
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
