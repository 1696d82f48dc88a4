"""Maximum-likelihood parameter generation (MLPG; Tokuda et al., ICASSP 2000, case 1).

Given per-frame Gaussian means ``μ`` and diagonal variances ``Σ`` over ``o_t = [c_t | Δc_t |
ΔΔc_t]`` (``(T, 3D)``, column blocks as :func:`talkinghead.hmm.features.delta_features`), the
static trajectory maximising ``N(W c; μ, Σ)`` solves, for each dimension ``d`` separately
(diagonal covariances decouple the dimensions),

    (Wᵀ U_d⁻¹ W) c_d = Wᵀ U_d⁻¹ μ_d            U_d = diag(σ²_d) over the 3T rows of W c_d.

``P_d = Wᵀ U_d⁻¹ W`` is symmetric positive definite and banded: with windows of half-width 1
its bandwidth is 2, so the banded Cholesky factor (LAPACK ``pbtrf`` through
:func:`scipy.linalg.cholesky_banded`) and the two triangular solves cost O(T) per dimension.
An infinite variance is a zero precision (that row of ``W c`` is ignored).

:class:`Generation` keeps the factors, so :mod:`talkinghead.hmm.mge` solves ``P g = r`` for its
gradient with the same factor.  The NumPy core does no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_solve_banded, cholesky_banded

from talkinghead.hmm.features import _check_windows, split_blocks, window_matrix

__all__ = ["Generation", "generate", "mlpg", "precision_bands"]


@lru_cache(maxsize=64)
def _band_operator(T: int, windows: tuple) -> tuple[sp.csr_matrix, sp.csr_matrix, int]:
    """``(W (n·T, T), B, u)``: W of :func:`window_matrix` and the linear map ``B`` taking the
    per-row precisions ``λ`` ``(n·T,)`` to the upper band storage of ``P = Wᵀ diag(λ) W``,
    flattened ``((u+1)·T,)``, with ``u`` the bandwidth (LAPACK layout ``ab[u + i − j, j] = P[i, j]``
    for ``i ≤ j``)."""
    W = window_matrix(T, windows).tocsr()
    W.sum_duplicates()
    u = max(0, (max(len(w) for w in windows) // 2) * 2)
    u = min(u, T - 1)
    counts = np.diff(W.indptr)
    m = int(counts.max())
    R = W.shape[0]
    cols = np.zeros((R, m), np.int64)
    vals = np.zeros((R, m))
    pos = np.arange(W.nnz) - np.repeat(W.indptr[:-1], counts)
    rows_of = np.repeat(np.arange(R), counts)
    cols[rows_of, pos] = W.indices
    vals[rows_of, pos] = W.data
    out_idx, in_idx, coef = [], [], []
    for a in range(m):
        for b in range(m):
            i, j = cols[:, a], cols[:, b]
            keep = (i <= j) & (vals[:, a] != 0) & (vals[:, b] != 0)
            out_idx.append((u + i[keep] - j[keep]) * T + j[keep])
            in_idx.append(np.flatnonzero(keep))
            coef.append(vals[keep, a] * vals[keep, b])
    B = sp.coo_matrix((np.concatenate(coef), (np.concatenate(out_idx), np.concatenate(in_idx))),
                      shape=((u + 1) * T, R)).tocsr()
    return W, B, u


def precision_bands(precision_rows: np.ndarray, windows=None) -> np.ndarray:
    """Upper band storage ``(u+1, T, D)`` of ``P_d = Wᵀ diag(λ_d) W`` for every dimension, from
    per-row precisions ``λ`` ``(n·T, D)`` (the row layout of ``W c``)."""
    wins = tuple(tuple(w) for w in _check_windows(windows))
    R, D = precision_rows.shape
    T = R // len(wins)
    _, B, u = _band_operator(T, wins)
    return (B @ precision_rows).reshape(u + 1, T, D)


@dataclass
class Generation:
    """One MLPG solve: the trajectory ``c`` ``(T, D)``, the banded Cholesky factors of each
    ``P_d`` (``(u+1, T, D)``, upper), the window matrix W and the row precisions ``(n·T, D)``."""

    c: np.ndarray
    factors: np.ndarray
    W: sp.csr_matrix
    precision_rows: np.ndarray

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``P⁻¹ rhs`` per dimension, ``rhs`` ``(T, D)`` -> ``(T, D)``, reusing the factors (O(T·D))."""
        out = np.empty_like(rhs, dtype=np.float64)
        for d in range(rhs.shape[1]):
            out[:, d] = cho_solve_banded((self.factors[:, :, d], False), rhs[:, d], check_finite=False)
        return out


def _row_layout(mean, variance, n_win: int) -> tuple[np.ndarray, np.ndarray]:
    mean = np.asarray(mean, dtype=np.float64)
    variance = np.asarray(variance, dtype=np.float64)
    if mean.ndim != 2 or mean.shape != variance.shape:
        raise ValueError(f"mean {mean.shape} and variance {variance.shape} must be equal (T, {n_win}D) arrays")
    if mean.shape[1] % n_win:
        raise ValueError(f"{mean.shape[1]} columns are not {n_win} blocks [static | Δ | ΔΔ]")
    if np.any(variance <= 0) or np.isnan(variance).any():
        raise ValueError("variances must be positive (use inf for a zero precision)")
    return split_blocks(mean, n_win), 1.0 / split_blocks(variance, n_win)


def generate(mean: np.ndarray, variance: np.ndarray, windows=None) -> Generation:
    """MLPG with its factors kept (see :func:`mlpg`)."""
    wins = tuple(tuple(w) for w in _check_windows(windows))
    mu, lam = _row_layout(mean, variance, len(wins))
    T, D = mean.shape[0], mu.shape[1]
    W, _, _ = _band_operator(T, wins)
    ab = precision_bands(lam, wins)
    rhs = W.T @ (lam * mu)  # (T, D): Wᵀ U⁻¹ μ
    factors = np.empty_like(ab)
    c = np.empty((T, D))
    for d in range(D):
        factors[:, :, d] = cholesky_banded(ab[:, :, d], lower=False, check_finite=False)
        c[:, d] = cho_solve_banded((factors[:, :, d], False), rhs[:, d], check_finite=False)
    return Generation(c, factors, W, lam)


def mlpg(mean: np.ndarray, variance: np.ndarray, windows=None) -> np.ndarray:
    """The ML static trajectory ``(T, D)`` from means and variances ``(T, 3D)`` in column blocks
    ``[static | Δ | ΔΔ]``: solves ``(Wᵀ U⁻¹ W) c = Wᵀ U⁻¹ μ`` by banded Cholesky, O(T).
    ``windows``: None for :data:`~talkinghead.hmm.features.DEFAULT_WINDOWS`."""
    return generate(mean, variance, windows).c
