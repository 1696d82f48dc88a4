"""The training criterion: sum of squared errors over real frames (Eq. 10) and its gradient.

The output layer is linear (Eq. 12), ŷ_t = W_hy h_t + b_y, so the error signal entering it is simply
δ_t = ∂E/∂ŷ_t = ŷ_t − v_t on real frames and 0 on padding; the gradients of the output weights
(Σ_t δ_t h_tᵀ, Σ_t δ_t) and the error passed down (W_hyᵀ δ_t) follow from it (Eqs. 13–15), and are
computed by :func:`talkinghead.nn.functional.dense_backward`.

Gradients are **summed** over frames and sequences, not averaged (as E itself is a sum).
"""

from __future__ import annotations

import numpy as np

from talkinghead.errors import NetworkError

__all__ = ["sse", "sse_grad", "sse_and_grad"]


def _check(Yhat: np.ndarray, Y: np.ndarray, mask) -> np.ndarray | None:
    if Yhat.shape != Y.shape:
        raise NetworkError(f"prediction shape {Yhat.shape} differs from target shape {Y.shape}")
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.shape != Yhat.shape[:-1]:
        raise NetworkError(f"mask shape {m.shape} does not match outputs {Yhat.shape[:-1]}")
    return m.astype(Yhat.dtype)[..., None]


def sse_and_grad(Yhat: np.ndarray, Y: np.ndarray, mask=None, out: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """E = ½ Σ_{real t} ||ŷ_t − v_t||² (Eq. 10) and δ = m ⊙ (ŷ − v) (Eq. 13).

    ``Yhat, Y (T, B, N)`` (or any ``(..., N)``), ``mask (T, B)`` 0/1 or None -> (float E, δ like Yhat).
    E is accumulated in float64 whatever the dtype.  δ is written into ``out`` when given.
    """
    m = _check(Yhat, Y, mask)
    D = np.subtract(Yhat, Y, out=out)
    if m is not None:
        D *= m
    flat = D.reshape(-1)
    if flat.dtype == np.float64:
        E = 0.5 * float(np.dot(flat, flat))
    else:   # cast while summing, in buffered chunks: no float64 copy of δ is allocated
        E = 0.5 * float(np.einsum("i,i->", flat, flat, dtype=np.float64))
    return E, D


def sse(Yhat: np.ndarray, Y: np.ndarray, mask=None) -> float:
    """E = ½ Σ_{real t} ||ŷ_t − v_t||², Eq. 10 of the paper."""
    return sse_and_grad(Yhat, Y, mask)[0]


def sse_grad(Yhat: np.ndarray, Y: np.ndarray, mask=None) -> np.ndarray:
    """∂E/∂ŷ = m ⊙ (ŷ − v): the error signal at the linear output layer (Eqs. 12–13)."""
    return sse_and_grad(Yhat, Y, mask)[1]
