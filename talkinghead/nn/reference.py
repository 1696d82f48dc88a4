"""The LSTM, BLSTM, dense layer and loss of talkinghead.nn, written to be read: the reference.

Plain NumPy in float64, one equation per line, no speed tricks (in the style of CS231n's
``rnn_layers.py``): a step function with a cache, a loop over time, and BPTT walking the same
steps backwards.  The fast kernels the layers run (:mod:`talkinghead.nn._lstm_train` for
training, :mod:`talkinghead.nn._lstm_infer` for synthesis) compute exactly these functions;
``tests/nn/test_nn_reference.py`` holds them to 1e-12, and this module to central differences.

Every equation is tagged with its label in ``docs/nn.md``: (L1)-(L7) the forward step,
(B1)-(B9) its backward step, (G1)-(G5) the weight and input gradients, and Eq. 10-15 of
Fan et al. (ICASSP 2015) for the output layer, the loss and momentum SGD.

Shapes: one step works on a batch, ``x (B, D)``, states ``h, c (B, H)``, mask ``m (B,)`` (1 on
real frames, 0 on padding); sequences are time-major, ``X (T, B, D)`` and ``mask (T, B)``.
Parameters carry the layers' (torch's) names, gates ordered i, f, g, o in blocks of H rows:
``weight_ih_l0 (4H, D)``, ``weight_hh_l0 (4H, H)``, ``bias_l0 (4H,)`` and, optional, the
diagonal peepholes ``weight_ci_l0, weight_cf_l0, weight_co_l0 (H,)`` (Graves 2012); the reverse
direction's tensors end in ``_reverse``.  A dense layer has ``weight (H, D)`` and ``bias (H,)``.
"""

import numpy as np

__all__ = ["sigmoid", "ACTIVATIONS", "lstm_step_forward", "lstm_step_backward", "lstm_forward",
           "lstm_final_state", "lstm_backward", "blstm_forward", "blstm_backward", "dense_forward", "dense_backward",
           "sse", "sse_grad", "momentum_sgd_step"]


def sigmoid(z, out=None):
    """σ(z) = 1 / (1 + e^(−z)), written as ½ tanh(½ z) + ½ (the same number, never overflows).
    The package's one sigmoid (``functional.sigmoid`` is this); ``out``: optional result array."""
    return np.add(0.5 * np.tanh(0.5 * z), 0.5, out=out)


# activation name -> (f, f' written in the output y = f(a))
ACTIVATIONS = {
    "tanh": (np.tanh, lambda y: 1.0 - y ** 2),
    "sigmoid": (sigmoid, lambda y: y * (1.0 - y)),
    "relu": (lambda a: np.maximum(a, 0.0), lambda y: (y > 0).astype(np.float64)),
    "identity": (lambda a: a, lambda y: np.ones_like(y)),
}


# ---------------------------------------------------------------------------------------------
# One LSTM step
# ---------------------------------------------------------------------------------------------

def lstm_step_forward(x, h_prev, c_prev, m, W_ih, W_hh, b, peep=None):
    """One time step, equations (L1)-(L7).

    ``x (B, D)``, ``h_prev, c_prev (B, H)``, ``m (B,)`` 0/1 (None: every frame real),
    ``W_ih (4H, D)``, ``W_hh (4H, H)``, ``b (4H,)``, ``peep`` = (w_ci, w_cf, w_co), each ``(H,)``,
    or None.  Returns ``y, h, c (B, H)`` (the output and the states carried to the next step)
    and the cache for :func:`lstm_step_backward`.
    """
    H = W_hh.shape[1]
    m = np.ones((x.shape[0], 1)) if m is None else np.asarray(m, dtype=np.float64).reshape(-1, 1)
    w_ci, w_cf, w_co = (np.zeros(H),) * 3 if peep is None else peep
    z = x @ W_ih.T + h_prev @ W_hh.T + b                 # z (B, 4H): W_ih x_t + W_hh h_{t-1} + b
    z_i, z_f, z_g, z_o = np.split(z, 4, axis=1)          # gate blocks i, f, g, o
    i = sigmoid(z_i + w_ci * c_prev)                     # (L1)
    f = sigmoid(z_f + w_cf * c_prev)                     # (L2)
    g = np.tanh(z_g)                                     # (L3)
    c_new = f * c_prev + i * g                           # (L4)
    o = sigmoid(z_o + w_co * c_new)                      # (L5)
    h_new = o * np.tanh(c_new)                           # (L6)
    c = m * c_new + (1 - m) * c_prev                     # (L7)
    h = m * h_new + (1 - m) * h_prev                     # (L7)
    y = m * h_new                                        # (L7)
    cache = (x, h_prev, c_prev, m, i, f, g, c_new, o, W_ih, W_hh, peep is not None, w_ci, w_cf, w_co)
    return y, h, c, cache


def lstm_step_backward(dy, dh, dc, cache):
    """BPTT through one step, equations (B1)-(B9) and the step's share of (G1)-(G5).

    ``dy (B, H)``: ∂E/∂y_t from the layer above; ``dh, dc (B, H)``: ∂E/∂h_t, ∂E/∂c_t carried
    back from step t+1 (zero at the last step).  Returns ``dx (B, D)``, ``dh_prev, dc_prev
    (B, H)`` (to carry to step t-1), ``dW_ih (4H, D)``, ``dW_hh (4H, H)``, ``db (4H,)`` and
    ``dpeep`` = (dw_ci, dw_cf, dw_co) or None.
    """
    x, h_prev, c_prev, m, i, f, g, c_new, o, W_ih, W_hh, has_peep, w_ci, w_cf, w_co = cache
    tc = np.tanh(c_new)
    dh_new = m * (dy + dh)                                          # (B1)
    di_dz, df_dz, dg_dz, do_dz = i * (1 - i), f * (1 - f), 1 - g ** 2, o * (1 - o)   # (B2)
    dz_o = dh_new * tc * do_dz                                      # (B3)
    dc_new = dh_new * o * (1 - tc ** 2) + m * dc + w_co * dz_o      # (B4)
    dz_i = dc_new * g * di_dz                                       # (B5)
    dz_f = dc_new * c_prev * df_dz                                  # (B6)
    dz_g = dc_new * i * dg_dz                                       # (B7)
    dc_prev = (1 - m) * dc + dc_new * f + w_ci * dz_i + w_cf * dz_f  # (B8)
    dz = np.concatenate([dz_i, dz_f, dz_g, dz_o], axis=1)          # δz_t (B, 4H), gates i, f, g, o
    dh_prev = (1 - m) * dh + dz @ W_hh                              # (B9)
    dW_ih = dz.T @ x                                                # (G1)
    dW_hh = dz.T @ h_prev                                           # (G2)
    db = dz.sum(axis=0)                                             # (G3)
    dx = dz @ W_ih                                                  # (G4)
    dpeep = None
    if has_peep:
        dpeep = ((dz_i * c_prev).sum(axis=0), (dz_f * c_prev).sum(axis=0),   # (G5)
                 (dz_o * c_new).sum(axis=0))
    return dx, dh_prev, dc_prev, dW_ih, dW_hh, db, dpeep


# ---------------------------------------------------------------------------------------------
# One LSTM direction over a padded batch, and the BLSTM
# ---------------------------------------------------------------------------------------------

def _names(reverse):
    """The layers' names of one direction's tensors: weight_ih, weight_hh, bias, peepholes."""
    s = "_l0_reverse" if reverse else "_l0"
    return ("weight_ih" + s, "weight_hh" + s, "bias" + s), tuple(f"weight_c{k}{s}" for k in "ifo")


def _mask(mask, T, B):
    return np.ones((T, B)) if mask is None else np.asarray(mask, dtype=np.float64)


def lstm_forward(X, mask, params, reverse=False, h0=None, c0=None):
    """One LSTM direction over a padded batch: the step of (L1)-(L7) in a loop over time.

    ``X (T, B, D)``, ``mask (T, B)`` (None: no padding), ``params`` with the layer's names
    (``weight_ih_l0`` ..., ending in ``_reverse`` when ``reverse``; peepholes used when present).
    ``reverse=True`` runs t = T-1 ... 0 over the padded array: a short sequence's initial state
    stays frozen (L7) through its padding, so its recursion starts at its own last frame.
    ``h0, c0 (B, H)``: the initial state (h_0, c_0), zeros when None; truncated BPTT passes the
    previous chunk's :func:`lstm_final_state` here, and :func:`lstm_backward` then returns
    ∂E/∂h_0, ∂E/∂c_0.  Returns ``Y (T, B, H)`` (zero on padding) and the cache for
    :func:`lstm_backward`.
    """
    X = np.asarray(X, dtype=np.float64)
    T, B, _ = X.shape
    (n_ih, n_hh, n_b), n_peep = _names(reverse)
    W_ih, W_hh, b = (np.asarray(params[n], dtype=np.float64) for n in (n_ih, n_hh, n_b))
    peep = tuple(np.asarray(params[n], dtype=np.float64) for n in n_peep) if n_peep[0] in params else None
    mask = _mask(mask, T, B)
    H = W_hh.shape[1]
    given = h0 is not None or c0 is not None
    h = np.zeros((B, H)) if h0 is None else np.array(h0, dtype=np.float64).reshape(B, H)   # h_0
    c = np.zeros((B, H)) if c0 is None else np.array(c0, dtype=np.float64).reshape(B, H)   # c_0
    Y = np.zeros((T, B, H))
    steps = []
    for t in (range(T - 1, -1, -1) if reverse else range(T)):
        Y[t], h, c, cache = lstm_step_forward(X[t], h, c, mask[t], W_ih, W_hh, b, peep)
        steps.append((t, cache))
    return Y, (steps, X.shape, reverse, given, (h, c))


def lstm_final_state(cache):
    """The state ``(h, c)``, each ``(B, H)``, after the last step of :func:`lstm_forward` (t = T-1,
    or t = 0 for the reverse direction; a padded sequence's state is its last real frame's, frozen
    by L7): what the next chunk of a truncated-BPTT run takes as ``h0, c0``."""
    return cache[4]


def lstm_backward(dY, cache, dh_last=None, dc_last=None):
    """BPTT through :func:`lstm_forward`: the steps visited backwards, carrying δh and δc.

    ``dY (T, B, H)`` -> ``dX (T, B, D)`` and the gradients, under the names of the parameters
    (weight gradients summed over steps and sequences).  ``dh_last, dc_last (B, H)``: ∂E/∂h, ∂E/∂c
    of the final state (:func:`lstm_final_state`) from what comes after this chunk, zeros when
    None ("nothing flows back from after the end": truncated BPTT).  When the forward pass was
    given ``h0`` or ``c0``, the gradients also hold ``h0_l0`` and ``c0_l0`` (``..._reverse``):
    ∂E/∂h_0 and ∂E/∂c_0, the δh and δc that (B8), (B9) carry out of the first step.
    """
    steps, (T, B, D), reverse, given, _ = cache
    dY = np.asarray(dY, dtype=np.float64)
    (n_ih, n_hh, n_b), n_peep = _names(reverse)
    dX = np.zeros((T, B, D))
    H = dY.shape[2]
    dh = np.zeros((B, H)) if dh_last is None else np.array(dh_last, dtype=np.float64).reshape(B, H)
    dc = np.zeros((B, H)) if dc_last is None else np.array(dc_last, dtype=np.float64).reshape(B, H)
    grads = {n_ih: 0.0, n_hh: 0.0, n_b: 0.0}
    for t, step in reversed(steps):
        dX[t], dh, dc, dW_ih, dW_hh, db, dpeep = lstm_step_backward(dY[t], dh, dc, step)
        grads[n_ih] = grads[n_ih] + dW_ih                # the sums over t of G1-G3, G5
        grads[n_hh] = grads[n_hh] + dW_hh
        grads[n_b] = grads[n_b] + db
        if dpeep is not None:
            for n, d in zip(n_peep, dpeep):
                grads[n] = grads.get(n, 0.0) + d
    if given:
        s = "_l0_reverse" if reverse else "_l0"
        grads["h0" + s], grads["c0" + s] = dh, dc        # ∂E/∂h_0, ∂E/∂c_0
    return dX, grads


def blstm_forward(X, mask, params, h0=None, c0=None):
    """Bidirectional LSTM (Section 2 of the paper): two independent directions over the same
    input, ``Y (T, B, 2H) = concat(y_fwd, y_bwd)``.  ``params``: the BLSTM layer's tensors
    (``weight_ih_l0`` ... and ``weight_ih_l0_reverse`` ...).  ``h0, c0 (2, B, H)`` (torch's
    layout: forward, then reverse direction), zeros when None.  Returns Y and the cache."""
    h0 = (None, None) if h0 is None else h0
    c0 = (None, None) if c0 is None else c0
    Y_fwd, cache_fwd = lstm_forward(X, mask, params, reverse=False, h0=h0[0], c0=c0[0])
    Y_bwd, cache_bwd = lstm_forward(X, mask, params, reverse=True, h0=h0[1], c0=c0[1])
    return np.concatenate([Y_fwd, Y_bwd], axis=2), (cache_fwd, cache_bwd)


def blstm_backward(dY, cache):
    """BPTT through :func:`blstm_forward`: ``dY (T, B, 2H)`` -> ``dX (T, B, D)`` (the sum of both
    directions' input errors) and the gradients of both directions' tensors (with ``h0_l0`` ...
    ``c0_l0_reverse`` when the forward pass was given an initial state)."""
    cache_fwd, cache_bwd = cache
    H = dY.shape[2] // 2
    dX_fwd, grads = lstm_backward(dY[:, :, :H], cache_fwd)
    dX_bwd, grads_bwd = lstm_backward(dY[:, :, H:], cache_bwd)
    grads.update(grads_bwd)
    return dX_fwd + dX_bwd, grads


# ---------------------------------------------------------------------------------------------
# Dense layers, the linear output layer and the loss (Eqs. 10-15)
# ---------------------------------------------------------------------------------------------

def dense_forward(X, params, activation="tanh"):
    """Feed-forward layer y = f(W x + b) on every frame (F layers); with ``activation=
    "identity"`` the linear output layer ŷ = W h + b of Eq. 12.

    ``X (..., D)``, ``params`` ``weight (H, D)``, ``bias (H,)`` -> ``Y (..., H)`` and the cache.
    """
    f, _ = ACTIVATIONS[activation]
    X = np.asarray(X, dtype=np.float64)
    W, b = np.asarray(params["weight"], dtype=np.float64), np.asarray(params["bias"], dtype=np.float64)
    Y = f(X @ W.T + b)                                   # Eq. 12 (identity f)
    return Y, (X, Y, W, activation)


def dense_backward(dY, cache):
    """Back-propagation through :func:`dense_forward`: ``dY (..., H)`` -> ``dX (..., D)`` and
    ``{"weight": (H, D), "bias": (H,)}``, summed over all frames.  For the output layer δ is the
    error signal of Eq. 13 and these are Eqs. 14-15."""
    X, Y, W, activation = cache
    _, f_prime = ACTIVATIONS[activation]
    delta = f_prime(Y) * np.asarray(dY, dtype=np.float64)   # δ = f'(a) ⊙ ∂E/∂y
    D, H = X.shape[-1], Y.shape[-1]
    dW = delta.reshape(-1, H).T @ X.reshape(-1, D)      # Eq. 14: ∂E/∂W = Σ_t δ_t xᵀ_t
    db = delta.reshape(-1, H).sum(axis=0)                # Eq. 14: ∂E/∂b = Σ_t δ_t
    dX = delta @ W                                       # Eq. 15: ∂E/∂x_t = Wᵀ δ_t
    return dX, {"weight": dW, "bias": db}


def sse(Yhat, Y, mask=None):
    """E = ½ Σ_{real t} ||ŷ_t − v_t||², Eq. 10: ``Yhat, Y (T, B, N)``, ``mask (T, B)`` or None."""
    Yhat, Y = np.asarray(Yhat, dtype=np.float64), np.asarray(Y, dtype=np.float64)
    m = _mask(mask, *Yhat.shape[:2])[..., None]
    return 0.5 * float(np.sum(m * (Yhat - Y) ** 2))      # Eq. 10


def sse_grad(Yhat, Y, mask=None):
    """δ = ∂E/∂ŷ = m ⊙ (ŷ − v), Eq. 13: the error entering the linear output layer, ``(T, B, N)``."""
    Yhat, Y = np.asarray(Yhat, dtype=np.float64), np.asarray(Y, dtype=np.float64)
    m = _mask(mask, *Yhat.shape[:2])[..., None]
    return m * (Yhat - Y)                                # Eq. 13


def momentum_sgd_step(w, velocity, grad, lr, momentum):
    """Eq. 11: Δw(r) = m Δw(r−1) − α ∂E/∂w, then w ← w + Δw.  Returns the new (w, Δw)."""
    velocity = momentum * velocity - lr * grad           # Eq. 11
    return w + velocity, velocity                        # Eq. 11
