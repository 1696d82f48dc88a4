"""The training kernel: the LSTM recursion (L1)-(L7) and BPTT (B1)-(B9) for K stacked directions
(K = 1: LSTM, K = 2: BLSTM), keeping the cache BPTT needs (private; the public entry points are
:func:`talkinghead.nn.functional.stacked_lstm_forward` / :func:`~talkinghead.nn.functional.stacked_lstm_backward`).

It computes exactly :mod:`talkinghead.nn.reference` (tests/nn/test_nn_reference.py, 1e-12 in
float64); the layout and why it is fast are in docs/nn.md, "The optimised layout", and the
measurements in docs/performance.md.  Inputs are validated by the entry points, not here.

Layout (invisible outside): direction-major and in STEP order, so that every big array is K
contiguous blocks and the GEMMs before and after the loop read and write them in place: gates
A (K, T, B, 4H) with gate j in columns jH:(j+1)H (torch order i, f, g, o), states Hs, Cs
(K, T+1, B, H).  Step s of direction k is time s (forward) or T-1-s (reverse); the reverse
direction's input X[::-1] is copied once.  The working arrays of one step are the (K, B, ·)
views A[:, s], Hs[:, s], ...
"""

from __future__ import annotations

import numpy as np

from talkinghead.nn._workspace import scratch
from talkinghead.threads import blas_threads

__all__ = ["forward", "backward", "gate_constants"]


def gate_constants(H: int, dtype, lead: tuple = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constants for activating all four gates with ONE tanh call, shape ``lead + (4H,)`` (gate j
    in columns jH:(j+1)H): σ(a) = ½ tanh(½ a) + ½ for i, f, o and tanh(a) for g, so
    y = tanh(s ⊙ a) ⊙ s + c with s = (½, ½, 1, ½) and c = (½, ½, 0, ½) per gate.  q = (0, 0, 1, 0)
    gives the derivative in the output y as (1 - y)(y + q): y(1-y) for the sigmoids,
    (1-y)(1+y) = 1-y² for tanh."""
    shape = tuple(lead) + (4, H)
    s = np.full(shape, 0.5, dtype=dtype)
    s[..., 2, :] = 1.0
    c = np.full(shape, 0.5, dtype=dtype)
    c[..., 2, :] = 0.0
    q = np.zeros(shape, dtype=dtype)
    q[..., 2, :] = 1.0
    flat = tuple(lead) + (4 * H,)
    return s.reshape(flat), c.reshape(flat), q.reshape(flat)


def scan_forward(A, M, W_hh, peep, reverse, ws=None, Hs=None, h0=None, c0=None):
    """Run the LSTM recursion (L1)-(L6) for K directions stacked, with the masking rule (L7).

    ``A (K, T, B, 4H)``: on entry s ⊙ (W_ih x + b) in **step** order, pre-scaled by the gate
    constants ``s`` of :func:`gate_constants` (½ on i, f, o) so that one tanh activates all four
    gates; overwritten in place by the activated gates.  ``M (K, T, B, H)`` 0/1 mask in step order,
    or None when nothing is padded.  ``W_hh (K, 4H, H)`` and ``peep (K, 3, H)`` or None, unscaled.

    Returns the cache (step order): ``A (K, T, B, 4H)`` activated gates, ``Hs, Cs (K, T+1, B, H)``
    states (step 0 is the zero initial state), ``TC (K, T, B, H)`` tanh of the candidate cell,
    ``Ct`` the candidate cell (with peepholes or padding only), ``Y (K, T, B, H)`` outputs (zero
    on padding).  ``ws``: optional :class:`~talkinghead.nn._workspace.Workspace` for all of these arrays.  ``Hs``: optional
    ``(K, T+1, B, H)`` array (any row stride) the states h are written into.  ``h0, c0
    (K, B, H)``: the initial state (zeros when None; the carried state of a chunked layer).

    The recurrent product s ⊙ W_hh h_{t-1} is two batched matmuls per step, one per column half
    [i f | g o] (why: OpenBLAS's small-matrix kernel is faster on the halves than on the whole).
    """
    K, T, B, G4 = A.shape
    H = G4 // 4
    H2 = 2 * H
    dt = A.dtype
    S, C, _ = gate_constants(H, dt, (K, B))                 # (K, B, 4H)
    # recurrent weights, scaled and transposed, per column half: Wr[j, k] = (s ⊙ W_hh[k])ᵀ[:, half j]
    Wr = scratch(ws, "Wr", (2, K, H, H2), dt)
    Wt = W_hh.transpose(0, 2, 1)                              # (K, H, 4H) view
    for j in range(2):
        np.multiply(Wt[:, :, j * H2:(j + 1) * H2], S[0, 0, j * H2:(j + 1) * H2], out=Wr[j])
    if Hs is None:
        Hs = scratch(ws, "Hs", (K, T + 1, B, H), dt)
    Cs = scratch(ws, "Cs", (K, T + 1, B, H), dt)
    Hs[:, 0] = 0.0 if h0 is None else h0                # initial state h_0, c_0 (zeros by default)
    Cs[:, 0] = 0.0 if c0 is None else c0
    TC = scratch(ws, "TC", (K, T, B, H), dt)
    Y = scratch(ws, "Ys", (K, T, B, H), dt) if M is not None else None
    Ct = scratch(ws, "Ct", (K, T, B, H), dt) if (peep is not None or M is not None) else None
    rec = scratch(ws, "rec", (K, B, G4), dt)
    tmp = scratch(ws, "tmp", (K, B, H), dt)
    if peep is not None:   # ½ w (the pre-scale), broadcast once to (K, B, H)
        w_ci, w_cf, w_co = (np.broadcast_to(0.5 * peep[:, j, None, :], (K, B, H)).copy() for j in range(3))
        S3, C3 = S[..., :3 * H], C[..., :3 * H]
    full = None if M is None else M.all(axis=(0, 2, 3))
    # one BLAS thread for the loop (why: with two, OpenBLAS's hand-off slows these tiny products)
    with blas_threads(1):
        _forward_steps(A, Hs, Cs, TC, Ct, Y, M, full, Wr, rec, tmp, S, C,
                       None if peep is None else (w_ci, w_cf, w_co, S3, C3))
    if Y is None:
        Y = Hs[:, 1:]
    return {"A": A, "Hs": Hs, "Cs": Cs, "TC": TC, "Ct": Ct, "Y": Y, "M": M, "full": full,
            "W_hh": W_hh, "peep": peep, "reverse": reverse}


def _forward_steps(A, Hs, Cs, TC, Ct, Y, M, full, Wr, rec, tmp, S, C, peep):
    """The time loop of :func:`scan_forward` (arguments: its arrays; ``peep`` is None or the
    tuple ``(½ w_ci, ½ w_cf, ½ w_co, S[..., :3H], C[..., :3H])``)."""
    K, T, B, G4 = A.shape
    H = G4 // 4
    H2 = 2 * H
    rec_lo, rec_hi = rec[..., :H2], rec[..., H2:]
    if peep is not None:
        w_ci, w_cf, w_co, S3, C3 = peep
    matmul, mul, add, tanh = np.matmul, np.multiply, np.add, np.tanh
    for s in range(T):
        a = A[:, s]                                     # (K, B, 4H): gates i, f, g, o of step s
        h_prev, c_prev = Hs[:, s], Cs[:, s]
        matmul(h_prev, Wr[0], rec_lo)                   # s ⊙ W_hh h_{t-1}  (both directions)
        matmul(h_prev, Wr[1], rec_hi)
        add(a, rec, a)                                  # s ⊙ z,  z = W_ih x_t + b + W_hh h_{t-1}
        i, f, g, o = a[..., :H], a[..., H:H2], a[..., H2:3 * H], a[..., 3 * H:]
        if peep is None:
            tanh(a, a)                                  # (L1)-(L3), (L5): i, f, o = σ(z) = ½ tanh(½ z) + ½,
            mul(a, S, a)                                #                  g = tanh(z)
            add(a, C, a)
        else:
            mul(w_ci, c_prev, tmp)                      # (L1) peephole: z_i += w_ci ⊙ c_{t-1}
            add(i, tmp, i)
            mul(w_cf, c_prev, tmp)                      # (L2) peephole: z_f += w_cf ⊙ c_{t-1}
            add(f, tmp, f)
            a3 = a[..., :3 * H]
            tanh(a3, a3)                                # i, f = σ(z), g = tanh(z)
            mul(a3, S3, a3)
            add(a3, C3, a3)
        ct = Cs[:, s + 1] if Ct is None else Ct[:, s]
        mul(f, c_prev, ct)                              # (L4) c̃_t = f ⊙ c_{t-1}
        mul(i, g, tmp)
        add(ct, tmp, ct)                                #            + i ⊙ g
        if peep is not None:
            mul(w_co, ct, tmp)                          # (L5) peephole: z_o += w_co ⊙ c̃_t
            add(o, tmp, o)
            tanh(o, o)                                  # o = σ(z_o) = ½ tanh(½ z_o) + ½
            o *= 0.5
            o += 0.5
        tc = TC[:, s]
        tanh(ct, tc)
        if M is None or full[s]:
            h = Hs[:, s + 1]
            mul(o, tc, h)                               # (L6) h_t = o ⊙ tanh(c̃_t)
            if Ct is not None:
                np.copyto(Cs[:, s + 1], ct)
            if Y is not None:
                np.copyto(Y[:, s], h)
        else:                                           # (L7) masking: frozen state, zero output
            m = M[:, s]                                 # (K, B, H)
            y = Y[:, s]
            mul(o, tc, y)
            y *= m                                      # y_t = m h̃_t
            h, c = Hs[:, s + 1], Cs[:, s + 1]
            np.subtract(h_prev, mul(m, h_prev, tmp), h)
            h += y                                      # h_t = m h̃_t + (1 - m) h_{t-1}
            np.subtract(c_prev, mul(m, c_prev, tmp), c)
            mul(m, ct, tmp)
            c += tmp                                    # c_t = m c̃_t + (1 - m) c_{t-1}


def scan_backward(dYs, sc, ws=None, overwrite=False, inject=None, state_out=None):
    """Back-propagation through time for :func:`scan_forward`, equations (B1)-(B9).

    ``dYs (K, T, B, H)`` errors arriving at the outputs, in step order.  Returns
    ``dZ (K, T, B, 4H)`` (errors at the gate pre-activations, step order) and the peephole
    gradients ``dpeep (K, 3, H)`` or None; the weight gradients are GEMMs in
    :func:`backward`.  Nothing of the forward pass is recomputed: the gates, tanh(c̃) and
    the states come from the cache.  ``ws``: optional :class:`~talkinghead.nn._workspace.Workspace` for the temporaries.
    ``overwrite=True`` writes dZ over the cached gates ``A`` (the cache is then used up; why: the
    step's block is written where it was just read, not into a second array fetched from memory).
    The recurrent product (B9) is split in two halves of the 4H gate rows, as in the forward.
    ``inject``: optional dict step s -> ``(dh, dc)``, each ``(K, B, H)``: errors arriving from
    outside at the state (h, c) after step s (a chunked layer's carried state feeds its lookahead
    and the next chunk); they are added to δh, δc before step s.  ``state_out``: optional dict
    that receives ``"h0"``, ``"c0"`` (K, B, H): ∂E/∂h_0 and ∂E/∂c_0, the δh, δc left after step 0.
    """
    A, Cs, TC, Ct, M, full = sc["A"], sc["Cs"], sc["TC"], sc["Ct"], sc["M"], sc["full"]
    W_hh, peep = sc["W_hh"], sc["peep"]
    K, T, B, G4 = A.shape
    H = G4 // 4
    H2 = 2 * H
    dt = A.dtype
    Q = gate_constants(H, dt, (K, B))[2]                       # (K, B, 4H)
    dZ = A if overwrite else scratch(ws, "dZ", A.shape, dt)
    dh = scratch(ws, "dh", (K, B, H), dt)      # δh_t: dE/dh_t carried from step t+1 (through W_hh)
    dc = scratch(ws, "dc", (K, B, H), dt)      # δc_t: dE/dc_t carried from step t+1
    dh[...] = 0.0
    dc[...] = 0.0
    dht = scratch(ws, "dht", (K, B, H), dt)    # δh̃_t
    dct = scratch(ws, "dct", (K, B, H), dt)    # δc̃_t
    dact = scratch(ws, "dact", (K, B, G4), dt)
    dq = scratch(ws, "dq", (K, B, G4), dt)
    tmp = scratch(ws, "tmp", (K, B, H), dt)
    w_ci = w_cf = w_co = None
    if peep is not None:
        w_ci, w_cf, w_co = (np.broadcast_to(peep[:, j, None, :], (K, B, H)).copy() for j in range(3))
    with blas_threads(1):                   # as in scan_forward
        _backward_steps(dYs, A, Cs, TC, M, full, W_hh, Q, dZ, dh, dc, dht, dct, dact, dq, tmp,
                        None if peep is None else (w_ci, w_cf, w_co), inject)
    if state_out is not None:
        state_out["h0"], state_out["c0"] = dh.copy(), dc.copy()     # ∂E/∂h_0, ∂E/∂c_0
    dpeep = None
    if peep is not None:
        dpeep = np.empty((K, 3, H), dtype=dt)
        dpeep[:, 0] = np.einsum("ktbh,ktbh->kh", dZ[..., :H], Cs[:, :T])      # (G5) Σ δz_i ⊙ c_{t-1}
        dpeep[:, 1] = np.einsum("ktbh,ktbh->kh", dZ[..., H:H2], Cs[:, :T])    # Σ δz_f ⊙ c_{t-1}
        dpeep[:, 2] = np.einsum("ktbh,ktbh->kh", dZ[..., 3 * H:], Ct)         # Σ δz_o ⊙ c̃_t
    return dZ, dpeep


def _backward_steps(dYs, A, Cs, TC, M, full, W_hh, Q, dZ, dh, dc, dht, dct, dact, dq, tmp, peep, inject=None):
    """The time loop of :func:`scan_backward` (arguments: its arrays; ``peep`` is None or the
    tuple ``(w_ci, w_cf, w_co)`` broadcast to (K, B, H)).  ``dZ`` may be ``A`` itself: every gate
    value of step s is read before δz of step s is written over it."""
    K, T, B, G4 = A.shape
    H = G4 // 4
    H2 = 2 * H
    W_lo, W_hi = W_hh[:, :H2], W_hh[:, H2:]                     # (K, 2H, H): rows of gates i, f | g, o
    if peep is not None:
        w_ci, w_cf, w_co = peep
    one = A.dtype.type(1)          # a numpy scalar: a Python 1 costs a conversion per call
    matmul, mul, add, sub = np.matmul, np.multiply, np.add, np.subtract
    for s in range(T - 1, -1, -1):
        if inject and s in inject:                      # errors from outside at (h_t, c_t)
            add(dh, inject[s][0], dh)
            add(dc, inject[s][1], dc)
        a = A[:, s]
        i, f, g, o = a[..., :H], a[..., H:H2], a[..., H2:3 * H], a[..., 3 * H:]
        tc = TC[:, s]
        c_prev = Cs[:, s]
        dz = dZ[:, s]
        dz_i, dz_f, dz_g, dz_o = dz[..., :H], dz[..., H:H2], dz[..., H2:3 * H], dz[..., 3 * H:]
        masked = M is not None and not full[s]
        add(dYs[:, s], dh, dht)                         # (B1) δh̃_t = δy_t + δh_t
        if masked:
            m = M[:, s]
            dht *= m                                    #      ... times m_t (no error on padding)
        sub(one, a, dact)                               # (B2) gate derivatives from the outputs:
        add(a, Q, dq)                                   #      σ' = y(1-y), tanh' = (1-y)(1+y)
        mul(dact, dq, dact)
        mul(tc, tc, dct)                                # (B4) δc̃ = δh̃ ⊙ o ⊙ (1 - tanh²c̃)
        sub(one, dct, dct)
        mul(dct, o, dct)
        mul(dct, dht, dct)
        if masked:
            mul(dc, m, tmp)                             #        + m δc_t
            add(dct, tmp, dct)
        else:
            add(dct, dc, dct)                           #        + m δc_t  (m = 1)
        mul(dht, tc, dz_o)                              # (B3) δz_o = δh̃ ⊙ tanh(c̃) ⊙ σ'(z_o)
        if peep is not None:
            dz_o *= dact[..., 3 * H:]
            mul(dz_o, w_co, tmp)                        #        δc̃ += w_co ⊙ δz_o  (peephole)
            dct += tmp
        if masked:                                      # (B8) δc_{t-1} = (1-m) δc_t + δc̃ ⊙ f (+ peepholes)
            mul(dc, m, tmp)
            dc -= tmp
            mul(dct, f, tmp)
            dc += tmp
        else:
            mul(dct, f, dc)                             # (B8) δc_{t-1} = δc̃ ⊙ f  (m = 1)
        mul(dct, c_prev, dz_f)                          # (B6) δz_f = δc̃ ⊙ c_{t-1} ⊙ σ'(z_f)
        mul(dct, i, tmp)                                # (B7) δz_g = δc̃ ⊙ i ⊙ tanh'(z_g)
        mul(dct, g, dz_i)                               # (B5) δz_i = δc̃ ⊙ g ⊙ σ'(z_i)
        np.copyto(dz_g, tmp)                            #      (i and g are read before δz overwrites them)
        if peep is None:
            mul(dz, dact, dz)                           #      (the σ', tanh' factors of B3, B5-B7)
        else:
            dz3 = dz[..., :3 * H]
            dz3 *= dact[..., :3 * H]
            mul(dz_i, w_ci, tmp)                        # (B8) + w_ci ⊙ δz_i + w_cf ⊙ δz_f
            dc += tmp
            mul(dz_f, w_cf, tmp)
            dc += tmp
        if masked:                                      # (B9) δh_{t-1} = (1-m) δh_t + W_hhᵀ δz
            mul(dh, m, tmp)
            dh -= tmp
            matmul(dz[..., :H2], W_lo, tmp)
            dh += tmp
        else:                                           #      (m = 1)
            matmul(dz[..., :H2], W_lo, dh)
        matmul(dz[..., H2:], W_hi, tmp)
        add(dh, tmp, dh)


def forward(X, m, W_ih, W_hh, bias, peep, reverse, ws=None, h0=None, c0=None):
    """Forward pass of K = len(reverse) directions, keeping the cache for :func:`backward`.

    ``X (T, B, D)``, ``m (T, B)`` 0/1 mask of X's dtype or None (nothing padded),
    ``W_ih (K*4H, D)``, ``W_hh (K, 4H, H)``, ``bias (K*4H,)``, ``peep (K, 3, H)`` or None
    -> ``Y (T, B, K*H)`` (directions concatenated) and the cache.  With a :class:`~talkinghead.nn._workspace.Workspace`
    ``ws``, Y and the cache live in it (valid until the next call with the same ``ws``).
    ``h0, c0 (K, B, H)``: the initial state of each direction in step order (zeros when None).
    The state after every step is in the cache: ``cache["scan"]["Hs"]``, ``["Cs"]`` (K, T+1, B, H).
    """
    T, B, D = X.shape
    K = len(reverse)
    G4 = W_hh.shape[1]
    H = G4 // 4
    # The GEMM operands of direction k side by side, in step order: XH[k, s] = [x | 1 | h_{t-1}]
    # (B, D+1+H): x of step s (X, or X[::-1] for a reverse direction), a column of ones for the
    # bias, and the state before step s (the scan writes h there; row T holds the last state).
    # The input GEMM reads [x | 1] and the weight-gradient GEMM all of it, so x is copied once,
    # and the bias is added by the GEMM and its gradient comes out of one.
    E = D + 1 + H
    XH = scratch(ws, "XH", (K, T + 1, B, E), X.dtype)
    for k, rev in enumerate(reverse):
        np.copyto(XH[k, :T, :, :D], X[::-1] if rev else X)
    XH[:, :, :, D] = 1.0
    XH[:, T, :, :D] = 0.0
    s_ = gate_constants(H, X.dtype)[0]                         # (4H,) gate pre-scale (see scan_forward)
    Wsb = scratch(ws, "Wsb", (K, G4, D + 1), X.dtype)              # [s ⊙ W_ih | s ⊙ b]
    np.multiply(W_ih.reshape(K, G4, D), s_[:, None], out=Wsb[:, :, :D])
    np.multiply(bias.reshape(K, G4), s_, out=Wsb[:, :, D])
    A = scratch(ws, "A", (K, T, B, G4), X.dtype)
    for k in range(K):                          # one GEMM per direction: s ⊙ (W_ih x_t + b), all steps
        np.matmul(XH[k, :T, :, :D + 1].reshape(T * B, D + 1), Wsb[k].T, out=A[k].reshape(T * B, G4))
    M = None
    if m is not None and not m.all():
        M = scratch(ws, "M", (K, T, B, H), X.dtype)
        for k, rev in enumerate(reverse):
            M[k] = (m[::-1] if rev else m)[:, :, None]
    sc = scan_forward(A, M, W_hh, peep, reverse, ws, Hs=XH[..., D + 1:], h0=h0, c0=c0)
    Y = scratch(ws, "Y", (T, B, K, H), X.dtype)
    for k, rev in enumerate(reverse):
        np.copyto(Y[:, :, k], sc["Y"][k, ::-1] if rev else sc["Y"][k])
    cache = {"X": X, "XH": XH, "scan": sc, "W_ih": W_ih}
    return Y.reshape(T, B, K * H), cache


def backward(dY, cache, need_dX: bool = True, ws=None, out=None, overwrite: bool = False, inject=None,
             state_out=None):
    """BPTT through :func:`forward`, ``dY (T, B, K*H)``: returns ``dX (T, B, D)`` (None
    if not ``need_dX``), ``dW_ih (K*4H, D)``, ``dW_hh (K, 4H, H)``, ``dbias (K*4H,)``, ``dpeep``.

    ``ws``: optional :class:`~talkinghead.nn._workspace.Workspace` for the temporaries and dX.  ``out``: optional dict with
    arrays ``weight_ih (K*4H, D)``, ``weight_hh (K, 4H, H)``, ``bias (K*4H,)`` the weight gradients
    are written into (the layer's gradient views: no copy).  ``overwrite=True`` lets the
    backward pass write over the cache (see :func:`scan_backward`): it cannot be used again.
    ``inject``, ``state_out``: errors at intermediate states and ∂E/∂(h_0, c_0), as in
    :func:`scan_backward`."""
    X, XH, sc, W_ih = cache["X"], cache["XH"], cache["scan"], cache["W_ih"]
    reverse = sc["reverse"]
    T, B, D = X.shape
    K, _, _, G4 = sc["A"].shape
    H = G4 // 4
    dY4 = dY.reshape(T, B, K, H)
    dt = sc["A"].dtype
    dYs = scratch(ws, "dYs", (K, T, B, H), dt)                     # to step order
    for k, rev in enumerate(reverse):
        np.copyto(dYs[k], dY4[::-1, :, k] if rev else dY4[:, :, k])
    dZ, dpeep = scan_backward(dYs, sc, ws, overwrite, inject, state_out)
    # weight gradients as ONE GEMM per direction after the loop, in step order (a sum over steps
    # is a sum over times): Σ_t δz_t [x_t | 1 | h_{t-1}]ᵀ = [dW_ih | db | dW_hh] (4H, D+1+H), with
    # the operands side by side in XH (see forward)
    out = {} if out is None else out
    dW_hh = out.get("weight_hh")
    if dW_hh is None:
        dW_hh = np.empty((K, G4, H), dtype=dt)
    dW_ih = out.get("weight_ih")
    if dW_ih is None:
        dW_ih = np.empty((K * G4, D), dtype=dt)
    dbias = out.get("bias")
    if dbias is None:
        dbias = np.empty(K * G4, dtype=dt)
    E = XH.shape[-1]
    G = scratch(ws, "dWx", (G4, E), dt)
    for k in range(K):
        np.matmul(dZ[k].reshape(T * B, G4).T, XH[k, :T].reshape(T * B, E), out=G)
        np.copyto(dW_ih[k * G4:(k + 1) * G4], G[:, :D])           # (G1) Σ_t δz_t x_tᵀ
        np.copyto(dbias[k * G4:(k + 1) * G4], G[:, D])             # (G3) Σ_t δz_t
        np.copyto(dW_hh[k], G[:, D + 1:])                          # (G2) Σ_t δz_t h_{t-1}ᵀ
    dX = None
    if need_dX:                                 # (G4) δx_t = Σ_k W_ih[k]ᵀ δz_t[k], in time order
        dX = scratch(ws, "dX", (T, B, D), dt)
        first = True
        for k, rev in enumerate(reverse):
            Wk = W_ih[k * G4:(k + 1) * G4]
            if first and not rev:
                np.matmul(dZ[k].reshape(T * B, G4), Wk, out=dX.reshape(T * B, D))
            else:
                P = np.matmul(dZ[k].reshape(T * B, G4), Wk, out=scratch(ws, "dXk", (T * B, D), dt)).reshape(T, B, D)
                P = P[::-1] if rev else P
                if first:
                    np.copyto(dX, P)
                else:
                    dX += P
            first = False
    return dX, dW_ih, dW_hh, dbias, dpeep

