"""Gradient checks: hand-written BPTT against central differences, in float64.

The check loss is ``L = Σ_{real t, b, j} Y[t, b, j] · R[t, b, j]`` with ``R`` drawn from a seeded
normal distribution, so every output weighs differently (a plain sum could hide errors that
cancel between outputs), and ``∂L/∂Y = R`` on real frames.  For every parameter tensor (all
elements, or a stated seeded random subset of ``max_per_tensor`` elements) and for the input, the
analytic gradient from :meth:`Network.backward` is compared with a central difference — by
default the fourth-order stencil

    n = (8 [L(w + ε) − L(w − ε)] − [L(w + 2ε) − L(w − 2ε)]) / (12 ε),   ε = 2e-3,

whose truncation error is O(ε⁴), so ε can be large enough to make round-off negligible
(``order=2`` gives the classic (L(w + ε) − L(w − ε)) / 2ε) — through the relative error
``|a − n| / max(1e-8, |a| + |n|)``; the report keeps the worst element per tensor.

>>> from talkinghead.nn import Network
>>> from talkinghead.nn.gradcheck import check_network, randomize_parameters
>>> import numpy as np
>>> net = Network.from_topology("BF", n_in=3, n_hidden=4, n_out=2, dtype=np.float64)
>>> randomize_parameters(net, seed=1)
>>> rng = np.random.default_rng(0)
>>> report = check_network(net, [rng.standard_normal((4, 3)), rng.standard_normal((2, 3))])
>>> report.worst < 1e-6
True
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from talkinghead.nn.functional import pad_batch

__all__ = ["relative_error", "TensorCheck", "GradcheckReport", "randomize_parameters", "check_network",
           "numeric_gradient"]


def relative_error(a, n) -> np.ndarray:
    """Elementwise ``|a − n| / max(1e-8, |a| + |n|)`` between analytic ``a`` and numeric ``n``."""
    a, n = np.asarray(a, dtype=np.float64), np.asarray(n, dtype=np.float64)
    return np.abs(a - n) / np.maximum(1e-8, np.abs(a) + np.abs(n))


@dataclass
class TensorCheck:
    """Result for one tensor: how many of its elements were checked, the worst relative error,
    where it occurred, and the two gradient values there."""

    name: str
    shape: tuple
    n_checked: int
    n_total: int
    worst: float
    worst_index: tuple
    analytic: float
    numeric: float


@dataclass
class GradcheckReport:
    """All :class:`TensorCheck` rows of one check, plus the settings used."""

    checks: list = field(default_factory=list)
    eps: float = 2e-3
    order: int = 4
    seed: int = 0
    description: str = ""

    @property
    def worst(self) -> float:
        """The worst relative error over all checked tensors."""
        return max((c.worst for c in self.checks), default=0.0)

    def ok(self, tol: float = 1e-6) -> bool:
        return self.worst < tol

    def __getitem__(self, name: str) -> TensorCheck:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def __str__(self) -> str:
        head = (f"gradient check ({self.description}; order-{self.order} central differences, "
                f"eps={self.eps:g}, seed={self.seed})")
        w = max([len(c.name) for c in self.checks] + [6])
        lines = [head, f"{'tensor':<{w}}  {'shape':<14} {'checked':>13}  {'worst rel.err':>13}  "
                       "at index   analytic / numeric"]
        for c in self.checks:
            lines.append(f"{c.name:<{w}}  {str(c.shape):<14} {f'{c.n_checked}/{c.n_total}':>13}  "
                         f"{c.worst:13.3e}  {str(c.worst_index):<10} {c.analytic: .6e} / {c.numeric: .6e}")
        lines.append(f"worst relative error: {self.worst:.3e}")
        return "\n".join(lines)


def randomize_parameters(net, seed: int = 0, scale: float = 0.5) -> None:
    """Fill every parameter of ``net`` (weights, biases, peepholes) with N(0, scale²) draws from
    ``seed`` — gradient checks need non-zero biases and peepholes, which the default
    initialisation leaves at zero."""
    rng = np.random.default_rng(seed)
    net.flat[...] = rng.standard_normal(net.flat.shape) * scale


def _choose(n_total: int, max_per_tensor: int | None, rng: np.random.Generator) -> np.ndarray:
    if max_per_tensor is None or n_total <= max_per_tensor:
        return np.arange(n_total)
    return np.sort(rng.choice(n_total, size=max_per_tensor, replace=False))


def numeric_gradient(fun, x: np.ndarray, indices, eps: float = 2e-3, order: int = 4) -> np.ndarray:
    """Central differences of the scalar ``fun()`` with respect to the flat elements ``indices``
    of ``x``, which is perturbed **in place** and restored.

    ``order=2``: (f(x+ε) − f(x−ε)) / 2ε, truncation error O(ε²).
    ``order=4``: (8[f(x+ε) − f(x−ε)] − [f(x+2ε) − f(x−2ε)]) / 12ε, the fourth-order central
    stencil (truncation O(ε⁴)); it allows a larger ε and so far less round-off, which is what
    makes relative errors ≪ 1e-6 measurable on small gradient entries.
    """
    if order not in (2, 4):
        raise ValueError(f"order must be 2 or 4, got {order!r}")
    flat = x.reshape(-1)
    out = np.empty(len(indices), dtype=np.float64)

    def at(k, old, delta):
        flat[k] = old + delta
        return fun()

    for j, k in enumerate(indices):
        old = flat[k]
        d1 = at(k, old, eps) - at(k, old, -eps)
        if order == 2:
            out[j] = d1 / (2 * eps)
        else:
            d2 = at(k, old, 2 * eps) - at(k, old, -2 * eps)
            out[j] = (8 * d1 - d2) / (12 * eps)
        flat[k] = old
    return out


def _row(name, arr_shape, idx, a, n) -> TensorCheck:
    err = relative_error(a, n)
    j = int(np.argmax(err)) if err.size else 0
    index = tuple(int(v) for v in np.unravel_index(idx[j], arr_shape)) if err.size else ()
    if not err.size:
        return TensorCheck(name, tuple(arr_shape), 0, int(np.prod(arr_shape)), 0.0, (), 0.0, 0.0)
    return TensorCheck(name, tuple(arr_shape), len(idx), int(np.prod(arr_shape)), float(err[j]), index,
                       float(a[j]), float(n[j]))


def check_network(net, list_of_X, *, seed: int = 0, eps: float = 2e-3, order: int = 4,
                  max_per_tensor: int | None = None, check_inputs: bool = True) -> GradcheckReport:
    """Check :meth:`Network.backward` of (a float64 copy of) ``net`` on a padded, masked batch.

    ``list_of_X``: sequences ``(T_k, n_in)`` of possibly different lengths.  ``max_per_tensor``:
    None checks every element; an int checks that many elements per tensor, drawn without
    replacement with ``seed`` (the report says how many).  The input gradient is checked on the
    whole padded array: on padded frames both gradients must be exactly zero.
    """
    net64 = net.astype(np.float64)
    X, mask = pad_batch(list_of_X, dtype=np.float64)
    rng = np.random.default_rng(seed)
    R = rng.standard_normal(X.shape[:2] + (net64.n_out,)) * mask[..., None]

    def loss() -> float:
        return float(np.sum(net64.forward(X, mask) * R))

    net64.forward(X, mask)
    dX = net64.backward(R)
    analytic = net64.grad.copy()
    report = GradcheckReport(eps=eps, order=order, seed=seed, description=(
        f"{net64.topology}, n_hidden={net64.n_hidden}, peepholes={net64.peepholes}, "
        f"B={X.shape[1]}, lengths={[int(v) for v in mask.sum(0)]}"))
    off = 0
    for name, view in net64.params.items():
        idx = _choose(view.size, max_per_tensor, rng)
        num = numeric_gradient(loss, view, idx, eps, order)
        a = analytic[off : off + view.size][idx]
        report.checks.append(_row(name, view.shape, idx, a, num))
        off += view.size
    if check_inputs:
        idx = _choose(X.size, max_per_tensor, rng)
        num = numeric_gradient(loss, X, idx, eps, order)
        report.checks.append(_row("input", X.shape, idx, dX.reshape(-1)[idx], num))
    net64._drop_caches()
    return report
