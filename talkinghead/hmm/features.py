"""Dynamic features and the window matrix W of HMM-based synthesis (Tokuda et al. 2000).

An HMM state emits an observation ``o_t = [c_t | Δc_t | ΔΔc_t]`` (``3D`` values) where the
dynamic parts are fixed linear windows over the static trajectory ``c`` ``(T, D)``:

    Δc_t  = −0.5 c_{t−1} + 0.5 c_{t+1}          (window [-0.5, 0, 0.5])
    ΔΔc_t =      c_{t−1} − 2 c_t + c_{t+1}      (window [1, -2, 1])

the defaults of HTS and Merlin.  At the edges the boundary frame is replicated
(``c_{−1} = c_0``, ``c_T = c_{T−1}``), so a constant trajectory has zero dynamics everywhere.

Stacking the windows gives the window matrix ``W`` ``(3T, T)`` with ``o = W c`` per dimension,
rows in three blocks ``[static T | Δ T | ΔΔ T]``.  :func:`delta_features` (training) and
:func:`talkinghead.hmm.mlpg.mlpg` (generation) both use :func:`window_matrix`, so training and
generation see exactly the same W.

**Frame rate.**  A five-state left-to-right HMM without skips needs at least five frames per
phone, but at the video's 25 fps most phones own one to four frames.  The HMM therefore runs at
``r`` times the video rate (default ``r = 5``: 125 fps, 8 ms frames, close to HTS's 5 ms), so a
phone owning ``n ≥ 1`` video frames spans ``r·n ≥ 5`` HMM frames.  :func:`upsample` linearly
interpolates V between video-frame centres for training; :func:`readout_matrix` reads the
generated trajectory back at the video-frame centres (for odd ``r`` exactly the middle HMM frame
of each video frame, so ``readout_matrix(T, r) @ upsample(V, r) == V``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.sparse as sp

__all__ = ["DEFAULT_WINDOWS", "delta_features", "readout_matrix", "split_blocks", "upsample", "window_matrix"]

#: The static, Δ and ΔΔ windows (HTS / Merlin defaults), each centred on the current frame.
DEFAULT_WINDOWS: tuple[tuple[float, ...], ...] = ((1.0,), (-0.5, 0.0, 0.5), (1.0, -2.0, 1.0))


def _check_windows(windows) -> tuple[np.ndarray, ...]:
    out = tuple(np.asarray(w, dtype=np.float64).ravel() for w in (DEFAULT_WINDOWS if windows is None else windows))
    for w in out:
        if len(w) % 2 != 1:
            raise ValueError(f"a window needs an odd number of coefficients (centred), got {w.tolist()}")
    return out


def window_matrix(T: int, windows: Sequence[Sequence[float]] | None = None) -> sp.csr_matrix:
    """The window matrix W ``(n_win·T, T)`` (sparse CSR): row ``k·T + t`` applies window ``k``
    centred on frame ``t``, with the boundary frame replicated at the edges (an index outside
    ``[0, T)`` is clamped, so its coefficient adds onto the edge frame)."""
    wins = _check_windows(windows)
    if T < 1:
        raise ValueError(f"need at least one frame, got T = {T}")
    rows, cols, vals = [], [], []
    t = np.arange(T)
    for k, w in enumerate(wins):
        half = len(w) // 2
        for j, coef in enumerate(w):
            if coef == 0.0:
                continue
            rows.append(k * T + t)
            cols.append(np.clip(t + j - half, 0, T - 1))
            vals.append(np.full(T, coef))
    W = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(len(wins) * T, T))
    return W.tocsr()  # duplicate (row, col) entries from clamping are summed


def delta_features(C: np.ndarray, windows: Sequence[Sequence[float]] | None = None) -> np.ndarray:
    """``C`` ``(T, D)`` -> ``O = [C | ΔC | ΔΔC]`` ``(T, n_win·D)`` in column blocks, ``O`` = W C
    rearranged (:func:`window_matrix`; boundary frames replicated)."""
    C = np.asarray(C, dtype=np.float64)
    if C.ndim != 2:
        raise ValueError(f"expected a (T, D) trajectory, got shape {C.shape}")
    T = len(C)
    WC = window_matrix(T, windows) @ C  # (n_win·T, D)
    return np.concatenate(np.split(WC, WC.shape[0] // T, axis=0), axis=1)


def split_blocks(O: np.ndarray, n_windows: int = 3) -> np.ndarray:
    """``(T, n_win·D)`` column blocks -> ``(n_win·T, D)`` row blocks (the layout of ``W c``)."""
    O = np.asarray(O)
    if O.shape[1] % n_windows:
        raise ValueError(f"{O.shape[1]} columns are not {n_windows} equal blocks")
    return np.concatenate(np.split(O, n_windows, axis=1), axis=0)


def _centre_positions(T: int, r: int) -> np.ndarray:
    """Position of HMM frame ``i`` ``(r·T,)`` in video-frame units: its centre ``(i + ½)/r``
    minus ½, so video frame ``t``'s centre is at ``t``."""
    return (np.arange(r * T) + 0.5) / r - 0.5


def upsample(V: np.ndarray, r: int) -> np.ndarray:
    """``V`` ``(T, D)`` sampled at video-frame centres -> ``(r·T, D)`` at HMM-frame centres,
    by linear interpolation (held constant beyond the first and last centre)."""
    V = np.asarray(V, dtype=np.float64)
    if r < 1:
        raise ValueError(f"the upsampling factor must be >= 1, got {r}")
    if r == 1:
        return V.copy()
    x = _centre_positions(len(V), r)
    lo = np.clip(np.floor(x).astype(np.int64), 0, len(V) - 1)
    hi = np.minimum(lo + 1, len(V) - 1)
    w = np.clip(x - lo, 0.0, 1.0)[:, None]
    return (1 - w) * V[lo] + w * V[hi]


def readout_matrix(T: int, r: int) -> sp.csr_matrix:
    """S ``(T, r·T)`` (sparse) with ``(S c)_t`` = the HMM trajectory ``c`` ``(r·T, D)``
    linearly interpolated at video frame ``t``'s centre (HMM position ``r·t + (r − 1)/2``)."""
    pos = r * np.arange(T) + (r - 1) / 2.0
    lo = np.floor(pos).astype(np.int64)
    w = pos - lo
    hi = np.minimum(lo + 1, r * T - 1)
    rows = np.concatenate([np.arange(T), np.arange(T)])
    S = sp.coo_matrix((np.concatenate([1 - w, w]), (rows, np.concatenate([lo, hi]))), shape=(T, r * T))
    S = S.tocsr()
    S.eliminate_zeros()
    return S
