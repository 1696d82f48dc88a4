"""The chunked kernel: the latency-controlled (B)LSTM of Zhang et al. (2016, arXiv 1510.08983)
on a segmented batch, built from the training kernel :mod:`talkinghead.nn._lstm_train` (private;
the public entry points are :func:`talkinghead.nn.functional.lc_lstm_forward` /
:func:`~talkinghead.nn.functional.lc_lstm_backward`).

It computes exactly :func:`talkinghead.nn.reference.lc_blstm_forward` (tests/nn/test_nn_chunked.py,
1e-12 in float64), but instead of the reference's loop over chunks it makes three kernel calls
per layer, whatever the number of chunks C:

* the forward direction's chunk frames of all chunks, in time order, are ONE sequence of C*N
  frames per utterance (chunk c+1 starts from the state chunk c ended in: that is just the
  recursion going on), run from the given initial state;
* the forward direction's lookahead frames of all C segments are one batch of C*B sequences of
  L frames, each starting from the state after its chunk (read from the first run's cache);
* the reverse direction over all C*B segments is one batch (each starts fresh at its end).

In BPTT the lookahead run's ∂E/∂(h_0, c_0) are injected into the first run at the chunk ends
(``inject`` of :func:`talkinghead.nn._lstm_train.backward`).

Segmented layout (as in the reference): ``S (N+L, C*B, D)``, chunk c of sequence b in column
c*B + b, ``smask (N+L, C*B)``.  Weights are the stacked arrays of the training kernel.
"""

from __future__ import annotations

import numpy as np

from talkinghead.nn import _lstm_infer, _lstm_train
from talkinghead.nn._workspace import Workspace

__all__ = ["forward", "backward", "infer_segment", "main_frames", "from_main_frames"]


def main_frames(S: np.ndarray, N: int, B: int) -> np.ndarray:
    """The chunk frames of a segmented array in time order: ``S (N+L, C*B, ·)`` -> ``(C*N, B, ·)``."""
    C = S.shape[1] // B
    return S[:N].reshape((N, C, B) + S.shape[2:]).swapaxes(0, 1).reshape((C * N, B) + S.shape[2:])


def from_main_frames(Y: np.ndarray, N: int, B: int) -> np.ndarray:
    """Inverse of :func:`main_frames`: ``(C*N, B, ·)`` -> ``(N, C*B, ·)``."""
    C = Y.shape[0] // N
    return Y.reshape((C, N, B) + Y.shape[2:]).swapaxes(0, 1).reshape((N, C * B) + Y.shape[2:])


def _mask_or_none(m):
    return None if m is None or m.all() else np.ascontiguousarray(m)


def _direction(W_ih, W_hh, bias, peep, k):
    G4 = W_hh.shape[1]
    return (W_ih[k * G4:(k + 1) * G4], W_hh[k:k + 1], bias[k * G4:(k + 1) * G4],
            None if peep is None else peep[k:k + 1])


def forward(S, sm, W_ih, W_hh, bias, peep, reverse, N: int, B: int, state=None, ws: dict | None = None):
    """Latency-controlled forward pass of K = len(reverse) directions over a segmented batch.

    ``S (N+L, C*B, D)``, ``sm (N+L, C*B)`` 0/1 of S's dtype or None, stacked weights as in
    :func:`talkinghead.nn._lstm_train.forward`, ``N`` the chunk, ``B`` the number of sequences.
    ``state``: optional dict k -> ``(h, c)`` each ``(B, H)``, the state a forward direction k enters
    chunk 0 with (zeros when absent; streaming passes the state the last call left).
    ``ws``: optional dict of :class:`Workspace` (one per kernel call is made in it).
    Returns ``Y (N+L, C*B, K*H)`` and the cache; ``cache["state"]`` maps each forward direction k
    to the ``(h, c)`` after the last chunk's N frames (what the next chunk would start from).
    """
    T1, CB, D = S.shape
    C = CB // B
    L = T1 - N
    K, G4 = len(reverse), W_hh.shape[1]
    H = G4 // 4
    ws = {} if ws is None else ws
    Y = np.empty((T1, CB, K, H), dtype=S.dtype)
    parts, out_state = [], {}
    for k, rev in enumerate(reverse):
        Wk = _direction(W_ih, W_hh, bias, peep, k)
        if rev:         # fresh at each segment's end: one batch of C*B segments
            Yr, cr = _lstm_train.forward(S, sm, *Wk, (True,), ws.setdefault(f"r{k}", Workspace()))
            Y[:, :, k] = Yr
            parts.append(("rev", cr))
            continue
        h0 = c0 = None
        if state is not None and k in state:
            h0, c0 = (np.asarray(a, dtype=S.dtype).reshape(1, B, H) for a in state[k])
        Xm = np.ascontiguousarray(main_frames(S, N, B))                     # (C*N, B, D)
        mm = None if sm is None else _mask_or_none(main_frames(sm, N, B))
        Ym, cm = _lstm_train.forward(Xm, mm, *Wk, (False,), ws.setdefault(f"m{k}", Workspace()), h0=h0, c0=c0)
        Y[:N, :, k] = from_main_frames(Ym, N, B)
        Hs, Cs = cm["scan"]["Hs"][0], cm["scan"]["Cs"][0]                  # (C*N+1, B, H)
        out_state[k] = (Hs[C * N].copy(), Cs[C * N].copy())
        cl = None
        if L > 0:       # the lookahead of chunk c starts from the state after its N frames
            hl = Hs[N::N].reshape(1, CB, H)                                 # state after step (c+1)N - 1
            cl0 = Cs[N::N].reshape(1, CB, H)
            ml = None if sm is None else _mask_or_none(sm[N:])
            Yl, cl = _lstm_train.forward(np.ascontiguousarray(S[N:]), ml, *Wk, (False,),
                                         ws.setdefault(f"l{k}", Workspace()), h0=hl, c0=cl0)
            Y[N:, :, k] = Yl
        parts.append(("fwd", cm, cl))
    cache = {"parts": parts, "N": N, "B": B, "shape": S.shape, "W_ih": W_ih, "K": K, "H": H,
             "peep": peep is not None, "state": out_state, "ws": ws}
    return Y.reshape(T1, CB, K * H), cache


def backward(dY, cache, need_dX: bool = True, out: dict | None = None):
    """BPTT through :func:`forward`: ``dY (N+L, C*B, K*H)`` -> ``(dS (N+L, C*B, D) or None,
    dW_ih (K*4H, D), dW_hh (K, 4H, H), dbias (K*4H,), dpeep (K, 3, H) or None)``.

    ``out``: optional dict of arrays ``weight_ih``, ``weight_hh``, ``bias`` the gradients are
    written into.  A forward direction's gradients are the sums over its two runs (chunk frames
    and lookahead frames); the lookahead run's ∂E/∂(h_0, c_0) enter the chunk-frame run at the
    chunk ends."""
    N, B, (T1, CB, D), K, H = cache["N"], cache["B"], cache["shape"], cache["K"], cache["H"]
    ws = cache["ws"]
    C, L, G4 = CB // B, T1 - N, 4 * H
    dt = dY.dtype
    dY4 = dY.reshape(T1, CB, K, H)
    out = {} if out is None else out
    dW_ih = out.get("weight_ih")
    dW_ih = np.empty((K * G4, D), dtype=dt) if dW_ih is None else dW_ih
    dW_hh = out.get("weight_hh")
    dW_hh = np.empty((K, G4, H), dtype=dt) if dW_hh is None else dW_hh
    dbias = out.get("bias")
    dbias = np.empty(K * G4, dtype=dt) if dbias is None else dbias
    dpeep = np.empty((K, 3, H), dtype=dt) if cache["peep"] else None
    dS = np.zeros((T1, CB, D), dtype=dt) if need_dX else None
    for k, part in enumerate(cache["parts"]):
        rows = slice(k * G4, (k + 1) * G4)
        g = {"weight_ih": dW_ih[rows], "weight_hh": dW_hh[k:k + 1], "bias": dbias[rows]}
        if part[0] == "rev":
            dX, _, _, _, dp = _lstm_train.backward(np.ascontiguousarray(dY4[:, :, k]), part[1], need_dX,
                                                   ws=ws[f"r{k}"], out=g)
            if need_dX:
                dS += dX
            if dp is not None:
                dpeep[k] = dp[0]
            continue
        _, cm, cl = part
        inject = None
        if cl is not None:      # the lookahead first: its initial-state errors go to the chunk ends
            st = {}
            gl = {"weight_ih": np.empty((G4, D), dtype=dt), "weight_hh": np.empty((1, G4, H), dtype=dt),
                  "bias": np.empty(G4, dtype=dt)}
            dXl, _, _, _, dpl = _lstm_train.backward(np.ascontiguousarray(dY4[N:, :, k]), cl, need_dX,
                                                     ws=ws[f"l{k}"], out=gl, state_out=st)
            if need_dX:
                dS[N:] += dXl
            dh0, dc0 = st["h0"][0].reshape(C, B, H), st["c0"][0].reshape(C, B, H)
            inject = {(c + 1) * N - 1: (dh0[c][None], dc0[c][None]) for c in range(C)}
        dYm = np.ascontiguousarray(main_frames(dY4[:N, :, k], N, B))
        dXm, _, _, _, dpm = _lstm_train.backward(dYm, cm, need_dX, ws=ws[f"m{k}"], out=g, inject=inject)
        if need_dX:
            dS[:N] += from_main_frames(dXm, N, B)
        if dpm is not None:
            dpeep[k] = dpm[0]
        if cl is not None:
            g["weight_ih"] += gl["weight_ih"]
            g["weight_hh"] += gl["weight_hh"]
            g["bias"] += gl["bias"]
            if dpl is not None:
                dpeep[k] += dpl[0]
    return dS, dW_ih, dW_hh, dbias, dpeep


def infer_segment(S, W_ih, W_hh, bias, peep, reverse, N: int, state=None, prepared: dict | None = None):
    """One segment of a stream (C = 1, no padding) for synthesis: the outputs of :func:`forward`
    in ONE call of the synthesis kernel :func:`talkinghead.nn._lstm_infer.infer` for all K
    directions (with one segment the forward direction's lookahead simply continues its chunk
    frames, and only the state after the N chunk frames is kept).

    ``S (N+L, B, D)``; ``state``: dict k -> ``(h, c)`` ``(B, H)`` for the forward directions, or
    None.  Returns ``Y (N+L, B, K*H)`` and the new state dict."""
    K, G4 = len(reverse), W_hh.shape[1]
    H = G4 // 4
    B = S.shape[1]
    h0 = np.zeros((K, B, H), dtype=S.dtype)
    c0 = np.zeros((K, B, H), dtype=S.dtype)
    for k, (h, c) in (state or {}).items():
        h0[k], c0[k] = h, c
    st: dict = {}
    Y = _lstm_infer.infer(S, None, W_ih, W_hh, bias, peep, reverse, prepared, None, h0, c0, st)
    new = {k: (st["h"][N, k].copy(), st["c"][N, k].copy()) for k, rev in enumerate(reverse) if not rev}
    return Y, new
