"""BPTT exercises: an LSTM step forward and backward, the reverse direction over a padded batch,
a BLSTM layer's concatenated output by per-sequence reversal, the dense output layer with the SSE loss, and one momentum step (Fan et al., ICASSP 2015, Eqs. 10-15).

Fill in every function below at ``raise NotImplementedError``, then let the library grade it::

    talkinghead learn check --file lstm_exercises.py                # every exercise
    talkinghead learn check step_forward --file lstm_exercises.py   # one of them
    talkinghead learn list                                          # the exercises, in order

The grader runs your functions on fixed, seeded inputs and compares every tensor they return with
the expected values and with central differences (float64), and prints per tensor what is wrong.
Equations (L1)-(L7), (B1)-(B9), (G1)-(G4) and Eqs. 10-15 are those of ``docs/nn.md``; the
library's own version of each function is in ``talkinghead/nn/reference.py`` (no peeking until
the grader says you are done).

Conventions (torch's): gates ordered i, f, g, o in blocks of H rows, ``W_ih (4H, D)``,
``W_hh (4H, H)``, one bias ``b (4H,)``; no peepholes here.  One step works on a batch, ``x (B, D)``,
states ``h, c (B, H)``, mask ``m (B,)`` (1 on real frames, 0 on padding).  Sequences are
time-major, ``X (T, B, D)`` with ``mask (T, B)``.  Only numpy is needed.
"""

import numpy as np


def sigmoid(z):
    """σ(z) = 1 / (1 + e^(−z)), written as ½ tanh(½ z) + ½ (it never overflows).  Given."""
    return 0.5 * np.tanh(0.5 * z) + 0.5


# ---------------------------------------------------------------------------------------------
# Exercise step_forward: one LSTM step, (L1)-(L7)
# ---------------------------------------------------------------------------------------------

def lstm_step_forward(x, h_prev, c_prev, m, W_ih, W_hh, b):
    """One time step of the LSTM, equations (L1)-(L7).

    ``x (B, D)``, ``h_prev, c_prev (B, H)``, ``m (B,)`` of 0/1, ``W_ih (4H, D)``, ``W_hh (4H, H)``,
    ``b (4H,)``.  Compute z = W_ih x + W_hh h_prev + b, split it into the gate blocks i, f, g, o,
    the gates (L1)-(L3), (L5), the new cell c̃ (L4) and output h̃ (L6), then the masking rule (L7):
    a padded row (m = 0) keeps h_prev and c_prev and outputs y = 0.

    Returns ``y, h, c`` (each ``(B, H)``) and ``cache``: whatever your backward step needs.
    """
    ### BEGIN SOLUTION
    m = np.asarray(m, dtype=np.float64).reshape(-1, 1)
    z = x @ W_ih.T + h_prev @ W_hh.T + b
    z_i, z_f, z_g, z_o = np.split(z, 4, axis=1)
    i, f, g, o = sigmoid(z_i), sigmoid(z_f), np.tanh(z_g), sigmoid(z_o)
    c_new = f * c_prev + i * g
    h_new = o * np.tanh(c_new)
    c = m * c_new + (1 - m) * c_prev
    h = m * h_new + (1 - m) * h_prev
    y = m * h_new
    cache = (x, h_prev, c_prev, m, i, f, g, o, c_new, W_ih, W_hh)
    return y, h, c, cache
    ### END SOLUTION


# ---------------------------------------------------------------------------------------------
# Exercise step_backward: BPTT through one step, (B1)-(B9) and (G1)-(G4)
# ---------------------------------------------------------------------------------------------

def lstm_step_backward(dy, dh, dc, cache):
    """BPTT through one step of :func:`lstm_step_forward`, equations (B1)-(B9), (G1)-(G4).

    ``dy (B, H)``: ∂E/∂y_t from above; ``dh, dc (B, H)``: ∂E/∂h_t and ∂E/∂c_t carried back from
    step t+1.  Mind the two paths into c_{t-1} (through f_t, and around a padded step) and into
    h_{t-1} (through W_hh, and around a padded step).

    Returns ``dx (B, D)``, ``dh_prev (B, H)``, ``dc_prev (B, H)``, ``dW_ih (4H, D)``,
    ``dW_hh (4H, H)``, ``db (4H,)`` (this step's share, summed over the batch).
    """
    ### BEGIN SOLUTION
    x, h_prev, c_prev, m, i, f, g, o, c_new, W_ih, W_hh = cache
    tc = np.tanh(c_new)
    dh_new = m * (dy + dh)
    dz_o = dh_new * tc * o * (1 - o)
    dc_new = dh_new * o * (1 - tc ** 2) + m * dc
    dz_i = dc_new * g * i * (1 - i)
    dz_f = dc_new * c_prev * f * (1 - f)
    dz_g = dc_new * i * (1 - g ** 2)
    dc_prev = (1 - m) * dc + dc_new * f
    dz = np.concatenate([dz_i, dz_f, dz_g, dz_o], axis=1)
    dh_prev = (1 - m) * dh + dz @ W_hh
    return dz @ W_ih, dh_prev, dc_prev, dz.T @ x, dz.T @ h_prev, dz.sum(axis=0)
    ### END SOLUTION


# ---------------------------------------------------------------------------------------------
# Exercise reverse: the reverse direction of a BLSTM over a padded batch, forward and BPTT
# ---------------------------------------------------------------------------------------------

def lstm_reverse_forward(X, mask, W_ih, W_hh, b):
    """The reverse direction over a padded batch, using your :func:`lstm_step_forward`.

    ``X (T, B, D)``, ``mask (T, B)`` of 0/1 (a short sequence is padded at its end).  Run
    t = T-1, ..., 0 from h = c = 0.  Do not reverse each sequence: the masking rule (L7) freezes
    the zero state through a short sequence's padding, so its recursion starts at its own last
    frame.  Returns ``Y (T, B, H)`` (zero on padding) and a cache for the backward pass.
    """
    ### BEGIN SOLUTION
    T, B, _ = X.shape
    H = W_hh.shape[1]
    h, c = np.zeros((B, H)), np.zeros((B, H))
    Y = np.zeros((T, B, H))
    caches = {}
    for t in range(T - 1, -1, -1):
        Y[t], h, c, caches[t] = lstm_step_forward(X[t], h, c, mask[t], W_ih, W_hh, b)
    return Y, (caches, X.shape, H)
    ### END SOLUTION


def lstm_reverse_backward(dY, cache):
    """BPTT through :func:`lstm_reverse_forward`, using your :func:`lstm_step_backward`: visit
    the steps in the opposite order of the forward pass, carrying δh and δc (zero to start).

    ``dY (T, B, H)`` -> ``dX (T, B, D)``, ``dW_ih (4H, D)``, ``dW_hh (4H, H)``, ``db (4H,)``
    (summed over steps and sequences).
    """
    ### BEGIN SOLUTION
    caches, (T, B, D), H = cache
    dX = np.zeros((T, B, D))
    dh, dc = np.zeros((B, H)), np.zeros((B, H))
    dW_ih = dW_hh = db = 0.0
    for t in range(T):
        dX[t], dh, dc, gi, gh, gb = lstm_step_backward(dY[t], dh, dc, caches[t])
        dW_ih, dW_hh, db = dW_ih + gi, dW_hh + gh, db + gb
    return dX, dW_ih, dW_hh, db
    ### END SOLUTION


# ---------------------------------------------------------------------------------------------
# Exercise blstm: a BLSTM layer's output, the two halves concatenated, and BPTT through it
# ---------------------------------------------------------------------------------------------

def lstm_scan_forward(X, mask, W_ih, W_hh, b):
    """Given: the forward direction, t = 0, ..., T-1 from h = c = 0, with your
    :func:`lstm_step_forward`.  ``X (T, B, D)`` -> ``Y (T, B, H)`` and a cache."""
    T, B, _ = X.shape
    H = W_hh.shape[1]
    h, c = np.zeros((B, H)), np.zeros((B, H))
    Y = np.zeros((T, B, H))
    steps = []
    for t in range(T):
        Y[t], h, c, cache = lstm_step_forward(X[t], h, c, mask[t], W_ih, W_hh, b)
        steps.append(cache)
    return Y, (steps, X.shape, H)


def lstm_scan_backward(dY, cache):
    """Given: BPTT through :func:`lstm_scan_forward` with your :func:`lstm_step_backward`.
    ``dY (T, B, H)`` -> ``dX (T, B, D)``, ``dW_ih``, ``dW_hh``, ``db``."""
    steps, (T, B, D), H = cache
    dX = np.zeros((T, B, D))
    dh, dc = np.zeros((B, H)), np.zeros((B, H))
    dW_ih = dW_hh = db = 0.0
    for t in range(T - 1, -1, -1):
        dX[t], dh, dc, gi, gh, gb = lstm_step_backward(dY[t], dh, dc, steps[t])
        dW_ih, dW_hh, db = dW_ih + gi, dW_hh + gh, db + gb
    return dX, dW_ih, dW_hh, db


def reverse_sequences(X, lengths):
    """Reverse every sequence of a padded batch within its own length: frame t of sequence b
    becomes frame ``lengths[b] - 1 - t``, and the padding stays at the end (``X[::-1]`` would
    put a short sequence's padding first).  ``X (T, B, ...)``, ``lengths (B,)`` of ints.
    Returns a new array of X's shape; the function is its own inverse.
    """
    ### BEGIN SOLUTION
    out = np.zeros_like(X)
    for k, n in enumerate(lengths):
        out[:n, k] = X[:n, k][::-1]
    return out
    ### END SOLUTION


def blstm_forward(X, mask, fwd, rev):
    """A BLSTM layer: ``Y (T, B, 2H)``, the forward direction's outputs in ``Y[..., :H]`` and the
    reverse direction's in ``Y[..., H:]`` (torch's layout).  ``fwd``, ``rev``: the tuples
    ``(W_ih, W_hh, b)`` of the two directions.

    Compute the reverse direction by per-sequence reversal: reverse each sequence with
    :func:`reverse_sequences`, run :func:`lstm_scan_forward` over it with the same mask (the
    padding is still at the end), and reverse its outputs back.  Returns Y (zero on padding)
    and a cache for :func:`blstm_backward`.
    """
    ### BEGIN SOLUTION
    lengths = mask.sum(axis=0).astype(int)
    Y_f, cache_f = lstm_scan_forward(X, mask, *fwd)
    Y_r, cache_r = lstm_scan_forward(reverse_sequences(X, lengths), mask, *rev)
    return np.concatenate([Y_f, reverse_sequences(Y_r, lengths)], axis=2), (cache_f, cache_r, lengths)
    ### END SOLUTION


def blstm_backward(dY, cache):
    """BPTT through :func:`blstm_forward`: split ``dY (T, B, 2H)`` into its halves, send each
    half back through its own direction (the reverse half in the reversed time of its forward
    pass), and return ``dX (T, B, D)`` (both directions' input errors, in the original time
    order, added), then ``dW_ih, dW_hh, db`` of the forward direction and of the reverse one:
    7 values.
    """
    ### BEGIN SOLUTION
    cache_f, cache_r, lengths = cache
    H = dY.shape[2] // 2
    dX_f, *g_f = lstm_scan_backward(dY[..., :H], cache_f)
    dX_r, *g_r = lstm_scan_backward(reverse_sequences(dY[..., H:], lengths), cache_r)
    return (dX_f + reverse_sequences(dX_r, lengths), *g_f, *g_r)
    ### END SOLUTION


# ---------------------------------------------------------------------------------------------
# Exercise dense_sse: a dense layer (the output layer with the identity, Eq. 12) and the loss
# ---------------------------------------------------------------------------------------------

def dense_forward(X, W, b, activation):
    """y = f(W x + b) on every frame: ``X (T, B, D)``, ``W (N, D)``, ``b (N,)``, ``activation``
    "tanh" or "identity" (the linear output layer, Eq. 12).  Returns ``Y (T, B, N)`` and a cache."""
    ### BEGIN SOLUTION
    Y = X @ W.T + b
    if activation == "tanh":
        Y = np.tanh(Y)
    return Y, (X, Y, W, activation)
    ### END SOLUTION


def dense_backward(dY, cache):
    """Back-propagation through :func:`dense_forward` (Eqs. 14-15 for the identity):
    ``dY (T, B, N)`` -> ``dX (T, B, D)``, ``dW (N, D)``, ``db (N,)`` summed over all frames."""
    ### BEGIN SOLUTION
    X, Y, W, activation = cache
    delta = dY * (1 - Y ** 2) if activation == "tanh" else dY
    N, D = W.shape
    return delta @ W, delta.reshape(-1, N).T @ X.reshape(-1, D), delta.reshape(-1, N).sum(axis=0)
    ### END SOLUTION


def sse(Yhat, V, mask):
    """Eq. 10: E = ½ Σ_{real t} ||ŷ_t − v_t||², ``Yhat, V (T, B, N)``, ``mask (T, B)``; a float."""
    ### BEGIN SOLUTION
    return 0.5 * float(np.sum(mask[..., None] * (Yhat - V) ** 2))
    ### END SOLUTION


def sse_grad(Yhat, V, mask):
    """Eq. 13: ∂E/∂ŷ = m ⊙ (ŷ − v), ``(T, B, N)`` (zero on padded frames)."""
    ### BEGIN SOLUTION
    return mask[..., None] * (Yhat - V)
    ### END SOLUTION


# ---------------------------------------------------------------------------------------------
# Exercise momentum: one step of momentum SGD, Eq. 11
# ---------------------------------------------------------------------------------------------

def momentum_step(w, velocity, grad, lr, momentum):
    """Eq. 11: Δw(r) = m Δw(r−1) − α ∂E/∂w, then w ← w + Δw.  ``w, velocity, grad`` arrays of one
    shape; returns the new ``(w, velocity)`` as new arrays (leave the inputs unchanged)."""
    ### BEGIN SOLUTION
    velocity = momentum * velocity - lr * grad
    return w + velocity, velocity
    ### END SOLUTION
