"""The forward–backward algorithm in log space for left-to-right chains without skips
(Rabiner, Proc. IEEE 1989, Sect. III-A: the forward variable α, Eqs. 19–20; the backward
variable β, Eqs. 24–25; the state occupancy γ, Eq. 27).

A *chain* of ``Q`` emitting states is entered in state 0 at its first frame; in state ``q`` it
stays with probability ``a_qq`` or moves on to ``q + 1`` with ``1 − a_qq``, and after its last
frame it leaves state ``Q − 1`` (the exit ``1 − a_{Q−1,Q−1}`` into HTK's non-emitting exit state
is part of the likelihood).  A phone segment is a chain of S states (HRest, re-estimation within
the segment); an utterance is the chains of its phones concatenated (HERest, embedded
re-estimation with the phone boundaries free).  In log space, with ``b_q(o_t)`` the emission
density::

    log α_0(0) = log b_0(o_0)
    log α_t(q) = logaddexp(log α_{t−1}(q) + log a_qq,  log α_{t−1}(q−1) + log(1 − a_{q−1,q−1}))
                 + log b_q(o_t)
    log β_{T−1}(q) = log(1 − a_{Q−1,Q−1}) if q = Q − 1 else −∞
    log β_t(q) = logaddexp(log a_qq + log b_q(o_{t+1}) + log β_{t+1}(q),
                           log(1 − a_qq) + log b_{q+1}(o_{t+1}) + log β_{t+1}(q+1))
    log P(O) = log α_{T−1}(Q−1) + log(1 − a_{Q−1,Q−1}),   γ_t(q) = exp(log α_t(q) + log β_t(q) − log P(O))

(``logaddexp`` of two terms is ``scipy.special.logsumexp`` over a chain's two predecessors.)
:func:`forward_backward` runs N padded chains at once: every array operation is over ``(N, Q)``,
the loop is over time only, and each chain's backward pass starts at its own last frame (a padded
array is never reversed).  :func:`viterbi_segments` is the best path through the same chains
(Rabiner 1989, Sect. III-B, the Viterbi algorithm, Eqs. 32–35).  Pure NumPy, no I/O.
"""

from __future__ import annotations

import numpy as np

__all__ = ["forward_backward"]


def forward_backward(logb: np.ndarray, lengths: np.ndarray, n_states: np.ndarray, log_stay: np.ndarray,
                     log_next: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """State occupancies and log-likelihoods of N padded left-to-right chains (module text).

    Parameters
    ----------
    logb : (N, T, Q) float
        ``log b_q(o_t)`` of chain n; entries beyond ``lengths[n]`` frames or ``n_states[n]``
        states are ignored.
    lengths : (N,) int
        Frames of each chain, ``n_states[n] ≤ lengths[n] ≤ T``.
    n_states : (N,) int
        States of each chain, ``1 ≤ n_states[n] ≤ Q``.
    log_stay, log_next : (N, Q) float
        ``log a_qq`` and ``log(1 − a_qq)``.

    Returns
    -------
    gamma : (N, T, Q) float
        ``γ_t(q) = P(state q at frame t | O)``; each real frame's row sums to 1, padding is 0.
    loglik : (N,) float
        ``log P(O)`` of each chain (all paths, exit included).
    """
    logb = np.asarray(logb, dtype=np.float64)
    N, T, Q = logb.shape
    lengths = np.asarray(lengths, dtype=np.int64)
    n_states = np.asarray(n_states, dtype=np.int64)
    if np.any(n_states < 1) or np.any(n_states > Q) or np.any(lengths > T):
        raise ValueError(f"chains need 1 <= n_states <= {Q} and lengths <= {T}")
    if np.any(lengths < n_states):
        raise ValueError("a chain without skips needs at least as many frames as states "
                         f"(lengths {lengths[lengths < n_states][:3].tolist()} < states "
                         f"{n_states[lengths < n_states][:3].tolist()})")
    rows = np.arange(N)
    real_state = np.arange(Q)[None, :] < n_states[:, None]                        # (N, Q)
    stay = np.where(real_state, log_stay, -np.inf)
    move = np.where(np.arange(Q)[None, :] < n_states[:, None] - 1, log_next, -np.inf)  # into q+1, inside the chain
    exit_ = log_next[rows, n_states - 1]                                          # (N,)
    b = np.where(real_state[:, None, :], logb, -np.inf)

    with np.errstate(invalid="ignore"):  # −inf − (−inf) never reaches a result: masked below
        alpha = np.empty((N, T, Q))
        a = np.full((N, Q), -np.inf)
        a[:, 0] = b[:, 0, 0]
        alpha[:, 0] = a
        for t in range(1, T):
            came = np.full((N, Q), -np.inf)
            came[:, 1:] = a[:, :-1] + move[:, :-1]
            a = np.logaddexp(a + stay, came) + b[:, t]
            alpha[:, t] = a
        loglik = alpha[rows, lengths - 1, n_states - 1] + exit_

        end = np.full((N, Q), -np.inf)
        end[rows, n_states - 1] = exit_
        gamma = alpha  # overwritten in place, frame by frame, from the end
        beta = end.copy()
        for t in range(T - 1, -1, -1):
            if t < T - 1:
                nxt = b[:, t + 1] + beta                    # log b_q(o_{t+1}) + log β_{t+1}(q)
                onward = np.full((N, Q), -np.inf)
                onward[:, :-1] = move[:, :-1] + nxt[:, 1:]
                new = np.logaddexp(stay + nxt, onward)
                beta = np.where((t < lengths - 1)[:, None], new, end)
            live = (t < lengths)[:, None] & real_state
            gamma[:, t] = np.exp(np.where(live, alpha[:, t] + beta - loglik[:, None], -np.inf))
    return gamma, loglik


def viterbi_segments(logb: np.ndarray, lengths: np.ndarray, log_stay: np.ndarray, log_next: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Best state paths of N segments through left-to-right HMMs without skips, each starting in
    state 0 at its first frame and leaving state S−1 after its last.

    ``logb`` ``(N, T, S)`` emission log-likelihoods (padded beyond each ``lengths[n] ≥ S``),
    ``log_stay`` / ``log_next`` ``(N, S)`` log ``a_jj`` / log ``(1 − a_jj)``.  Returns
    ``(paths (N, T) int, scores (N,))``; the score includes the exit of the last state; padded
    frames of a path are S−1."""
    N, T, S = logb.shape
    delta = np.full((N, S), -np.inf)
    delta[:, 0] = logb[:, 0, 0]
    back = np.zeros((N, T, S), dtype=bool)  # True: came from state j−1
    for t in range(1, T):
        stay = delta + log_stay
        move = np.full((N, S), -np.inf)
        move[:, 1:] = delta[:, :-1] + log_next[:, :-1]
        back[:, t] = move > stay
        new = np.maximum(stay, move) + logb[:, t]
        delta = np.where((t < lengths)[:, None], new, delta)
    scores = delta[:, S - 1] + log_next[:, S - 1]
    paths = np.full((N, T), S - 1, dtype=np.int64)
    state = np.full(N, S - 1, dtype=np.int64)
    rows = np.arange(N)
    for t in range(T - 1, -1, -1):
        active = t < lengths
        paths[active, t] = state[active]
        if t:
            state = np.where(active, state - back[rows, t, state], state)
    return paths, scores
