"""2D similarity transforms and (generalised) Procrustes alignment.

The paper normalises head pose with a 3D head tracker; here each frame's
*stable* points (nose bridge, nose tip, eye corners) are aligned to a reference
by a 2D similarity (scale, in-plane rotation, translation).  That removes head
translation, in-plane roll and distance to the camera; it does **not** remove
out-of-plane rotation (yaw / pitch), which remains in the shape and texture
models as extra variation (see ``docs/aam.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from talkinghead.errors import AAMError

__all__ = ["Similarity", "similarity_align", "procrustes", "generalized_procrustes"]


@dataclass(frozen=True)
class Similarity:
    """The map ``p -> s R(theta) p + t`` on (x, y) points.

    ``scale`` s > 0, ``angle`` theta in radians (counter-clockwise in a y-up frame,
    i.e. clockwise on screen since image y points down), ``translation`` t ``(2,)``.
    """

    scale: float = 1.0
    angle: float = 0.0
    translation: tuple = (0.0, 0.0)

    @property
    def linear(self) -> np.ndarray:
        """The 2x2 matrix ``s R``."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        return self.scale * np.array([[c, -s], [s, c]])

    @property
    def matrix(self) -> np.ndarray:
        """The 2x3 affine matrix ``[s R | t]`` (the form ``cv2.warpAffine`` takes)."""
        return np.hstack([self.linear, np.asarray(self.translation, dtype=np.float64).reshape(2, 1)])

    def apply(self, points) -> np.ndarray:
        """Transform points ``(..., 2)`` -> ``(..., 2)`` float64."""
        p = np.asarray(points, dtype=np.float64)
        return p @ self.linear.T + np.asarray(self.translation, dtype=np.float64)

    __call__ = apply

    def inverse(self) -> "Similarity":
        """The inverse map ``q -> R(-theta) (q - t) / s``."""
        lin_inv = np.linalg.inv(self.linear)
        t = -lin_inv @ np.asarray(self.translation, dtype=np.float64)
        return Similarity(1.0 / self.scale, -self.angle, (float(t[0]), float(t[1])))

    def compose(self, first: "Similarity") -> "Similarity":
        """``self ∘ first``: apply ``first`` then ``self``."""
        lin = self.linear @ first.linear
        t = self.linear @ np.asarray(first.translation) + np.asarray(self.translation)
        return Similarity.from_matrix(np.hstack([lin, t.reshape(2, 1)]))

    def __matmul__(self, other: "Similarity") -> "Similarity":
        return self.compose(other)

    @classmethod
    def from_matrix(cls, m) -> "Similarity":
        """From a 2x3 matrix ``[[a, -b, tx], [b, a, ty]]`` (raises ``AAMError`` if not a similarity)."""
        m = np.asarray(m, dtype=np.float64)
        if m.shape != (2, 3):
            raise AAMError(f"a similarity matrix is 2x3, got {m.shape}")
        a, b = (m[0, 0] + m[1, 1]) / 2, (m[1, 0] - m[0, 1]) / 2
        if not np.allclose(m[:, :2], [[a, -b], [b, a]], atol=1e-9 * max(1.0, abs(a) + abs(b))):
            raise AAMError("matrix is not a similarity (it shears, reflects or scales unevenly)")
        return cls(float(np.hypot(a, b)), float(np.arctan2(b, a)), (float(m[0, 2]), float(m[1, 2])))

    def to_list(self) -> list:
        """``[scale, angle, tx, ty]`` (for JSON / arrays)."""
        return [float(self.scale), float(self.angle), float(self.translation[0]), float(self.translation[1])]


def similarity_align(source, target) -> Similarity:
    """The least-squares similarity mapping ``source`` onto ``target`` (both ``(N, 2)``).

    Umeyama (1991), "Least-squares estimation of transformation parameters between
    two point patterns": with centred points X, Y and ``Σ = Yᵀ X / N = U D Vᵀ``,
    ``R = U S Vᵀ`` where ``S = diag(1, sign(det U det V))`` is the **reflection
    guard** (a mirror image is never returned), ``s = tr(D S) / σ²_X`` and
    ``t = ȳ - s R x̄``.  Raises :class:`AAMError` for degenerate (coincident) source points.
    """
    x = np.asarray(source, dtype=np.float64)
    y = np.asarray(target, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 2 or x.shape[1] != 2:
        raise AAMError(f"source and target must both be (N, 2), got {x.shape} and {y.shape}")
    mx, my = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mx, y - my
    var_x = (xc**2).sum() / len(x)
    if not np.isfinite(var_x) or var_x < 1e-12:
        raise AAMError("cannot align: the source points are coincident (zero spread)")
    sigma = yc.T @ xc / len(x)
    u, d, vt = np.linalg.svd(sigma)
    sgn = np.ones(2)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sgn[1] = -1.0
    rot = u @ np.diag(sgn) @ vt
    scale = float((d * sgn).sum() / var_x)
    t = my - scale * rot @ mx
    return Similarity(scale, float(np.arctan2(rot[1, 0], rot[0, 0])), (float(t[0]), float(t[1])))


def procrustes(source, target) -> tuple[np.ndarray, Similarity]:
    """Align ``source`` to ``target``: returns ``(aligned source (N, 2), transform)``."""
    tf = similarity_align(source, target)
    return tf.apply(source), tf


def _align_batch(shapes: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Vectorised Umeyama of every shape ``(K, N, 2)`` onto ``target (N, 2)`` -> aligned ``(K, N, 2)``.

    In 2D a similarity without reflection is multiplication by a complex number
    ``a = s e^{iθ}``; least squares gives ``a = Σ conj(x_c) y_c / Σ |x_c|²``
    (identical to Umeyama's solution with the reflection guard).
    """
    xc = shapes - shapes.mean(axis=1, keepdims=True)
    zx = xc[..., 0] + 1j * xc[..., 1]
    tc = target - target.mean(axis=0)
    zt = tc[:, 0] + 1j * tc[:, 1]
    a = (np.conj(zx) * zt).sum(axis=1) / (np.abs(zx) ** 2).sum(axis=1)
    z = a[:, None] * zx
    return np.stack([z.real, z.imag], axis=-1) + target.mean(axis=0)


def generalized_procrustes(shapes, max_iter: int = 100, tol: float = 1e-10) -> np.ndarray:
    """Generalised Procrustes analysis (Gower 1975; Cootes & Taylor's AAM report, App. A).

    ``shapes (K, N, 2)`` -> the mean shape ``(N, 2)``, centred at the origin with unit
    root-mean-square radius, to which all shapes are similarity-aligned: start from
    the first shape, align all to the current mean, re-estimate the mean, normalise
    it, repeat until the mean moves less than ``tol``.
    """
    s = np.asarray(shapes, dtype=np.float64)
    if s.ndim != 3 or s.shape[2] != 2 or len(s) == 0:
        raise AAMError(f"shapes must be (K, N, 2) with K >= 1, got {s.shape}")

    def normalise(m):
        m = m - m.mean(axis=0)
        return m / np.sqrt((m**2).sum(axis=1).mean())

    mean = normalise(s[0])
    for _ in range(max_iter):
        new = normalise(_align_batch(s, mean).mean(axis=0))
        new = normalise(_align_batch(new[None], mean)[0])  # fix the mean's own rotation to the previous one
        delta = np.abs(new - mean).max()
        mean = new
        if delta < tol:
            break
    return mean
