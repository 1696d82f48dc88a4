"""The latency-controlled BLSTM (Zhang et al. 2016, arXiv 1510.08983, Section 3), written to be
read: the oracle of the chunked layer (torch has no equivalent).

The utterance is cut into chunks of N frames.  Chunk c is run as a *segment*: its N frames plus
the L frames after it (the lookahead, "right context").  The forward direction starts each
segment from the state it had at the end of the previous chunk's N frames (carried across
chunks); the reverse direction starts fresh (zeros) at the end of each segment.  Only the first
N outputs of a segment are the network's outputs; the lookahead outputs feed the layers above
within the same segment, so a whole stack sees at most L future frames.  With one chunk
(N >= T) and no lookahead this is the plain BLSTM of :mod:`talkinghead.nn.reference`, whose
functions (with the initial state ``h0, c0`` and its gradients) this module is built from.

Segmented arrays are time-major with the chunks side by side in the batch:
``S (N+L, C*B, D)``, chunk c of sequence b in column c*B + b, ``smask (N+L, C*B)``.  The fast
path (:mod:`talkinghead.nn._lstm_chunked`) is held to this module at 1e-12
(tests/nn/test_nn_chunked.py), and this module to central differences.
"""

import numpy as np

from talkinghead.nn.reference import _mask, lstm_backward, lstm_final_state, lstm_forward

__all__ = ["chunk_segments", "unchunk", "lc_lstm_forward", "lc_lstm_backward", "lc_blstm_forward",
           "lc_blstm_backward"]


def chunk_segments(X, mask, chunk, lookahead):
    """Cut a padded batch into the segments of the latency-controlled BLSTM.

    ``X (T, B, D)``, ``mask (T, B)`` (None: no padding), ``chunk`` N >= 1, ``lookahead`` L >= 0.
    Returns ``S (N+L, C*B, D)`` and ``smask (N+L, C*B)`` with C = ceil(T / N):
    ``S[j, c*B + b] = X[c*N + j, b]`` where that frame exists and is real, else 0 (padding).
    """
    X = np.asarray(X, dtype=np.float64)
    T, B, D = X.shape
    mask = _mask(mask, T, B)
    N, L = int(chunk), int(lookahead)
    C = -(-T // N)
    S, smask = np.zeros((N + L, C * B, D)), np.zeros((N + L, C * B))
    for c in range(C):
        for j in range(N + L):
            t = c * N + j
            if t < T:
                S[j, c * B:(c + 1) * B] = X[t] * mask[t][:, None]
                smask[j, c * B:(c + 1) * B] = mask[t]
    return S, smask


def unchunk(S, chunk, T, B):
    """The network's outputs from a segmented array: the first N frames of every segment, put
    back in time order.  ``S (N+L, C*B, D)`` -> ``(T, B, D)``."""
    N = int(chunk)
    Y = np.zeros((T, B, S.shape[2]))
    for t in range(T):
        c, j = divmod(t, N)
        Y[t] = S[j, c * B:(c + 1) * B]
    return Y


def lc_lstm_forward(S, smask, params, chunk, B):
    """The forward direction of a latency-controlled layer over a segmented batch.

    ``S (N+L, C*B, D)``, ``smask (N+L, C*B)``, ``chunk`` N, ``B`` sequences.  Segment c runs
    its N chunk frames from the state carried out of chunk c-1 (zeros for c = 0), and its L
    lookahead frames on from there; the state after the N chunk frames is what chunk c+1
    starts from.  Returns ``Y (N+L, C*B, H)`` and the cache for :func:`lc_lstm_backward`.
    """
    N = int(chunk)
    C = S.shape[1] // B
    H = params["weight_hh_l0"].shape[1]
    h, c_ = np.zeros((B, H)), np.zeros((B, H))           # the state entering chunk 0
    Y = np.zeros(S.shape[:2] + (H,))
    caches = []
    for c in range(C):
        cols = slice(c * B, (c + 1) * B)
        Y[:N, cols], cache_main = lstm_forward(S[:N, cols], smask[:N, cols], params, h0=h, c0=c_)
        h, c_ = lstm_final_state(cache_main)             # carried to chunk c+1
        Y[N:, cols], cache_look = lstm_forward(S[N:, cols], smask[N:, cols], params, h0=h, c0=c_)
        caches.append((cache_main, cache_look))
    return Y, (caches, N, B, S.shape)


def lc_lstm_backward(dY, cache):
    """BPTT through :func:`lc_lstm_forward`, chunk C-1 down to 0: a chunk's final state receives
    the error of its own lookahead's initial state plus that of chunk c+1's initial state.
    ``dY (N+L, C*B, H)`` -> ``dS (N+L, C*B, D)`` and the gradients of the forward tensors."""
    caches, N, B, shape = cache
    dY = np.asarray(dY, dtype=np.float64)
    dS = np.zeros(shape)
    grads = {}
    H = dY.shape[2]
    dh, dc = np.zeros((B, H)), np.zeros((B, H))          # nothing flows back into the last chunk
    for c in range(len(caches) - 1, -1, -1):
        cache_main, cache_look = caches[c]
        cols = slice(c * B, (c + 1) * B)
        dS[N:, cols], g_look = lstm_backward(dY[N:, cols], cache_look)
        dh_end, dc_end = dh + g_look["h0_l0"], dc + g_look["c0_l0"]     # ∂E/∂(h, c) after the chunk
        dS[:N, cols], g_main = lstm_backward(dY[:N, cols], cache_main, dh_last=dh_end, dc_last=dc_end)
        dh, dc = g_main["h0_l0"], g_main["c0_l0"]        # to chunk c-1's final state
        for g in (g_look, g_main):
            for n, v in g.items():
                if not n.startswith(("h0", "c0")):
                    grads[n] = grads.get(n, 0.0) + v
    return dS, grads


def lc_blstm_forward(S, smask, params, chunk, B):
    """Latency-controlled BLSTM layer (Zhang et al. 2016): the forward direction of
    :func:`lc_lstm_forward` and, over every segment independently, a reverse direction that starts
    fresh at the segment's end (its own last real frame).  ``S (N+L, C*B, D)`` ->
    ``Y (N+L, C*B, 2H) = concat(y_fwd, y_bwd)`` and the cache."""
    Y_fwd, cache_fwd = lc_lstm_forward(S, smask, params, chunk, B)
    Y_bwd, cache_bwd = lstm_forward(S, smask, params, reverse=True)
    return np.concatenate([Y_fwd, Y_bwd], axis=2), (cache_fwd, cache_bwd)


def lc_blstm_backward(dY, cache):
    """BPTT through :func:`lc_blstm_forward`: ``dY (N+L, C*B, 2H)`` -> ``dS (N+L, C*B, D)`` (both
    directions' input errors summed) and the gradients of both directions' tensors."""
    cache_fwd, cache_bwd = cache
    H = dY.shape[2] // 2
    dS_fwd, grads = lc_lstm_backward(dY[:, :, :H], cache_fwd)
    dS_bwd, grads_bwd = lstm_backward(dY[:, :, H:], cache_bwd)
    grads.update(grads_bwd)
    return dS_fwd + dS_bwd, grads
