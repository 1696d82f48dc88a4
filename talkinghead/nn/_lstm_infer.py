"""The synthesis kernel: the LSTM recursion (L1)-(L7) for K stacked directions with no cache and
the fewest numpy calls per step (private; the public entry point is
:func:`talkinghead.nn.functional.stacked_lstm_infer`, used by ``Network.predict``).

It computes exactly :mod:`talkinghead.nn.reference` (tests/nn/test_nn_reference.py, 1e-12 in
float64); layout in docs/nn.md, "The optimised layout", measurements in docs/performance.md.

Layout: step-major and gate-major, G[s] = (5, K, B, H) = [i, f, o, g, c_prev]: the gates are
reordered from torch's i, f, g, o to i, f, o, g so that the three sigmoid gates are one
contiguous block, and the previous cell state sits right after g, so that
[i, f] ⊙ [g, c_{t-1}] is ONE multiply and c̃_t = i ⊙ g + f ⊙ c_{t-1} one add of its halves.
"""

from __future__ import annotations

import numpy as np

from talkinghead.nn import _lstm_train
from talkinghead.nn._workspace import scratch

__all__ = ["infer", "infer_weights"]

_IFOG = (0, 1, 3, 2)   # torch gate blocks i, f, g, o -> i, f, o, g


def infer_weights(W_ih, W_hh, bias, K: int, H: int) -> dict:
    """Weights of the synthesis kernel: gates reordered to i, f, o, g, the sigmoid gates pre-scaled
    by ½ (σ(z) = ½ tanh(½ z) + ½), and W_hh laid out for the recurrent product of
    :func:`scan_infer`.

    ``W_ih (K*4H, D)``, ``W_hh (K, 4H, H)``, ``bias (K*4H,)`` -> dict of fresh arrays (the network's
    parameters are not touched): ``Wx (K*4H, D)``, ``b (K, 4H)`` and ``Wg (4, K, H, H)``, where
    ``Wg[j, k]`` is gate j of ``W_hh[k]``, transposed."""
    dt = W_hh.dtype
    D = W_ih.shape[1]
    half = dt.type(0.5)
    Wx = np.empty((K, 4, H, D), dtype=dt)
    Wi = W_ih.reshape(K, 4, H, D)
    Wh = W_hh.reshape(K, 4, H, H)
    Wg = np.empty((4, K, H, H), dtype=dt)
    b = np.empty((K, 4, H), dtype=dt)
    b4 = bias.reshape(K, 4, H)
    for j_new, j_old in enumerate(_IFOG):             # block copies: no fancy-index temporaries
        sc = half if j_new < 3 else dt.type(1)
        np.multiply(Wi[:, j_old], sc, out=Wx[:, j_new])
        np.multiply(Wh[:, j_old].transpose(0, 2, 1), sc, out=Wg[j_new])
        np.multiply(b4[:, j_old], sc, out=b[:, j_new])
    return {"Wx": Wx.reshape(K * 4 * H, D), "b": b.reshape(K, 4 * H), "Wg": Wg}


def scan_infer(G, Wg, M, full, ws=None, h0=None, c0=None):
    """The LSTM recursion (L1)-(L7) for K stacked directions, outputs only (no cache).

    ``G (T+1, 5, K, B, H)``: on entry ``G[s, :4]`` = s ⊙ (W_ih x + b) of step s, gates in the
    i, f, o, g order of :func:`infer_weights`; overwritten by the activated gates (``G[s, 4]``,
    the c slot, and the last row are work space).  ``Wg (4, K, H, H)``: the recurrent weights
    laid out by :func:`infer_weights`.
    ``M (T, K, B, 1)`` 0/1 mask in step order or None, ``full (T,)`` True where step s is
    unpadded for all sequences.  Returns ``Ys (T+1, K, B, H)``: ``Ys[0] = h_0`` and ``Ys[s+1]`` the
    state h after step s (frozen on padding, not zeroed), in ``ws`` (a work space) if given; the
    cell states stay in ``G[:, 4]`` (``G[s+1, 4]`` after step s).  ``h0, c0 (K, B, H)``: the
    initial state (zeros when None).

    Per unpadded step one batched matmul, one add and seven element-wise calls on contiguous
    blocks (why: at these sizes numpy's per-call overhead, not arithmetic, is the cost).  For
    B > 1 h_{t-1} is copied once per gate (why: with a stride-0 operand numpy's matmul skips BLAS).
    """
    T1, _, K, B, H = G.shape
    T = T1 - 1
    dt = G.dtype
    Ys = scratch(ws, "inf_Ys", (T + 1, K, B, H), dt)
    Ys[0] = 0.0 if h0 is None else h0                  # h_0 (zeros by default)
    G[0, 4] = 0.0 if c0 is None else c0                # c_0
    rec = np.empty((4, K, B, H), dtype=dt)
    h4 = np.empty((4, K, B, H), dtype=dt) if B > 1 else None
    prod = np.empty((2, K, B, H), dtype=dt)
    p0, p1 = prod[0], prod[1]
    tc = np.empty((K, B, H), dtype=dt)
    half = np.full((3, K, B, H), 0.5, dtype=dt)
    matmul, tanh, mul, add, sub = np.matmul, np.tanh, np.multiply, np.add, np.subtract
    steps = zip(G[:T, :4], G[:T, :3], G[:T, :2], G[:T, 3:], G[:T, 2], G[1:, 4], G[:T, 4], Ys[:-1], Ys[1:])
    for s, (a, sg, if_, gc, o, c, c_prev, h_prev, h) in enumerate(steps):
        # a = [i f o g] pre-activations of step s, gc = [g, c_{t-1}], c = the next step's c slot
        if h4 is None:                                 # s ⊙ W_hh h_{t-1}, all gates and directions
            matmul(h_prev, Wg, rec)
        else:
            np.copyto(h4, h_prev)
            matmul(h4, Wg, rec)
        add(a, rec, a)                                 # z = s ⊙ (W_ih x_t + b + W_hh h_{t-1})
        tanh(a, a)                                     # (L1)-(L3), (L5): g = tanh(z), and for i, f, o
        mul(sg, half, sg)                              #   σ(z) = ½ tanh(½ z) + ½
        add(sg, half, sg)
        mul(if_, gc, prod)                             # [i ⊙ g, f ⊙ c_{t-1}]
        add(p0, p1, c)                                 # (L4) c̃_t = i ⊙ g + f ⊙ c_{t-1}
        tanh(c, tc)
        mul(o, tc, h)                                  # (L6) h̃_t = o ⊙ tanh(c̃_t)
        if M is not None and not full[s]:              # (L7) padding: h, c frozen
            m = M[s]
            sub(c, c_prev, c)
            mul(c, m, c)
            add(c, c_prev, c)                          # c_t = c_{t-1} + m (c̃_t - c_{t-1})
            sub(h, h_prev, h)
            mul(h, m, h)
            add(h, h_prev, h)                          # h_t = h_{t-1} + m (h̃_t - h_{t-1})
    return Ys


def infer(X, m, W_ih, W_hh, bias, peep, reverse, prepared: dict | None = None, ws=None, h0=None, c0=None,
          states: dict | None = None):
    """Forward pass of :func:`talkinghead.nn._lstm_train.forward` for synthesis: same arguments,
    returns only ``Y (T, B, K*H)`` (zero on padded frames, always a fresh array) and keeps no
    cache.  Peephole LSTMs run the training kernel's forward (correct, not tuned).  ``prepared``:
    optional dict holding (or, when empty, receiving) the :func:`infer_weights` result for these
    very weights (the caller keeps it while the weights do not change).  ``ws``: optional
    :class:`~talkinghead.nn._workspace.Workspace` for the temporaries.  ``h0, c0 (K, B, H)``: the
    initial state in step order (zeros when None); ``states``: optional dict that receives
    ``"h"``, ``"c"`` (T+1, K, B, H), the state after every step (row 0: the initial state)."""
    if peep is not None:
        Y, cache = _lstm_train.forward(X, m, W_ih, W_hh, bias, peep, reverse, h0=h0, c0=c0)
        if states is not None:
            states["h"] = cache["scan"]["Hs"].transpose(1, 0, 2, 3).copy()
            states["c"] = cache["scan"]["Cs"].transpose(1, 0, 2, 3).copy()
        return Y
    T, B, D = X.shape
    K, G4 = len(reverse), W_hh.shape[1]
    H = G4 // 4
    prepared = {} if prepared is None else prepared
    if not prepared:
        prepared.update(infer_weights(W_ih, W_hh, bias, K, H))
    Wx, b, Wg = prepared["Wx"], prepared["b"], prepared["Wg"]
    Z = np.matmul(X.reshape(T * B, D), Wx.T,          # ONE GEMM for all t, gates, directions
                  out=scratch(ws, "inf_Z", (T * B, K * G4), X.dtype)).reshape(T, B, K, G4)
    G = scratch(ws, "inf_G", (T + 1, 5, K, B, H), X.dtype)
    M = full = None
    if m is not None and not m.all():
        M = np.empty((T, K, B, 1), dtype=X.dtype)
        ft = m.all(axis=1)                             # (T,) time order
        full = np.logical_and.reduce([ft[::-1] if rev else ft for rev in reverse])
    for k, rev in enumerate(reverse):                  # step order, + bias
        Zk = (Z[::-1, :, k] if rev else Z[:, :, k]).reshape(T, B, 4, H).transpose(0, 2, 1, 3)
        np.add(Zk, b[k].reshape(4, 1, H), out=G[:T, :4, k])
        if M is not None:
            M[:, k, :, 0] = m[::-1] if rev else m
    Ys = scan_infer(G, Wg, M, full, ws, h0, c0)
    if states is not None:
        states["h"], states["c"] = Ys.copy(), G[:, 4].copy()
    Y = np.empty((T, B, K, H), dtype=X.dtype)
    for k, rev in enumerate(reverse):
        np.copyto(Y[:, :, k], Ys[:0:-1, k] if rev else Ys[1:, k])
    if M is not None:
        Y *= m[:, :, None, None]                       # zero output on padded frames
    return Y.reshape(T, B, K * H)

