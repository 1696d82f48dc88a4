"""The public functional API of the network: activations, padding, dense layers, (B)LSTM with BPTT.

Functions of arrays only (no I/O, no global state).  The layer objects in
:mod:`talkinghead.nn.layers` call the documented entry points here;
:mod:`talkinghead.nn.network` stacks the layers.  What they compute is
:mod:`talkinghead.nn.reference`, the readable LSTM of Section 2 of Fan et al. (ICASSP 2015) in the
formulation of Graves (2012, Ch. 4) with torch's gate order i, f, g, o, one equation a line,
labelled (L1)-(L7), (B1)-(B9), (G1)-(G5) as in ``docs/nn.md``; the tests hold every function here
to it at 1e-12 in float64.  The fast code lives in private modules beside this one:
``_lstm_train`` (the training kernel: forward with cache, BPTT), ``_lstm_infer`` (the synthesis
kernel, no cache) and ``_workspace`` (scratch arrays reused between calls); docs/nn.md, "The
optimised layout", describes them.

Conventions
-----------
* Sequences are **time-major**: ``X`` is ``(T, B, D)``, the mask ``(T, B)`` is 1 on real frames
  and 0 on padding; public list APIs take lists of ``(T_k, D)`` arrays (:func:`check_sequences`).
* **Masking rule (L7).**  A padded step *freezes* the recurrent state (h, c are carried over
  unchanged), outputs zeros and carries no error.  The reverse direction runs t = T-1 ... 0 over
  the padded batch, so its recursion starts at each sequence's own last frame, and a padded
  batch gives exactly the outputs and gradients of each sequence run alone.
* **Parameter names** are the layers' own (torch's): ``weight_ih_l0 (4H, D)``,
  ``weight_hh_l0 (4H, H)``, ``bias_l0 (4H,)``, optional peepholes ``weight_ci_l0, weight_cf_l0,
  weight_co_l0 (H,)``, and the same ending in ``_reverse`` for a reverse direction; a dense layer
  has ``weight (H, D)``, ``bias (H,)``.  Gradients come back under the same names.
* The ``stacked_lstm_*`` entry points take K directions as stacked arrays (the free views a
  layer keeps over its slice of the flat parameter vector), optional work spaces and output
  arrays: ``W_ih (K*4H, D)``, ``W_hh (K, 4H, H)``, ``bias (K*4H,)``, ``peep (K, 3, H)`` (rows
  ci, cf, co) or None, and ``reverse``, one bool per direction.
"""

from __future__ import annotations

import numpy as np

from talkinghead.errors import NetworkError
from talkinghead.nn import _lstm_chunked, _lstm_infer, _lstm_train
from talkinghead.nn._workspace import Workspace, scratch
from talkinghead.nn.reference import sigmoid

__all__ = [
    "Workspace",
    "ACTIVATIONS",
    "sigmoid",
    "tanh",
    "relu",
    "identity",
    "activation_grad",
    "check_activation",
    "check_sequences",
    "check_mask",
    "pad_batch",
    "unpad",
    "dense_forward",
    "dense_backward",
    "lstm_forward",
    "lstm_backward",
    "blstm_forward",
    "blstm_backward",
    "stacked_lstm_forward",
    "stacked_lstm_backward",
    "stacked_lstm_infer",
    "check_chunking",
    "chunk_segments",
    "chunk_segments_adjoint",
    "unchunk",
    "unchunk_adjoint",
    "lc_lstm_forward",
    "lc_lstm_backward",
    "lc_blstm_forward",
    "lc_blstm_backward",
    "lc_lstm_infer_segment",
]


# ---------------------------------------------------------------------------------------------
# Activations.  Each forward takes an ``out`` array; each derivative is written in terms of the
# activation's *output* y (which the forward pass caches), so backward never recomputes f(a).
# ``sigmoid`` is :func:`talkinghead.nn.reference.sigmoid`.
# ---------------------------------------------------------------------------------------------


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
        check_activation(name)
    out *= dy
    return out


def check_activation(name) -> str:
    """``name`` if it is a known activation (a key of :data:`ACTIVATIONS`), else a NetworkError."""
    if name not in ACTIVATIONS:
        raise NetworkError(f"unknown activation {name!r}; known: {sorted(ACTIVATIONS)}")
    return name


# ---------------------------------------------------------------------------------------------
# Validation and padding
# ---------------------------------------------------------------------------------------------


def check_sequences(seqs, n_features: int | None = None, what: str = "input",
                    finite: bool = False) -> list[np.ndarray]:
    """The one validator of a list of sequences ``(T_k, D)``: returns them as arrays.

    Raises a NetworkError naming the sequence (by index) when the list is empty, a sequence is
    not 2-D or has no frames, its width differs from ``n_features`` (default: that of sequence 0),
    or (``finite=True``) it holds NaN or Inf.  ``what`` names the list in the messages.
    """
    if isinstance(seqs, np.ndarray) and seqs.ndim == 2:
        raise NetworkError(f"{what} must be a list of (T, D) sequences, got one array of shape {seqs.shape}")
    arrs = [np.asarray(s) for s in seqs]
    if not arrs:
        raise NetworkError(f"no {what} sequences given")
    for k, a in enumerate(arrs):
        d = (arrs[0].shape[-1] if arrs[0].ndim == 2 else "D") if n_features is None else int(n_features)
        if a.ndim != 2 or a.shape[1] != d:
            raise NetworkError(f"{what} sequence {k} has shape {a.shape}; expected (T, {d})")
        if a.shape[0] == 0:
            raise NetworkError(f"{what} sequence {k} is empty (0 frames)")
        if finite and not np.all(np.isfinite(a)):
            raise NetworkError(f"{what} sequence {k} contains NaN or Inf")
    return arrs


def check_mask(mask, T: int, B: int, dtype) -> np.ndarray:
    """Validate a ``(T, B)`` mask (bool or 0/1; None: every frame real) and return it as 0/1
    floats of ``dtype``, shape (T, B)."""
    if mask is None:
        return np.ones((T, B), dtype=dtype)
    m = np.asarray(mask)
    if m.shape != (T, B):
        raise NetworkError(f"mask has shape {m.shape}; expected (T, B) = {(T, B)}")
    if m.dtype != bool and not np.all((m == 0) | (m == 1)):
        raise NetworkError("mask must be boolean or 0/1")
    return m.astype(dtype)


def pad_batch(seqs, dtype=None, ws: Workspace | None = None, name: str = "X") -> tuple[np.ndarray, np.ndarray]:
    """Stack a list of B sequences ``(T_k, D)`` into a zero-padded time-major batch.

    Returns ``X (T, B, D)`` with T = max T_k and ``mask (T, B)`` bool, True on real frames.
    ``dtype`` defaults to the result type of the inputs.  With a :class:`Workspace` ``ws`` both
    arrays live in it under ``name`` (valid until the next call with that name).
    """
    arrs = check_sequences(seqs)
    dtype = np.result_type(*arrs) if dtype is None else np.dtype(dtype)
    T = max(a.shape[0] for a in arrs)
    X = scratch(ws, "pad_" + name, (T, len(arrs), arrs[0].shape[1]), dtype)
    mask = scratch(ws, "pad_mask_" + name, (T, len(arrs)), bool)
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
    check_activation(activation)
    W, b = params["weight"], params["bias"]
    if X.shape[-1] != W.shape[1]:
        raise NetworkError(f"dense layer expects {W.shape[1]} input features, got {X.shape[-1]}")
    X2 = X.reshape(-1, X.shape[-1])
    A = np.matmul(X2, W.T, out=scratch(ws, "dense_Y", (X2.shape[0], W.shape[0]), np.result_type(X, W)))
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
        dX = np.matmul(dA, W, out=scratch(ws, "dense_dX", (dA.shape[0], W.shape[1]), dA.dtype)).reshape(X.shape)
    return dX, out


# ---------------------------------------------------------------------------------------------
# LSTM and BLSTM: the entry points of the kernels
# ---------------------------------------------------------------------------------------------


def _check_lstm_input(X, W_ih, K: int, G4: int) -> None:
    if X.ndim != 3:
        raise NetworkError(f"LSTM input must be time-major (T, B, D); got shape {X.shape}")
    if W_ih.shape != (K * G4, X.shape[2]):
        raise NetworkError(f"LSTM expects {W_ih.shape[1]} input features, got {X.shape[2]}")


def _kernel_mask(mask, X) -> np.ndarray | None:
    """The validated 0/1 mask the kernels take, or None when every frame is real."""
    m = check_mask(mask, X.shape[0], X.shape[1], X.dtype)
    return None if m.all() else m


def stacked_lstm_forward(X, mask, W_ih, W_hh, bias, peep=None, reverse=(False,),
                         ws: Workspace | None = None) -> tuple[np.ndarray, dict]:
    """K = len(reverse) LSTM directions over one padded batch, stepped together (L1)-(L7), with
    the cache for :func:`stacked_lstm_backward` (the training kernel).

    ``X (T, B, D)``, ``mask (T, B)`` or None; weights as in the module docstring.  Returns
    ``Y (T, B, K*H)`` = concat of the directions (zero on padding).  With a :class:`Workspace`
    ``ws``, Y and the cache live in it (valid until the next call with the same ``ws``).
    """
    _check_lstm_input(X, W_ih, len(reverse), W_hh.shape[1])
    return _lstm_train.forward(X, _kernel_mask(mask, X), W_ih, W_hh, bias, peep, tuple(reverse), ws)


def stacked_lstm_backward(dY, cache: dict, out: dict | None = None, need_dX: bool = True,
                          ws: Workspace | None = None, consume: bool = False):
    """BPTT (B1)-(B9), (G1)-(G5) through :func:`stacked_lstm_forward`: ``dY (T, B, K*H)`` ->
    ``(dX (T, B, D) or None, dW_ih (K*4H, D), dW_hh (K, 4H, H), dbias (K*4H,), dpeep (K, 3, H) or
    None)``.

    ``out``: optional dict of arrays ``weight_ih``, ``weight_hh``, ``bias`` of those shapes the
    weight gradients are written into (a layer's gradient views: no copy).  ``need_dX=False``
    skips δx (the first layer of a network).  ``consume=True`` writes BPTT's errors over the
    cache (faster; the cache cannot be used again)."""
    T, B, _ = cache["X"].shape
    KH = cache["scan"]["TC"].shape[0] * cache["scan"]["TC"].shape[-1]
    if dY.shape != (T, B, KH):
        raise NetworkError(f"LSTM output gradient has shape {dY.shape}; expected {(T, B, KH)}")
    return _lstm_train.backward(dY, cache, need_dX, ws=ws, out=out, overwrite=consume)


def stacked_lstm_infer(X, mask, W_ih, W_hh, bias, peep=None, reverse=(False,),
                       prepared: dict | None = None, ws: Workspace | None = None) -> np.ndarray:
    """The outputs of :func:`stacked_lstm_forward`, for synthesis: no cache, the fewest numpy calls
    per step (the synthesis kernel).  Returns a fresh ``Y (T, B, K*H)``.  ``prepared``: a dict the
    caller keeps while the weights do not change (empty on the first call; the kernel's re-laid-out
    weights are stored in it)."""
    _check_lstm_input(X, W_ih, len(reverse), W_hh.shape[1])
    return _lstm_infer.infer(X, _kernel_mask(mask, X), W_ih, W_hh, bias, peep, tuple(reverse), prepared, ws)


def _direction_names(reverse: bool) -> tuple[list[str], list[str]]:
    s = "_l0_reverse" if reverse else "_l0"
    return [f"weight_ih{s}", f"weight_hh{s}", f"bias{s}"], [f"weight_c{g}{s}" for g in "ifo"]


def _stack(params: dict, reverse: tuple[bool, ...]):
    """The stacked arrays of :func:`stacked_lstm_forward` from the named tensors of K directions."""
    try:
        W_ih, W_hh, b = ([np.asarray(params[_direction_names(r)[0][j]]) for r in reverse] for j in range(3))
    except KeyError as e:
        raise NetworkError(f"LSTM parameters lack {e.args[0]!r}; got {sorted(params)}") from None
    peep = []
    for r in reverse:
        names = _direction_names(r)[1]
        present = [n for n in names if n in params]
        if present and len(present) != 3:
            raise NetworkError(f"peepholes need all of {names}; got {present}")
        peep.append([np.asarray(params[n]) for n in present])
    if any(len(p) != len(peep[0]) for p in peep):
        raise NetworkError("peepholes must be given for every direction or none")
    return (np.concatenate(W_ih), np.stack(W_hh), np.concatenate(b),
            np.stack([np.stack(p) for p in peep]) if peep[0] else None)


def _named_grads(dW_ih, dW_hh, db, dpeep, reverse: tuple[bool, ...]) -> dict:
    G4 = dW_hh.shape[1]
    grads = {}
    for k, r in enumerate(reverse):
        (n_ih, n_hh, n_b), n_peep = _direction_names(r)
        grads[n_ih], grads[n_hh], grads[n_b] = dW_ih[k * G4:(k + 1) * G4], dW_hh[k], db[k * G4:(k + 1) * G4]
        if dpeep is not None:
            grads.update(zip(n_peep, dpeep[k]))
    return grads


def lstm_forward(X: np.ndarray, mask, params: dict, reverse: bool = False) -> tuple[np.ndarray, dict]:
    """One LSTM direction over a padded batch, equations (L1)-(L7) (:func:`reference.lstm_forward`).

    ``X (T, B, D)``; ``mask (T, B)`` (or None for no padding); ``params`` with the layer's names
    (``weight_ih_l0``, ``weight_hh_l0``, ``bias_l0``, optional peepholes, ending in ``_reverse``
    when ``reverse``); ``reverse=True`` runs t = T-1 ... 0 (the backward half of a BLSTM).
    Returns ``H (T, B, H)`` (zero on padded frames) and the cache for :func:`lstm_backward`.
    """
    rev = (bool(reverse),)
    Y, cache = stacked_lstm_forward(X, mask, *_stack(params, rev), reverse=rev)
    return Y, cache


def lstm_backward(dH: np.ndarray, cache: dict) -> tuple[np.ndarray, dict]:
    """BPTT through :func:`lstm_forward`, equations (B1)-(B9), (G1)-(G5).

    ``dH (T, B, H)`` -> ``dX (T, B, D)`` and the gradients, under the names of the parameters.
    """
    dX, dW_ih, dW_hh, db, dpeep = stacked_lstm_backward(dH, cache)
    return dX, _named_grads(dW_ih, dW_hh, db, dpeep, cache["scan"]["reverse"])


def blstm_forward(X: np.ndarray, mask, params: dict) -> tuple[np.ndarray, dict]:
    """Bidirectional LSTM, the forward and the reverse direction stepped together
    (:func:`reference.blstm_forward`).  ``params``: the BLSTM layer's tensors (``weight_ih_l0``
    ... and ``weight_ih_l0_reverse`` ...).  Returns ``Y (T, B, 2H) = concat(h_fwd, h_bwd)`` and
    the cache."""
    rev = (False, True)
    return stacked_lstm_forward(X, mask, *_stack(params, rev), reverse=rev)


def blstm_backward(dY: np.ndarray, cache: dict) -> tuple[np.ndarray, dict]:
    """BPTT through :func:`blstm_forward`: ``dY (T, B, 2H)`` -> ``dX (T, B, D)`` and the gradients
    of both directions' tensors, under their names."""
    dX, dW_ih, dW_hh, db, dpeep = stacked_lstm_backward(dY, cache)
    return dX, _named_grads(dW_ih, dW_hh, db, dpeep, (False, True))


# ---------------------------------------------------------------------------------------------
# The latency-controlled (chunked) BLSTM, Zhang et al. (2016): segments and the layer
# (reference: talkinghead.nn.reference.chunk_segments ... lc_blstm_backward)
# ---------------------------------------------------------------------------------------------


def check_chunking(chunk, lookahead) -> tuple[int | None, int]:
    """Validated ``(chunk, lookahead)``: chunk None (the whole utterance, lookahead must be 0) or
    an int >= 1 frames, lookahead an int >= 0 frames; anything else is a NetworkError."""
    if chunk is None:
        if lookahead not in (None, 0):
            raise NetworkError(f"lookahead={lookahead!r} needs a chunk size (chunk=None reads the whole utterance)")
        return None, 0
    if isinstance(chunk, bool) or not float(chunk).is_integer() or int(chunk) < 1:
        raise NetworkError(f"chunk must be a positive number of frames or None, got {chunk!r}")
    lookahead = 0 if lookahead is None else lookahead
    if isinstance(lookahead, bool) or not float(lookahead).is_integer() or int(lookahead) < 0:
        raise NetworkError(f"lookahead must be a number of frames >= 0, got {lookahead!r}")
    return int(chunk), int(lookahead)


def _segment_rows(T: int, N: int, L: int):
    """For each segment row j: (the time indices c*N + j that exist, their chunk indices c)."""
    C = -(-T // N)
    for j in range(N + L):
        t = np.arange(C) * N + j
        keep = t < T
        yield j, t[keep], np.flatnonzero(keep)


def chunk_segments(X: np.ndarray, mask, chunk: int, lookahead: int) -> tuple[np.ndarray, np.ndarray]:
    """``X (T, B, D)``, ``mask (T, B)`` or None -> ``S (N+L, C*B, D)``, ``smask (N+L, C*B)`` with
    C = ceil(T / N): segment c of sequence b (column c*B + b) holds frames cN ... cN+N+L-1,
    zero and masked where a frame does not exist or is padding (:func:`reference.chunk_segments`)."""
    T, B, D = X.shape
    N, L = check_chunking(chunk, lookahead)
    m = check_mask(mask, T, B, X.dtype)
    C = -(-T // N)
    S = np.zeros((N + L, C, B, D), dtype=X.dtype)
    sm = np.zeros((N + L, C, B), dtype=X.dtype)
    for j, t, c in _segment_rows(T, N, L):
        sm[j, c] = m[t]
        S[j, c] = X[t] * m[t][..., None]
    return S.reshape(N + L, C * B, D), sm.reshape(N + L, C * B)


def chunk_segments_adjoint(dS: np.ndarray, smask: np.ndarray, chunk: int, T: int, B: int) -> np.ndarray:
    """The transpose of :func:`chunk_segments` (back-propagation to the input):
    ``dS (N+L, C*B, D)`` -> ``dX (T, B, D)``, each frame's errors summed over the segments it is in
    (padding gets none)."""
    N, D = int(chunk), dS.shape[2]
    C = dS.shape[1] // B
    dS4 = (dS * smask[..., None]).reshape(dS.shape[0], C, B, D)
    dX = np.zeros((T, B, D), dtype=dS.dtype)
    for j, t, c in _segment_rows(T, N, dS.shape[0] - N):
        dX[t] += dS4[j, c]
    return dX


def unchunk(S: np.ndarray, chunk: int, T: int, B: int) -> np.ndarray:
    """The network's outputs from a segmented array, the first N frames of every segment in time
    order: ``S (N+L, C*B, D)`` -> ``(T, B, D)`` (:func:`reference.unchunk`)."""
    return _lstm_chunked.main_frames(S, int(chunk), B)[:T].copy()


def unchunk_adjoint(dY: np.ndarray, chunk: int, lookahead: int) -> np.ndarray:
    """The transpose of :func:`unchunk`: ``dY (T, B, D)`` -> ``dS (N+L, C*B, D)``, zero on the
    lookahead rows (an output there is not the network's output)."""
    T, B, D = dY.shape
    N, L = int(chunk), int(lookahead)
    C = -(-T // N)
    full = np.zeros((C * N, B, D), dtype=dY.dtype)
    full[:T] = dY
    dS = np.zeros((N + L, C * B, D), dtype=dY.dtype)
    dS[:N] = _lstm_chunked.from_main_frames(full, N, B)
    return dS


def lc_lstm_forward(S, smask, W_ih, W_hh, bias, peep=None, reverse=(False,), chunk: int = 1, n_seq: int = 1,
                    state: dict | None = None, ws: dict | None = None) -> tuple[np.ndarray, dict]:
    """K = len(reverse) latency-controlled LSTM directions over a segmented batch ``S (N+L, C*B, D)``
    (``smask (N+L, C*B)``, ``chunk`` N, ``n_seq`` B): forward directions carry their state from
    chunk to chunk, reverse directions start fresh at each segment's end (Zhang et al. 2016).
    Stacked weights as in :func:`stacked_lstm_forward`.  ``state``: optional dict direction ->
    ``(h, c)`` each ``(B, H)``, the state entering chunk 0 (streaming).  Returns
    ``Y (N+L, C*B, K*H)`` and the cache; ``cache["state"]`` holds each forward direction's state
    after the last chunk."""
    _check_lstm_input(S, W_ih, len(reverse), W_hh.shape[1])
    N = int(chunk)
    if S.shape[0] < N or S.shape[1] % int(n_seq):
        raise NetworkError(f"segmented input of shape {S.shape} does not fit chunk={N}, n_seq={n_seq}")
    return _lstm_chunked.forward(S, _kernel_mask(smask, S), W_ih, W_hh, bias, peep, tuple(reverse), N,
                                 int(n_seq), state, ws)


def lc_lstm_backward(dY, cache: dict, out: dict | None = None, need_dX: bool = True):
    """BPTT through :func:`lc_lstm_forward`: ``dY (N+L, C*B, K*H)`` -> ``(dS or None, dW_ih, dW_hh,
    dbias, dpeep)`` as :func:`stacked_lstm_backward`; ``out`` as there."""
    T1, CB, _ = cache["shape"]
    if dY.shape != (T1, CB, cache["K"] * cache["H"]):
        raise NetworkError(f"LSTM output gradient has shape {dY.shape}; expected {(T1, CB, cache['K'] * cache['H'])}")
    return _lstm_chunked.backward(dY, cache, need_dX, out)


def lc_blstm_forward(S, smask, params: dict, chunk: int, n_seq: int) -> tuple[np.ndarray, dict]:
    """Latency-controlled BLSTM over a segmented batch with named parameters
    (:func:`reference.lc_blstm_forward`): ``Y (N+L, C*B, 2H)`` and the cache."""
    rev = (False, True)
    return lc_lstm_forward(S, smask, *_stack(params, rev), reverse=rev, chunk=chunk, n_seq=n_seq)


def lc_blstm_backward(dY, cache: dict) -> tuple[np.ndarray, dict]:
    """BPTT through :func:`lc_blstm_forward`: ``dS (N+L, C*B, D)`` and the named gradients."""
    dS, dW_ih, dW_hh, db, dpeep = lc_lstm_backward(dY, cache)
    return dS, _named_grads(dW_ih, dW_hh, db, dpeep, (False, True))


def lc_lstm_infer_segment(S, W_ih, W_hh, bias, peep=None, reverse=(False,), chunk: int = 1, state=None,
                          prepared: dict | None = None):
    """One segment of a stream with the synthesis kernel: the outputs (and the carried state) of
    :func:`lc_lstm_forward` for one chunk of ``chunk`` frames followed by its lookahead,
    ``S (N+L', B, D)``, no padding.  Returns ``Y (N+L', B, K*H)`` and the state dict."""
    _check_lstm_input(S, W_ih, len(reverse), W_hh.shape[1])
    if not 1 <= int(chunk) <= S.shape[0]:
        raise NetworkError(f"segment of {S.shape[0]} frames cannot hold a chunk of {chunk}")
    return _lstm_chunked.infer_segment(S, W_ih, W_hh, bias, peep, tuple(reverse), int(chunk), state, prepared)
