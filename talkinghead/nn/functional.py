"""Pure forward / backward functions of the network: activations, dense layers, (B)LSTM with BPTT.

Everything here is a function of arrays only (no classes, no I/O, no global state).  The layer
objects in :mod:`talkinghead.nn.layers` wrap these functions; :mod:`talkinghead.nn.network`
stacks the layers.  The equations cited as (L1)-(L6) and (B1)-(B9) are written out, each next to
the line of code that implements it, in ``docs/nn.md``; they are the LSTM of Section 2 of
Fan et al. (ICASSP 2015) in the formulation of Graves (2012, *Supervised Sequence Labelling with
Recurrent Neural Networks*, Ch. 4), with torch's gate order i, f, g, o.

Conventions
-----------
* Sequences are **time-major**: ``X`` is ``(T, B, D)``, the mask ``(T, B)`` is 1 on real frames
  and 0 on padding.
* **Masking rule.**  A padded step *freezes* the recurrent state (h, c are carried over
  unchanged), outputs zeros and carries no error.  The reverse direction runs t = T-1 ... 0 over the
  padded batch, so its zero initial state stays frozen through the padding at the end of a short
  sequence and the recursion really starts at that sequence's own last frame.  A padded batch
  therefore gives exactly the outputs and gradients of each sequence run alone.
* **Speed (cuDNN / CURRENNT style).**  The input projections of all gates and steps of a
  direction are one GEMM before the time loop (bias included); the directions of a BLSTM are
  stepped together, two batched matmuls per step over a stacked ``(K, B, H)`` state; buffers are
  pre-allocated and ufuncs write with ``out=``; the backward pass reuses the cached activations
  (nothing is recomputed); the weight gradients are one GEMM per direction after the time loop.
  The arrays are direction-major and in step order, so nothing is reordered around the loops.
* **Work spaces.**  With a :class:`Workspace` (what :class:`~talkinghead.nn.network.Network` gives
  each layer) the scratch arrays survive between calls, so repeated training steps allocate
  nothing (no page faults); without one every function allocates fresh arrays.
* **Synthesis.**  :func:`_multi_infer` / :func:`_scan_infer` run the same recursion with no cache
  and the fewest numpy calls per step (gates reordered to i, f, o, g, the previous cell state
  next to g); :func:`_multi_forward` stays the reference the tests compare it with.

Parameter dictionaries
----------------------
One LSTM direction: ``weight_ih (4H, D)``, ``weight_hh (4H, H)``, ``bias (4H,)`` and optional
diagonal peepholes ``weight_ci, weight_cf, weight_co (H,)``.  The fused K-direction form used by
:func:`blstm_forward` stacks them on a leading axis: ``weight_ih (K, 4H, D)``,
``weight_hh (K, 4H, H)``, ``bias (K, 4H)``, ``peephole (K, 3, H)`` (rows ci, cf, co).
"""

from __future__ import annotations

import numpy as np

from talkinghead.errors import NetworkError
from talkinghead.threads import blas_threads

__all__ = [
    "Workspace",
    "ACTIVATIONS",
    "sigmoid",
    "tanh",
    "relu",
    "identity",
    "activation_grad",
    "pad_batch",
    "unpad",
    "dense_forward",
    "dense_backward",
    "lstm_forward",
    "lstm_backward",
    "blstm_forward",
    "blstm_backward",
]


# ---------------------------------------------------------------------------------------------
# Activations.  Each forward takes an ``out`` array; each derivative is written in terms of the
# activation's *output* y (which the forward pass caches), so backward never recomputes f(a).
# ---------------------------------------------------------------------------------------------


def sigmoid(a: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Logistic sigmoid σ(a) = 1 / (1 + e^(-a)), computed as ½ tanh(a/2) + ½ (no overflow)."""
    out = np.multiply(a, 0.5, out=out)
    np.tanh(out, out=out)
    out *= 0.5
    out += 0.5
    return out


def tanh(a: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Hyperbolic tangent, the default hidden activation of the F layers."""
    return np.tanh(a, out=out)


def relu(a: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Rectified linear unit max(a, 0)."""
    return np.maximum(a, 0, out=out)


def identity(a: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Identity (the linear output layer, Eq. 12 of the paper)."""
    if out is None:
        return a.copy()
    if out is not a:
        np.copyto(out, a)
    return out


ACTIVATIONS = {"sigmoid": sigmoid, "tanh": tanh, "relu": relu, "identity": identity}


def activation_grad(name: str, y: np.ndarray, dy: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """dE/da = f'(a) ⊙ dE/dy, with f'(a) written in the output y = f(a).

    sigmoid: y(1-y); tanh: 1-y²; relu: [y > 0]; identity: 1.  Shapes: y, dy, out all equal.
    """
    if name == "identity":
        return dy if out is None else identity(dy, out=out)
    if name == "relu":
        return np.multiply(y > 0, dy, out=out)
    if name == "tanh":
        out = np.multiply(y, y, out=out)
        np.subtract(1, out, out=out)
    elif name == "sigmoid":
        out = np.subtract(1, y, out=out)
        out *= y
    else:
        raise NetworkError(f"unknown activation {name!r}; known: {sorted(ACTIVATIONS)}")
    out *= dy
    return out


def _check_activation(name: str) -> None:
    if name not in ACTIVATIONS:
        raise NetworkError(f"unknown activation {name!r}; known: {sorted(ACTIVATIONS)}")


# ---------------------------------------------------------------------------------------------
# Work space: scratch arrays reused from call to call
# ---------------------------------------------------------------------------------------------


class Workspace:
    """Named scratch arrays that survive between calls, so that repeated forward / backward passes
    allocate nothing.

    Why: a training step of FBB-128 on 16 × 150 frames needs ~100 MB of temporaries (gate caches,
    reordering copies).  Fresh arrays of that size are served by ``mmap`` and unmapped on free, so
    every step page-faults them in again (~8,500 minor faults, ~25 ms of system time per step).
    ``get(name, shape, dtype)`` returns a view of a flat buffer that only grows (to the largest
    size asked for under that name), so minibatches of different lengths T share it too.  Content
    is **not** initialised (like ``np.empty``), and an array handed out under a name is
    overwritten by the next ``get`` of that name: only results that do not escape the caller may
    live here.  ``nbytes`` is the memory held; :meth:`clear` releases it.
    """

    def __init__(self):
        self._bufs: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple, dtype) -> np.ndarray:
        dtype = np.dtype(dtype)
        n = 1
        for d in shape:
            n *= int(d)
        buf = self._bufs.get(name)
        if buf is None or buf.dtype != dtype or buf.size < n:
            buf = _aligned_empty(n, dtype)
            self._bufs[name] = buf
        return buf[:n].reshape(shape)

    @property
    def nbytes(self) -> int:
        return sum(b.nbytes for b in self._bufs.values())

    def clear(self) -> None:
        self._bufs.clear()


def _aligned_empty(n: int, dtype, align: int = 4096) -> np.ndarray:
    """``np.empty(n, dtype)`` starting on an ``align``-byte (page) boundary."""
    dtype = np.dtype(dtype)
    raw = np.empty(n * dtype.itemsize + align, dtype=np.uint8)
    start = (-raw.__array_interface__["data"][0]) % align
    return raw[start:start + n * dtype.itemsize].view(dtype)


def _buf(ws: Workspace | None, name: str, shape: tuple, dtype) -> np.ndarray:
    """``ws.get(name, shape, dtype)``, or a fresh ``np.empty`` when there is no work space."""
    return np.empty(shape, dtype=dtype) if ws is None else ws.get(name, shape, dtype)


# ---------------------------------------------------------------------------------------------
# Padding
# ---------------------------------------------------------------------------------------------


def pad_batch(seqs, dtype=None, ws: "Workspace | None" = None, name: str = "X") -> tuple[np.ndarray, np.ndarray]:
    """Stack a list of B sequences ``(T_k, D)`` into a zero-padded time-major batch.

    Returns ``X (T, B, D)`` with T = max T_k and ``mask (T, B)`` bool, True on real frames.
    ``dtype`` defaults to the result type of the inputs.  With a :class:`Workspace` ``ws`` both
    arrays live in it under ``name`` (valid until the next call with that name).
    """
    seqs = list(seqs)
    if not seqs:
        raise NetworkError("pad_batch needs at least one sequence")
    arrs = [np.asarray(s) for s in seqs]
    for k, a in enumerate(arrs):
        if a.ndim != 2:
            raise NetworkError(f"sequence {k} has shape {a.shape}; expected (T, D)")
        if a.shape[0] == 0:
            raise NetworkError(f"sequence {k} is empty (0 frames)")
        if a.shape[1] != arrs[0].shape[1]:
            raise NetworkError(f"sequence {k} has {a.shape[1]} features; sequence 0 has {arrs[0].shape[1]}")
    dtype = np.result_type(*arrs) if dtype is None else np.dtype(dtype)
    T = max(a.shape[0] for a in arrs)
    X = _buf(ws, "pad_" + name, (T, len(arrs), arrs[0].shape[1]), dtype)
    mask = _buf(ws, "pad_mask_" + name, (T, len(arrs)), bool)
    for b, a in enumerate(arrs):      # every element written once: frames, then zero padding
        n = a.shape[0]
        X[:n, b] = a
        X[n:, b] = 0
        mask[:n, b] = True
        mask[n:, b] = False
    return X, mask


def unpad(Y: np.ndarray, mask: np.ndarray) -> list[np.ndarray]:
    """Inverse of :func:`pad_batch`: ``Y (T, B, D)`` and a prefix ``mask (T, B)`` -> list of ``(T_k, D)``."""
    lengths = np.asarray(mask, dtype=bool).sum(axis=0)
    return [np.ascontiguousarray(Y[: int(n), b]) for b, n in enumerate(lengths)]


def _mask_array(mask, T: int, B: int, dtype) -> np.ndarray:
    """Validate a ``(T, B)`` mask and return it as 0/1 floats of ``dtype``, shape (T, B)."""
    if mask is None:
        return np.ones((T, B), dtype=dtype)
    m = np.asarray(mask)
    if m.shape != (T, B):
        raise NetworkError(f"mask has shape {m.shape}; expected (T, B) = {(T, B)}")
    if m.dtype != bool and not np.all((m == 0) | (m == 1)):
        raise NetworkError("mask must be boolean or 0/1")
    return m.astype(dtype)


# ---------------------------------------------------------------------------------------------
# Dense (feed-forward) layer
# ---------------------------------------------------------------------------------------------


def dense_forward(X: np.ndarray, params: dict, activation: str = "tanh",
                  ws: Workspace | None = None) -> tuple[np.ndarray, tuple]:
    """Feed-forward layer y = f(W x + b) applied to every frame (the F layers; with
    ``activation="identity"`` the linear output layer of Eq. 12).

    ``X (..., D)``, ``params["weight"] (H, D)``, ``params["bias"] (H,)`` -> ``Y (..., H)`` and a
    cache for :func:`dense_backward`.  With a :class:`Workspace` ``ws`` the output lives in it.
    """
    _check_activation(activation)
    W, b = params["weight"], params["bias"]
    if X.shape[-1] != W.shape[1]:
        raise NetworkError(f"dense layer expects {W.shape[1]} input features, got {X.shape[-1]}")
    X2 = X.reshape(-1, X.shape[-1])
    A = np.matmul(X2, W.T, out=_buf(ws, "dense_Y", (X2.shape[0], W.shape[0]), np.result_type(X, W)))
    #                                   # a = W x        (one GEMM over all frames)
    A += b                              #     + b
    ACTIVATIONS[activation](A, out=A)   # y = f(a), in place
    return A.reshape(X.shape[:-1] + (W.shape[0],)), (X, A, W, activation)


def dense_backward(dY: np.ndarray, cache: tuple, out: dict | None = None,
                   need_dX: bool = True, ws: Workspace | None = None) -> tuple[np.ndarray | None, dict]:
    """Back-propagation through :func:`dense_forward`.

    δ = f'(a) ⊙ dE/dy;  dE/dW = Σ_frames δ xᵀ;  dE/db = Σ_frames δ;  dE/dx = Wᵀ δ
    (for the identity output layer δ = ŷ - v, Eqs. 13-15).  ``dY (..., H)`` -> ``dX (..., D)`` and
    ``{"weight": (H, D), "bias": (H,)}``; when ``out`` holds arrays of those shapes the gradients
    are written into them.  ``need_dX=False`` skips dE/dx (the first layer of a network).  With a
    :class:`Workspace` ``ws`` the temporaries and dX live in it.
    """
    X, Y2, W, activation = cache
    X2 = X.reshape(-1, X.shape[-1])
    dA_out = None if (ws is None or activation == "identity") else ws.get("dense_dA", Y2.shape, Y2.dtype)
    dA = activation_grad(activation, Y2, dY.reshape(Y2.shape), out=dA_out)
    if out is None:
        out = {"weight": np.empty_like(W), "bias": np.empty(W.shape[0], dtype=W.dtype)}
    np.matmul(dA.T, X2, out=out["weight"])
    np.sum(dA, axis=0, out=out["bias"])
    dX = None
    if need_dX:
        dX = np.matmul(dA, W, out=_buf(ws, "dense_dX", (dA.shape[0], W.shape[1]), dA.dtype)).reshape(X.shape)
    return dX, out


# ---------------------------------------------------------------------------------------------
# LSTM: the time loop over K stacked directions (K = 1: LSTM, K = 2: BLSTM)
#
# Layout inside the loop (chosen for speed, invisible outside): direction-major and in STEP
# order, so that every big array is K contiguous blocks and the GEMMs before and after the loop
# read and write them in place: gates A (K, T, B, 4H) with gate j in columns jH:(j+1)H (torch
# order i, f, g, o), states Hs, Cs (K, T+1, B, H).  Step s of direction k is time s (forward) or
# T-1-s (reverse); the reverse direction's input X[::-1] is copied once so that its input GEMM,
# and its weight-gradient GEMMs after the loop, need no reordering of the (.., 4H) arrays.  The
# working arrays of one step are the (K, B, ·) views A[:, s], Hs[:, s], ...
# ---------------------------------------------------------------------------------------------


def _gate_constants(H: int, dtype, lead: tuple = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def _scan_forward(A, M, W_hh, peep, reverse, ws=None, Hs=None):
    """Run the LSTM recursion (L1)-(L6) for K directions stacked, with the masking rule (L7).

    ``A (K, T, B, 4H)``: on entry s ⊙ (W_ih x + b) in **step** order, pre-scaled by the gate
    constants ``s`` of :func:`_gate_constants` (½ on i, f, o) so that one tanh activates all four
    gates; overwritten in place by the activated gates.  ``M (K, T, B, H)`` 0/1 mask in step order,
    or None when nothing is padded.  ``W_hh (K, 4H, H)`` and ``peep (K, 3, H)`` or None, unscaled.

    Returns the cache (step order): ``A (K, T, B, 4H)`` activated gates, ``Hs, Cs (K, T+1, B, H)``
    states (step 0 is the zero initial state), ``TC (K, T, B, H)`` tanh of the candidate cell,
    ``Ct`` the candidate cell (with peepholes or padding only), ``Y (K, T, B, H)`` outputs (zero
    on padding).  ``ws``: optional :class:`Workspace` for all of these arrays.  ``Hs``: optional
    ``(K, T+1, B, H)`` array (any row stride) the states h are written into.

    The recurrent product s ⊙ W_hh h_{t-1} is two batched matmuls per step, one per column half
    [i f | g o]: OpenBLAS runs products of M·N·K <= 10⁶ with its small-matrix kernel, and
    (16, 128) @ (128, 256) twice is ~1.4x faster than (16, 128) @ (128, 512) once (no packing).
    """
    K, T, B, G4 = A.shape
    H = G4 // 4
    H2 = 2 * H
    dt = A.dtype
    S, C, _ = _gate_constants(H, dt, (K, B))                 # (K, B, 4H)
    # recurrent weights, scaled and transposed, per column half: Wr[j, k] = (s ⊙ W_hh[k])ᵀ[:, half j]
    Wr = _buf(ws, "Wr", (2, K, H, H2), dt)
    Wt = W_hh.transpose(0, 2, 1)                              # (K, H, 4H) view
    for j in range(2):
        np.multiply(Wt[:, :, j * H2:(j + 1) * H2], S[0, 0, j * H2:(j + 1) * H2], out=Wr[j])
    if Hs is None:
        Hs = _buf(ws, "Hs", (K, T + 1, B, H), dt)
    Cs = _buf(ws, "Cs", (K, T + 1, B, H), dt)
    Hs[:, 0] = 0.0                                      # zero initial state h_0 = c_0 = 0
    Cs[:, 0] = 0.0
    TC = _buf(ws, "TC", (K, T, B, H), dt)
    Y = _buf(ws, "Ys", (K, T, B, H), dt) if M is not None else None
    Ct = _buf(ws, "Ct", (K, T, B, H), dt) if (peep is not None or M is not None) else None
    rec = _buf(ws, "rec", (K, B, G4), dt)
    tmp = _buf(ws, "tmp", (K, B, H), dt)
    if peep is not None:   # ½ w (the pre-scale), broadcast once to (K, B, H)
        w_ci, w_cf, w_co = (np.broadcast_to(0.5 * peep[:, j, None, :], (K, B, H)).copy() for j in range(3))
        S3, C3 = S[..., :3 * H], C[..., :3 * H]
    full = None if M is None else M.all(axis=(0, 2, 3))
    # one BLAS thread for the loop: its products are tiny (16 x 128 x 256), and with 2 threads
    # OpenBLAS's hand-off to its worker made them ~30 % slower (a blas_threads block costs ~3-20 µs)
    with blas_threads(1):
        _forward_steps(A, Hs, Cs, TC, Ct, Y, M, full, Wr, rec, tmp, S, C,
                       None if peep is None else (w_ci, w_cf, w_co, S3, C3))
    if Y is None:
        Y = Hs[:, 1:]
    return {"A": A, "Hs": Hs, "Cs": Cs, "TC": TC, "Ct": Ct, "Y": Y, "M": M, "full": full,
            "W_hh": W_hh, "peep": peep, "reverse": reverse}


def _forward_steps(A, Hs, Cs, TC, Ct, Y, M, full, Wr, rec, tmp, S, C, peep):
    """The time loop of :func:`_scan_forward` (arguments: its arrays; ``peep`` is None or the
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
            tanh(a, a)                                  # (L1)-(L4): i, f, o = σ(z) = ½ tanh(½ z) + ½,
            mul(a, S, a)                                #            g = tanh(z)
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
        mul(f, c_prev, ct)                              # (L5) c̃_t = f ⊙ c_{t-1}
        mul(i, g, tmp)
        add(ct, tmp, ct)                                #            + i ⊙ g
        if peep is not None:
            mul(w_co, ct, tmp)                          # (L4) peephole: z_o += w_co ⊙ c̃_t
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


def _scan_backward(dYs, sc, ws=None, overwrite=False):
    """Back-propagation through time for :func:`_scan_forward`, equations (B1)-(B9).

    ``dYs (K, T, B, H)`` errors arriving at the outputs, in step order.  Returns
    ``dZ (K, T, B, 4H)`` (errors at the gate pre-activations, step order) and the peephole
    gradients ``dpeep (K, 3, H)`` or None; the weight gradients are GEMMs in
    :func:`_multi_backward`.  Nothing of the forward pass is recomputed: the gates, tanh(c̃) and
    the states come from the cache.  ``ws``: optional :class:`Workspace` for the temporaries.
    ``overwrite=True`` writes dZ over the cached gates ``A`` (the cache is then used up): the
    step's block is then written where it was just read, instead of into a second 20 MB array
    (FBB-128, 16 x 150) that every step would first have to fetch from memory.
    The recurrent product (B9) is split in two halves of the 4H gate rows, as in the forward.
    """
    A, Cs, TC, Ct, M, full = sc["A"], sc["Cs"], sc["TC"], sc["Ct"], sc["M"], sc["full"]
    W_hh, peep = sc["W_hh"], sc["peep"]
    K, T, B, G4 = A.shape
    H = G4 // 4
    H2 = 2 * H
    dt = A.dtype
    Q = _gate_constants(H, dt, (K, B))[2]                       # (K, B, 4H)
    dZ = A if overwrite else _buf(ws, "dZ", A.shape, dt)
    dh = _buf(ws, "dh", (K, B, H), dt)      # δh_t: dE/dh_t carried from step t+1 (through W_hh)
    dc = _buf(ws, "dc", (K, B, H), dt)      # δc_t: dE/dc_t carried from step t+1
    dh[...] = 0.0
    dc[...] = 0.0
    dht = _buf(ws, "dht", (K, B, H), dt)    # δh̃_t
    dct = _buf(ws, "dct", (K, B, H), dt)    # δc̃_t
    dact = _buf(ws, "dact", (K, B, G4), dt)
    dq = _buf(ws, "dq", (K, B, G4), dt)
    tmp = _buf(ws, "tmp", (K, B, H), dt)
    w_ci = w_cf = w_co = None
    if peep is not None:
        w_ci, w_cf, w_co = (np.broadcast_to(peep[:, j, None, :], (K, B, H)).copy() for j in range(3))
    with blas_threads(1):                   # as in _scan_forward
        _backward_steps(dYs, A, Cs, TC, M, full, W_hh, Q, dZ, dh, dc, dht, dct, dact, dq, tmp,
                        None if peep is None else (w_ci, w_cf, w_co))
    dpeep = None
    if peep is not None:
        dpeep = np.empty((K, 3, H), dtype=dt)
        dpeep[:, 0] = np.einsum("ktbh,ktbh->kh", dZ[..., :H], Cs[:, :T])      # Σ δz_i ⊙ c_{t-1}
        dpeep[:, 1] = np.einsum("ktbh,ktbh->kh", dZ[..., H:H2], Cs[:, :T])    # Σ δz_f ⊙ c_{t-1}
        dpeep[:, 2] = np.einsum("ktbh,ktbh->kh", dZ[..., 3 * H:], Ct)         # Σ δz_o ⊙ c̃_t
    return dZ, dpeep


def _backward_steps(dYs, A, Cs, TC, M, full, W_hh, Q, dZ, dh, dc, dht, dct, dact, dq, tmp, peep):
    """The time loop of :func:`_scan_backward` (arguments: its arrays; ``peep`` is None or the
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


def _multi_forward(X, mask, W_ih, W_hh, bias, peep, reverse, ws=None):
    """Shared body of :func:`lstm_forward` and :func:`blstm_forward` for K = len(reverse) directions.

    ``X (T, B, D)``, ``W_ih (K*4H, D)``, ``W_hh (K, 4H, H)``, ``bias (K*4H,)``, ``peep (K, 3, H)`` or
    None -> ``Y (T, B, K*H)`` (directions concatenated) and the cache.  With a :class:`Workspace`
    ``ws``, Y and the cache live in it (valid until the next call with the same ``ws``).
    """
    if X.ndim != 3:
        raise NetworkError(f"LSTM input must be time-major (T, B, D); got shape {X.shape}")
    T, B, D = X.shape
    K = len(reverse)
    G4 = W_hh.shape[1]
    H = G4 // 4
    if W_ih.shape != (K * G4, D):
        raise NetworkError(f"LSTM expects {W_ih.shape[1]} input features, got {D}")
    m = _mask_array(mask, T, B, X.dtype)
    # The GEMM operands of direction k side by side, in step order: XH[k, s] = [x | 1 | h_{t-1}]
    # (B, D+1+H): x of step s (X, or X[::-1] for a reverse direction), a column of ones for the
    # bias, and the state before step s (the scan writes h there; row T holds the last state).
    # The input GEMM reads [x | 1] and the weight-gradient GEMM all of it, so x is copied once,
    # and the bias is added by the GEMM and its gradient comes out of one.
    E = D + 1 + H
    XH = _buf(ws, "XH", (K, T + 1, B, E), X.dtype)
    for k, rev in enumerate(reverse):
        np.copyto(XH[k, :T, :, :D], X[::-1] if rev else X)
    XH[:, :, :, D] = 1.0
    XH[:, T, :, :D] = 0.0
    s_ = _gate_constants(H, X.dtype)[0]                         # (4H,) gate pre-scale (see _scan_forward)
    Wsb = _buf(ws, "Wsb", (K, G4, D + 1), X.dtype)              # [s ⊙ W_ih | s ⊙ b]
    np.multiply(W_ih.reshape(K, G4, D), s_[:, None], out=Wsb[:, :, :D])
    np.multiply(bias.reshape(K, G4), s_, out=Wsb[:, :, D])
    A = _buf(ws, "A", (K, T, B, G4), X.dtype)
    for k in range(K):                          # one GEMM per direction: s ⊙ (W_ih x_t + b), all steps
        np.matmul(XH[k, :T, :, :D + 1].reshape(T * B, D + 1), Wsb[k].T, out=A[k].reshape(T * B, G4))
    M = None
    if not m.all():
        M = _buf(ws, "M", (K, T, B, H), X.dtype)
        for k, rev in enumerate(reverse):
            M[k] = (m[::-1] if rev else m)[:, :, None]
    sc = _scan_forward(A, M, W_hh, peep, reverse, ws, Hs=XH[..., D + 1:])
    Y = _buf(ws, "Y", (T, B, K, H), X.dtype)
    for k, rev in enumerate(reverse):
        np.copyto(Y[:, :, k], sc["Y"][k, ::-1] if rev else sc["Y"][k])
    cache = {"X": X, "XH": XH, "scan": sc, "W_ih": W_ih}
    return Y.reshape(T, B, K * H), cache


def _multi_backward(dY, cache, need_dX: bool = True, ws=None, out=None, overwrite: bool = False):
    """Shared body of :func:`lstm_backward` / :func:`blstm_backward`: returns ``dX (T, B, D)`` (None
    if not ``need_dX``), ``dW_ih (K*4H, D)``, ``dW_hh (K, 4H, H)``, ``dbias (K*4H,)``, ``dpeep``.

    ``ws``: optional :class:`Workspace` for the temporaries and dX.  ``out``: optional dict with
    arrays ``weight_ih (K*4H, D)``, ``weight_hh (K, 4H, H)``, ``bias (K*4H,)`` the weight gradients
    are written into (the layer's gradient views: no copy).  ``overwrite=True`` lets the
    backward pass write over the cache (see :func:`_scan_backward`): it cannot be used again."""
    X, XH, sc, W_ih = cache["X"], cache["XH"], cache["scan"], cache["W_ih"]
    reverse = sc["reverse"]
    T, B, D = X.shape
    K, _, _, G4 = sc["A"].shape
    H = G4 // 4
    if dY.shape != (T, B, K * H):
        raise NetworkError(f"LSTM output gradient has shape {dY.shape}; expected {(T, B, K * H)}")
    dY4 = dY.reshape(T, B, K, H)
    dt = sc["A"].dtype
    dYs = _buf(ws, "dYs", (K, T, B, H), dt)                     # to step order
    for k, rev in enumerate(reverse):
        np.copyto(dYs[k], dY4[::-1, :, k] if rev else dY4[:, :, k])
    dZ, dpeep = _scan_backward(dYs, sc, ws, overwrite)
    # weight gradients as ONE GEMM per direction after the loop, in step order (a sum over steps
    # is a sum over times): Σ_t δz_t [x_t | 1 | h_{t-1}]ᵀ = [dW_ih | db | dW_hh] (4H, D+1+H), with
    # the operands side by side in XH (see _multi_forward)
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
    G = _buf(ws, "dWx", (G4, E), dt)
    for k in range(K):
        np.matmul(dZ[k].reshape(T * B, G4).T, XH[k, :T].reshape(T * B, E), out=G)
        np.copyto(dW_ih[k * G4:(k + 1) * G4], G[:, :D])           # Σ_t δz_t x_tᵀ
        np.copyto(dbias[k * G4:(k + 1) * G4], G[:, D])             # Σ_t δz_t
        np.copyto(dW_hh[k], G[:, D + 1:])                          # Σ_t δz_t h_{t-1}ᵀ
    dX = None
    if need_dX:                                 # δx_t = Σ_k W_ih[k]ᵀ δz_t[k], back in time order
        dX = _buf(ws, "dX", (T, B, D), dt)
        first = True
        for k, rev in enumerate(reverse):
            Wk = W_ih[k * G4:(k + 1) * G4]
            if first and not rev:
                np.matmul(dZ[k].reshape(T * B, G4), Wk, out=dX.reshape(T * B, D))
            else:
                P = np.matmul(dZ[k].reshape(T * B, G4), Wk, out=_buf(ws, "dXk", (T * B, D), dt)).reshape(T, B, D)
                P = P[::-1] if rev else P
                if first:
                    np.copyto(dX, P)
                else:
                    dX += P
            first = False
    return dX, dW_ih, dW_hh, dbias, dpeep


# ---------------------------------------------------------------------------------------------
# Inference (synthesis): the same recursion (L1)-(L7) with no cache and the fewest numpy calls
# per step.  Used by Network.predict; tests compare it with _multi_forward (the reference).
#
# Layout: step-major and gate-major, G[s] = (5, K, B, H) = [i, f, o, g, c_prev]: the gates are
# reordered from torch's i, f, g, o to i, f, o, g so that the three sigmoid gates are one
# contiguous block, and the previous cell state sits right after g, so that
# [i, f] ⊙ [g, c_{t-1}] is ONE multiply and c̃_t = i ⊙ g + f ⊙ c_{t-1} one add of its halves.
# ---------------------------------------------------------------------------------------------

_IFOG = (0, 1, 3, 2)   # torch gate blocks i, f, g, o -> i, f, o, g


def _infer_weights(W_ih, W_hh, bias, K: int, H: int) -> dict:
    """Weights of the synthesis kernel: gates reordered to i, f, o, g, the sigmoid gates pre-scaled
    by ½ (σ(z) = ½ tanh(½ z) + ½), and W_hh laid out for the recurrent product of
    :func:`_scan_infer`.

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


def _scan_infer(G, Wg, M, full, ws=None):
    """The LSTM recursion (L1)-(L7) for K stacked directions, outputs only (no cache).

    ``G (T+1, 5, K, B, H)``: on entry ``G[s, :4]`` = s ⊙ (W_ih x + b) of step s, gates in the
    i, f, o, g order of :func:`_infer_weights`; overwritten by the activated gates (``G[s, 4]``,
    the c slot, and the last row are work space).  ``Wg (4, K, H, H)``: the recurrent weights
    laid out by :func:`_infer_weights`.
    ``M (T, K, B, 1)`` 0/1 mask in step order or None, ``full (T,)`` True where step s is
    unpadded for all sequences.  Returns ``Ys (T+1, K, B, H)``: ``Ys[0] = 0`` and ``Ys[s+1]`` the
    state h after step s (frozen on padding, not zeroed), in ``ws`` (a :class:`Workspace`) if given.

    Per unpadded step: one batched matmul, one add and seven element-wise calls, all on contiguous
    blocks, with positional ``out`` arguments, a pre-built constant array, and the per-step views
    made by iterating over stacked views instead of by indexing (at these sizes numpy's per-call
    overhead, not arithmetic, is the cost).  The matmul is 4·K products ``(B, H) @ (H, H)``; for
    B > 1 h_{t-1} is first copied once per gate, because with a broadcast (stride-0) operand
    numpy's matmul skips BLAS (~1.5x slower at B = 16), while for B = 1 the broadcast form is
    as fast as any measured: K vector-matrix products ``(H,) @ (H, 4H)`` (one gemv per direction,
    added through a strided view), in a branch-free loop of their own, were 0–6 % faster, within
    the noise of this machine, so the one loop serves every case.
    """
    T1, _, K, B, H = G.shape
    T = T1 - 1
    dt = G.dtype
    Ys = _buf(ws, "inf_Ys", (T + 1, K, B, H), dt)
    Ys[0] = 0.0                                        # h_0 = 0
    G[0, 4] = 0.0                                      # c_0 = 0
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
        tanh(a, a)                                     # (L1)-(L4): g = tanh(z), and for i, f, o
        mul(sg, half, sg)                              #   σ(z) = ½ tanh(½ z) + ½
        add(sg, half, sg)
        mul(if_, gc, prod)                             # [i ⊙ g, f ⊙ c_{t-1}]
        add(p0, p1, c)                                 # (L5) c̃_t = i ⊙ g + f ⊙ c_{t-1}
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


def _multi_infer(X, mask, W_ih, W_hh, bias, peep, reverse, prepared: dict | None = None,
                 ws: Workspace | None = None):
    """Forward pass of :func:`_multi_forward` for synthesis: same arguments, returns only
    ``Y (T, B, K*H)`` (zero on padded frames) and keeps no cache.  Falls back to the reference
    :func:`_multi_forward` for peephole LSTMs.  ``prepared``: optional dict holding (or, when
    empty, receiving) the :func:`_infer_weights` result for these very weights (the caller keeps
    it while the weights do not change).  ``ws``: optional :class:`Workspace`
    for the temporaries (the returned Y is always a fresh array)."""
    if peep is not None:
        return _multi_forward(X, mask, W_ih, W_hh, bias, peep, reverse)[0]
    if X.ndim != 3:
        raise NetworkError(f"LSTM input must be time-major (T, B, D); got shape {X.shape}")
    T, B, D = X.shape
    K, G4 = len(reverse), W_hh.shape[1]
    H = G4 // 4
    if W_ih.shape != (K * G4, D):
        raise NetworkError(f"LSTM expects {W_ih.shape[1]} input features, got {D}")
    m = _mask_array(mask, T, B, X.dtype)
    prepared = {} if prepared is None else prepared
    if not prepared:
        prepared.update(_infer_weights(W_ih, W_hh, bias, K, H))
    Wx, b, Wg = prepared["Wx"], prepared["b"], prepared["Wg"]
    Z = np.matmul(X.reshape(T * B, D), Wx.T,          # ONE GEMM for all t, gates, directions
                  out=_buf(ws, "inf_Z", (T * B, K * G4), X.dtype)).reshape(T, B, K, G4)
    G = _buf(ws, "inf_G", (T + 1, 5, K, B, H), X.dtype)
    M = full = None
    if not m.all():
        M = np.empty((T, K, B, 1), dtype=X.dtype)
        ft = m.all(axis=1)                             # (T,) time order
        full = np.logical_and.reduce([ft[::-1] if rev else ft for rev in reverse])
    for k, rev in enumerate(reverse):                  # step order, + bias
        Zk = (Z[::-1, :, k] if rev else Z[:, :, k]).reshape(T, B, 4, H).transpose(0, 2, 1, 3)
        np.add(Zk, b[k].reshape(4, 1, H), out=G[:T, :4, k])
        if M is not None:
            M[:, k, :, 0] = m[::-1] if rev else m
    Ys = _scan_infer(G, Wg, M, full, ws)
    Y = np.empty((T, B, K, H), dtype=X.dtype)
    for k, rev in enumerate(reverse):
        np.copyto(Y[:, :, k], Ys[:0:-1, k] if rev else Ys[1:, k])
    if M is not None:
        Y *= m[:, :, None, None]                       # zero output on padded frames
    return Y.reshape(T, B, K * H)


def _peep_stack(params: dict, H: int, dtype, suffix: str = "") -> np.ndarray | None:
    names = ["weight_ci" + suffix, "weight_cf" + suffix, "weight_co" + suffix]
    present = [n in params for n in names]
    if not any(present):
        return None
    if not all(present):
        raise NetworkError(f"peepholes need all of {names}; got {[n for n, p in zip(names, present) if p]}")
    return np.stack([np.asarray(params[n], dtype=dtype) for n in names])


def lstm_forward(X: np.ndarray, mask, params: dict, reverse: bool = False) -> tuple[np.ndarray, dict]:
    """One LSTM direction over a padded batch, equations (L1)-(L7).

    ``X (T, B, D)``; ``mask (T, B)`` (or None for no padding); ``params`` with ``weight_ih (4H, D)``,
    ``weight_hh (4H, H)``, ``bias (4H,)`` and optional peepholes ``weight_ci, weight_cf, weight_co (H,)``;
    ``reverse=True`` runs t = T-1 ... 0 (the backward half of a BLSTM).
    Returns ``H (T, B, H)`` (zero on padded frames) and the cache for :func:`lstm_backward`.
    """
    W_ih, W_hh, b = params["weight_ih"], params["weight_hh"], params["bias"]
    H = W_hh.shape[1]
    peep = _peep_stack(params, H, W_hh.dtype)
    Y, cache = _multi_forward(X, mask, W_ih, W_hh[None], b, None if peep is None else peep[None], (bool(reverse),))
    return Y, cache


def lstm_backward(dH: np.ndarray, cache: dict) -> tuple[np.ndarray, dict]:
    """BPTT through :func:`lstm_forward`, equations (B1)-(B9).

    ``dH (T, B, H)`` -> ``dX (T, B, D)`` and grads with the keys of ``params``.
    """
    dX, dW_ih, dW_hh, db, dpeep = _multi_backward(dH, cache)
    grads = {"weight_ih": dW_ih, "weight_hh": dW_hh[0], "bias": db}
    if dpeep is not None:
        grads.update(weight_ci=dpeep[0, 0], weight_cf=dpeep[0, 1], weight_co=dpeep[0, 2])
    return dX, grads


def blstm_forward(X: np.ndarray, mask, params: dict) -> tuple[np.ndarray, dict]:
    """Bidirectional LSTM: forward and reverse direction stepped together (fused).

    ``params`` in stacked form: ``weight_ih (2, 4H, D)``, ``weight_hh (2, 4H, H)``, ``bias (2, 4H)``,
    optional ``peephole (2, 3, H)``; index 0 is the forward, 1 the reverse direction.  The input
    projections of both directions are one GEMM; each time step is one batched matmul over the
    stacked (2, B, H) state.  Returns ``Y (T, B, 2H) = concat(h_fwd, h_bwd)`` and the cache.
    """
    W_ih, W_hh, b = params["weight_ih"], params["weight_hh"], params["bias"]
    K, G4, D = W_ih.shape
    return _multi_forward(X, mask, W_ih.reshape(K * G4, D), W_hh, b.reshape(K * G4), params.get("peephole"),
                          (False, True))


def blstm_backward(dY: np.ndarray, cache: dict) -> tuple[np.ndarray, dict]:
    """BPTT through :func:`blstm_forward`: ``dY (T, B, 2H)`` -> ``dX (T, B, D)`` and stacked grads
    ``weight_ih (2, 4H, D)``, ``weight_hh (2, 4H, H)``, ``bias (2, 4H)`` (and ``peephole (2, 3, H)``)."""
    dX, dW_ih, dW_hh, db, dpeep = _multi_backward(dY, cache)
    K, G4 = dW_hh.shape[:2]
    grads = {"weight_ih": dW_ih.reshape(K, G4, -1), "weight_hh": dW_hh, "bias": db.reshape(K, G4)}
    if dpeep is not None:
        grads["peephole"] = dpeep
    return dX, grads
