"""Principal component analysis: an exact path and a streaming EM-PCA.

Notation follows the paper (Section 3.2): a data vector ``y`` (shape ``s`` or
texture ``t``) is modelled as ``y ≈ ȳ + P b`` with ``P (D, k)`` orthonormal
columns (the principal axes) and parameters ``b = Pᵀ (y - ȳ)`` (Eqs. 1–5).
Variances are sample variances (divided by ``n - 1``).

* :func:`pca_exact` — eigen-decomposition of the Gram matrix ``Y Yᵀ`` when there
  are fewer samples than dimensions, else of the covariance ``Yᵀ Y``.
* :func:`em_pca` — Roweis (1998), "EM algorithms for PCA and SPCA" (the paper's
  Eq. 5), in the zero-noise limit, streaming over chunks of rows so that memory
  does not grow with the number of samples.
* :class:`RowStore` — an append-only store of uint8 rows on a temporary file
  (or in memory) that both build passes stream from.
"""

from __future__ import annotations

import logging
import os
import tempfile
from typing import Iterator

import numpy as np

from talkinghead.errors import AAMError

log = logging.getLogger(__name__)

__all__ = ["choose_n_components", "pca_exact", "em_pca", "principal_angles", "RowStore", "AffineRows", "PCA"]


def choose_n_components(variances, n_components, total_variance: float | None = None) -> int:
    """How many components to keep.

    ``n_components`` an int: that many (at most ``len(variances)``); a float in
    ``(0, 1]``: the fewest whose variance sum reaches that fraction of
    ``total_variance`` (default: the sum of ``variances``); ``None``: all.
    """
    var = np.asarray(variances, dtype=np.float64)
    if n_components is None:
        return int(len(var))
    if isinstance(n_components, (bool, np.bool_)):
        raise AAMError(f"n_components must be an int, a fraction in (0, 1] or None, got {n_components!r}")
    if isinstance(n_components, (int, np.integer)):
        if n_components < 1:
            raise AAMError(f"n_components must be >= 1, got {n_components}")
        return int(min(n_components, len(var)))
    frac = float(n_components)
    if not 0.0 < frac <= 1.0:
        raise AAMError(f"an energy fraction must lie in (0, 1], got {frac}")
    total = float(var.sum() if total_variance is None else total_variance)
    if total <= 0:
        return 1
    cum = np.cumsum(var) / total
    return int(min(len(var), np.searchsorted(cum, frac - 1e-12) + 1))


def pca_exact(data, n_components=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact PCA of ``data (n, D)`` -> ``(mean (D,), components P (D, k), variances (k,))``.

    Uses ``eigh`` of the ``(n, n)`` Gram matrix of the centred rows when ``n < D``
    (the "snapshot" method: ``P = Yᵀ U Λ^{-1/2}``), else of the ``(D, D)``
    covariance.  Components with zero variance (beyond the data rank) are dropped;
    component signs are fixed so that the largest-magnitude entry is positive.
    """
    x = np.asarray(data, dtype=np.float64)
    if x.ndim != 2 or len(x) < 2:
        raise AAMError(f"PCA needs at least 2 samples of shape (n, D), got {x.shape}")
    n, d = x.shape
    mean = x.mean(axis=0)
    y = x - mean
    if n < d:
        evals, u = np.linalg.eigh(y @ y.T)
        order = np.argsort(evals)[::-1]
        evals, u = evals[order], u[:, order]
        keep = evals > evals[0] * 1e-12 if evals[0] > 0 else np.zeros(len(evals), bool)
        evals, u = evals[keep], u[:, keep]
        comps = (y.T @ u) / np.sqrt(evals)
    else:
        evals, comps = np.linalg.eigh(y.T @ y)
        order = np.argsort(evals)[::-1]
        evals, comps = evals[order], comps[:, order]
        keep = evals > evals[0] * 1e-12 if evals[0] > 0 else np.zeros(len(evals), bool)
        evals, comps = evals[keep], comps[:, keep]
    variances = evals / (n - 1)
    comps = _fix_signs(comps)
    k = choose_n_components(variances, n_components, total_variance=float((y**2).sum() / (n - 1)))
    return mean, comps[:, :k], variances[:k]


def _sign_flips(comps: np.ndarray) -> np.ndarray:
    """``(k,)`` of ±1 making each column's largest-magnitude entry positive (a deterministic sign)."""
    if comps.size == 0:
        return np.ones(comps.shape[1])
    idx = np.abs(np.ascontiguousarray(comps.T, dtype=np.float32)).argmax(axis=1)
    sgn = np.sign(comps[idx, np.arange(comps.shape[1])])
    sgn[sgn == 0] = 1
    return sgn


def _fix_signs(comps: np.ndarray) -> np.ndarray:
    """Flip each column so that its largest-magnitude entry is positive."""
    return comps * _sign_flips(comps)


def principal_angles(a, b) -> np.ndarray:
    """Principal angles (radians, ascending) between the column spaces of ``a (D, k)`` and ``b (D, l)``.

    Björck & Golub (1973): the singular values of ``Q_aᵀ Q_b`` are the cosines.
    """
    qa, _ = np.linalg.qr(np.asarray(a, dtype=np.float64))
    qb, _ = np.linalg.qr(np.asarray(b, dtype=np.float64))
    s = np.clip(np.linalg.svd(qa.T @ qb, compute_uv=False), -1.0, 1.0)
    return np.arccos(s)


# --------------------------------------------------------------------------- row store


class RowStore:
    """Append-only store of fixed-length uint8 rows, streamed back in chunks.

    Rows go to an unlinked temporary file in ``directory`` (default: the system
    temp dir), so memory stays flat however many rows there are; ``in_memory=True``
    keeps them in a list instead (small data, tests).  Column sums and sums of
    squares are accumulated on append (float64) for the mean and total variance.
    """

    def __init__(self, n_cols: int, directory=None, in_memory: bool = False):
        self.n_cols = int(n_cols)
        self.n_rows = 0
        self._sum = np.zeros(self.n_cols, np.float64)
        self._sumsq = np.zeros(self.n_cols, np.float64)
        self._rows: list | None = [] if in_memory else None
        self._fh = None
        if not in_memory:
            fd, name = tempfile.mkstemp(prefix="talkinghead-aam-", suffix=".u8", dir=directory)
            os.unlink(name)  # removed by the OS when closed, even after a crash
            self._fh = os.fdopen(fd, "w+b")

    def append(self, rows) -> None:
        """Append ``rows (c, n_cols)`` (or one row ``(n_cols,)``) of uint8."""
        r = np.asarray(rows)
        if r.ndim == 1:
            r = r[None]
        if r.dtype != np.uint8 or r.shape[1] != self.n_cols:
            raise AAMError(f"rows must be uint8 of width {self.n_cols}, got {r.dtype} {r.shape}")
        f = r.astype(np.float64)
        self._sum += f.sum(axis=0)
        self._sumsq += (f * f).sum(axis=0)
        if self._rows is not None:
            self._rows.append(r.copy())
        else:
            self._fh.seek(0, os.SEEK_END)
            self._fh.write(np.ascontiguousarray(r).tobytes())
        self.n_rows += len(r)

    def mean(self) -> np.ndarray:
        """Column means ``(n_cols,)`` float64."""
        return self._sum / max(self.n_rows, 1)

    def total_variance(self) -> float:
        """Sum over columns of the sample variance (the trace of the covariance)."""
        n = self.n_rows
        if n < 2:
            return 0.0
        return float(((self._sumsq - self._sum**2 / n) / (n - 1)).clip(min=0).sum())

    def iter_chunks(self, chunk: int = 256, center=None, dtype=np.float32, reuse: bool = False) -> Iterator[np.ndarray]:
        """Yield the rows in order as ``(c, n_cols)`` ``dtype`` arrays, minus ``center`` if given.

        ``reuse=True`` yields views of one buffer that the next chunk overwrites (no new
        allocation per chunk: large fresh allocations cost page faults on every pass);
        only for consumers that do not keep the blocks."""
        c32 = None if center is None else np.asarray(center, dtype=dtype)
        out = np.empty((chunk, self.n_cols), dtype) if reuse else None

        def convert(raw):
            block = raw.astype(dtype) if out is None else out[: len(raw)]
            if out is not None:
                np.copyto(block, raw)
            if c32 is not None:
                block -= c32
            return block

        if self._rows is not None:
            allrows = np.concatenate(self._rows) if self._rows else np.zeros((0, self.n_cols), np.uint8)
            for i in range(0, self.n_rows, chunk):
                yield convert(allrows[i:i + chunk])
            return
        self._fh.flush()
        self._fh.seek(0)
        buf = np.empty((chunk, self.n_cols), np.uint8)
        remaining = self.n_rows
        while remaining > 0:
            c = min(chunk, remaining)
            view = buf[:c]
            n = self._fh.readinto(memoryview(view).cast("B"))
            if n != view.nbytes:
                raise AAMError("temporary texture store was truncated while reading")
            yield convert(view)
            remaining -= c

    def rows(self, indices) -> np.ndarray:
        """The rows at ``indices`` (sorted or not) as uint8 ``(len, n_cols)``."""
        idx = np.asarray(indices, dtype=np.int64)
        if self._rows is not None:
            return np.concatenate(self._rows)[idx]
        out = np.empty((len(idx), self.n_cols), np.uint8)
        for j, i in enumerate(idx):
            self._fh.seek(int(i) * self.n_cols)
            self._fh.readinto(memoryview(out[j]).cast("B"))
        return out

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        self._rows = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class AffineRows:
    """A :class:`RowStore` seen through a per-row, per-channel affine map ``y = g_i x + h_i``.

    Rows are pixel-major with ``n_channels`` interleaved channels; ``gain`` and ``bias``
    are ``(n_rows, n_channels)``.  Used for photometric normalisation: the stored uint8
    textures stay as sampled and the normalised rows are made chunk by chunk.  The mean
    and total variance take one streaming pass at construction.
    """

    def __init__(self, store: RowStore, gain, bias, n_channels: int = 3, chunk: int = 256):
        self.store = store
        self.gain = np.asarray(gain, np.float64)
        self.bias = np.asarray(bias, np.float64)
        self.n_channels = int(n_channels)
        if self.gain.shape != (store.n_rows, self.n_channels) or self.bias.shape != self.gain.shape:
            raise AAMError(f"gain and bias must be ({store.n_rows}, {self.n_channels})")
        self.n_rows, self.n_cols = store.n_rows, store.n_cols
        s = np.zeros(self.n_cols)
        ss = np.zeros(self.n_cols)
        for block in self.iter_chunks(chunk, dtype=np.float64, reuse=True):
            s += block.sum(axis=0)
            ss += (block * block).sum(axis=0)
        self._mean = s / max(self.n_rows, 1)
        n = self.n_rows
        self._total = float(((ss - s**2 / n) / (n - 1)).clip(min=0).sum()) if n > 1 else 0.0

    def _apply(self, block: np.ndarray, start: int, dtype) -> np.ndarray:
        c = len(block)
        g = self.gain[start:start + c].astype(dtype)[:, None, :]
        h = self.bias[start:start + c].astype(dtype)[:, None, :]
        b3 = block.reshape(c, -1, self.n_channels)
        b3 *= g
        b3 += h
        return block

    def iter_chunks(self, chunk: int = 256, center=None, dtype=np.float32, reuse: bool = False) -> Iterator[np.ndarray]:
        """Like :meth:`RowStore.iter_chunks`, of the transformed rows."""
        c32 = None if center is None else np.asarray(center, dtype=dtype)
        start = 0
        for block in self.store.iter_chunks(chunk, dtype=dtype, reuse=reuse):
            block = self._apply(block, start, dtype)
            start += len(block)
            if c32 is not None:
                block -= c32
            yield block

    def rows(self, indices) -> np.ndarray:
        """Transformed rows at ``indices`` as float32 ``(len, n_cols)``."""
        idx = np.asarray(indices, dtype=np.int64)
        raw = self.store.rows(idx).astype(np.float32).reshape(len(idx), -1, self.n_channels)
        return (raw * self.gain[idx, None, :].astype(np.float32) + self.bias[idx, None, :].astype(np.float32)
                ).reshape(len(idx), -1)

    def mean(self) -> np.ndarray:
        return self._mean

    def total_variance(self) -> float:
        return self._total


# --------------------------------------------------------------------------- EM-PCA


def _orthonormalise(c: np.ndarray) -> np.ndarray:
    """An orthonormal basis ``(D, k)`` of the columns of ``c`` by Cholesky-QR2
    (Fukaya et al. 2014): ``Q = C L⁻ᵀ`` with ``CᵀC = L Lᵀ``, done twice for accuracy.
    Much faster than Householder QR for tall ``D >> k``; falls back to it if ``CᵀC``
    is numerically singular."""
    q = c
    try:
        for _ in range(2):
            low = np.linalg.cholesky(q.T @ q)
            q = q @ np.linalg.inv(low).T  # a (k, k) inverse + one GEMM: faster than a tall trsm
    except np.linalg.LinAlgError:
        q, _ = np.linalg.qr(c)
    return q


def em_pca(source: RowStore, n_components: int, mean, total_variance: float | None = None,
           oversample: int = 10, max_iter: int = 50, tol: float = 1e-7, init=None,
           rng: np.random.Generator | None = None, chunk: int = 256, energy=None,
           progress=None, dtype=np.float32, criterion: str = "captured") -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Streaming EM-PCA (Roweis 1998, zero-noise limit) with a Rayleigh–Ritz finish.

    With ``Y (n, D)`` the centred rows and ``C (D, k)`` the current basis, one
    iteration is one pass over the rows in chunks:

    * E-step   ``X = Y C (CᵀC)⁻¹``             (Roweis Eq. 5a; here ``CᵀC = I``)
    * M-step   ``C_new = Yᵀ X (XᵀX)⁻¹``       (Roweis Eq. 5b)

    accumulating only ``Yᵀ X (D, k)`` and ``XᵀX (k, k)``, so memory is
    ``O(D k + n k)``.  ``C`` is re-orthonormalised (Cholesky-QR2) after each M-step,
    which leaves its column space — all EM-PCA defines — unchanged.  Because ``CᵀC = I``,
    ``XᵀX = Cᵀ YᵀY C`` is the Rayleigh quotient of the covariance in the current
    subspace: its eigenvectors rotate ``C`` to the principal axes and its eigenvalues
    are their variances (times ``n - 1``).  They also give the stopping rule:
    ``criterion="captured"`` stops when the variance captured by the kept
    ``n_components`` changes by less than ``tol`` (relative) between iterations — the
    reconstruction error has stopped improving; ``"each"`` waits until every kept
    variance has (much stricter: the last components, whose neighbours have nearly equal
    variance, rotate among themselves for many more iterations).
    ``oversample`` extra directions speed convergence of the last kept ones.
    ``info["history"]`` holds ``[max relative change of a kept variance, captured
    variance]`` per iteration.

    ``n_components`` is the maximum kept; ``energy`` (a fraction) may cut it
    further using ``total_variance``.  ``init (D, k')`` seeds the basis (e.g. exact
    PCA of a random subset); otherwise Gaussian from ``rng``.

    Returns ``(components P (D, k), variances (k,), params B (n, k), info)``
    where ``B`` are the training rows' parameters ``Pᵀ (y - ȳ)``.  ``dtype`` is the
    precision of the two big products (float32: ~2x faster, variances good to ~1e-6
    relative; float64 for tight comparisons); accumulators are always float64.
    """
    if criterion not in ("captured", "each"):
        raise AAMError(f"criterion must be 'captured' or 'each', got {criterion!r}")
    d, n = source.n_cols, source.n_rows
    if n < 2:
        raise AAMError("EM-PCA needs at least 2 samples")
    k_keep = int(min(n_components, n - 1, d))
    k = int(min(k_keep + max(oversample, 0), n - 1, d))
    rng = rng if rng is not None else np.random.default_rng(0)
    mean32 = np.asarray(mean, dtype=dtype)
    c = np.empty((d, k))
    if init is not None:
        init = np.asarray(init, dtype=np.float64)[:, :k]
        c[:, : init.shape[1]] = init
        c[:, init.shape[1]:] = rng.standard_normal((d, k - init.shape[1]))
    else:
        c[:] = rng.standard_normal((d, k))
    c = _orthonormalise(c)
    prev = None
    info = {"iterations": 0, "converged": False, "oversample": k - k_keep}
    for it in range(1, max_iter + 1):
        c32 = c.astype(dtype)
        yx = np.zeros((d, k), dtype)      # Yᵀ X, accumulated in the working precision
        tmp = np.empty((d, k), dtype)     # reused: no fresh (D, k) allocation per chunk
        xx = np.zeros((k, k), np.float64)
        xs = np.empty((n, k), np.float64)
        row = 0
        for block in source.iter_chunks(chunk, center=mean32, dtype=dtype, reuse=True):
            x = block @ c32                               # E-step, (c, k)
            np.matmul(block.T, x, out=tmp)
            yx += tmp
            x64 = x.astype(np.float64)
            xx += x64.T @ x64
            xs[row:row + len(x)] = x64
            row += len(x)
        evals, w = np.linalg.eigh(xx)
        order = np.argsort(evals)[::-1]
        evals, w = evals[order], w[:, order]
        lead = evals[:k_keep] / (n - 1)
        if progress is not None:
            progress(it)
        each = np.inf if prev is None else float(np.max(np.abs(lead - prev) / np.maximum(lead, 1e-300)))
        captured = float(lead.sum())
        change_captured = np.inf if prev is None else abs(captured - prev.sum()) / max(captured, 1e-300)
        change = change_captured if criterion == "captured" else each
        info.setdefault("history", []).append([each, captured])
        log.info("EM-PCA iteration %d: captured variance %.8g (relative change %.3g), max relative change of "
                 "one variance %.3g", it, captured, change_captured, each)
        info["iterations"] = it
        if change < tol:
            info["converged"] = True
            break
        prev = lead
        if it == max_iter:
            break
        c_new = yx.astype(np.float64) @ np.linalg.pinv(xx, hermitian=True)   # M-step: Yᵀ X (XᵀX)⁻¹
        c = _orthonormalise(c_new)
    if not info["converged"]:
        log.warning("EM-PCA stopped after %d iterations without reaching tol=%g (last change %.3g)",
                    info["iterations"], tol, change)
    # Rayleigh–Ritz in the subspace of the last pass
    comps = c @ w
    params = xs @ w
    variances = evals / (n - 1)
    sgn = _sign_flips(comps)
    comps, params = comps * sgn, params * sgn
    kk = k_keep if energy is None else min(k_keep, choose_n_components(variances, float(energy), total_variance))
    info["change"] = change
    return comps[:, :kk], variances[:kk], params[:, :kk], info


# --------------------------------------------------------------------------- thin estimator


class PCA:
    """Scikit-learn-style wrapper of :func:`pca_exact`.

    ``PCA(n_components).fit(X (n, D))`` sets ``mean_ (D,)``, ``components_ (D, k)``
    and ``variances_ (k,)``; ``transform(X) -> (n, k)`` is ``(X - mean) P``
    and ``inverse_transform(B) -> (n, D)`` is ``mean + B Pᵀ``.
    """

    def __init__(self, n_components=None):
        self.n_components = n_components

    def fit(self, data) -> "PCA":
        self.mean_, self.components_, self.variances_ = pca_exact(data, self.n_components)
        return self

    def transform(self, data) -> np.ndarray:
        return (np.asarray(data, dtype=np.float64) - self.mean_) @ self.components_

    def inverse_transform(self, params) -> np.ndarray:
        return self.mean_ + np.asarray(params, dtype=np.float64) @ self.components_.T
