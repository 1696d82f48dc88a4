"""Optimisers that update one flat parameter vector in place.

A :class:`talkinghead.nn.Network` keeps all of its parameters in one 1-D
array ``net.flat`` and its gradient in ``net.grad`` (same layout), so an
optimiser here only ever sees two vectors ``w`` and ``g``::

    opt = MomentumSGD(lr=1e-6, momentum=0.9)       # the paper's setting (Section 4)
    E, _ = net.loss_and_grad(xs, ys)
    opt.step(net.flat, net.grad)                   # w <- w + Δw, in place

The maths of each update is a pure function (``momentum_sgd_update``,
``adam_update``, ``clip_by_global_norm``) that works on plain arrays; the
classes only hold the hyper-parameters and the state (velocity, moments,
step count).  ``state_dict()`` returns that state as plain arrays and Python
scalars, which is what goes into a training checkpoint, and
``load_state_dict()`` restores it exactly, so a resumed run continues bit for
bit.

Gradients from ``Network.loss_and_grad`` are *summed* over frames and
sequences (Eq. 10 is a sum), so the learning rate of momentum SGD scales with
the number of frames in a minibatch — that is why the paper's rate is as small
as 1e-6.
"""

from __future__ import annotations

import math

import numpy as np

from talkinghead.errors import NetworkError

__all__ = [
    "Optimizer",
    "MomentumSGD",
    "Adam",
    "momentum_sgd_update",
    "adam_update",
    "clip_by_global_norm",
    "global_norm",
    "make_optimizer",
]


# ---------------------------------------------------------------------------
# Pure update rules
# ---------------------------------------------------------------------------


def global_norm(g: np.ndarray, scratch: np.ndarray | None = None) -> float:
    """Euclidean norm ``||g||_2`` of the whole gradient vector ``g`` (P,), accumulated in float64.

    For float32 ``g`` the squares go into ``scratch`` (an optional (P,) float32 buffer — reusing
    one avoids a multi-megabyte allocation, and its page faults, on every step) and are summed
    in float64.
    """
    g = np.asarray(g).ravel()
    if g.dtype == np.float64:
        return math.sqrt(float(np.dot(g, g)))
    sq = np.square(g, out=scratch)
    return math.sqrt(float(np.add.reduce(sq, dtype=np.float64)))


def clip_by_global_norm(g: np.ndarray, max_norm: float, scratch: np.ndarray | None = None) -> float:
    """Global gradient-norm clipping (Pascanu, Mikolov & Bengio 2013, Algorithm 1), in place.

    If ``||g||_2 > max_norm`` the vector ``g`` (P,) is rescaled to
    ``g * max_norm / ||g||_2``; otherwise it is left alone.  Returns the norm
    *before* clipping (useful for logging and for spotting divergence).
    ``scratch``: see :func:`global_norm`.
    """
    norm = global_norm(g, scratch)
    if max_norm is not None and norm > max_norm and math.isfinite(norm):
        g *= g.dtype.type(max_norm / norm)
    return norm


def momentum_sgd_update(w: np.ndarray, g: np.ndarray, velocity: np.ndarray, lr: float, momentum: float,
                        scratch: np.ndarray | None = None) -> None:
    """One step of Eq. 11 of Fan et al. (2015), in place on ``w`` and ``velocity``.

    ``Δw(r) = m · Δw(r−1) − α · ∂E/∂w(r)`` and ``w(r+1) = w(r) + Δw(r)``,
    with ``α = lr``, ``m = momentum``, ``velocity`` holding ``Δw(r−1)`` on
    entry and ``Δw(r)`` on exit.  ``w``, ``g``, ``velocity`` are (P,) arrays of
    one dtype; ``scratch`` is an optional (P,) buffer to avoid an allocation.
    """
    dt = w.dtype.type
    velocity *= dt(momentum)                       # m Δw(r-1)
    step = np.multiply(g, dt(lr), out=scratch)     # α ∂E/∂w
    velocity -= step                               # Δw(r)
    w += velocity                                  # w <- w + Δw(r)


def adam_update(w: np.ndarray, g: np.ndarray, m: np.ndarray, v: np.ndarray, t: int, lr: float,
                beta1: float, beta2: float, eps: float, scratch: tuple | None = None) -> None:
    """One step of Adam (Kingma & Ba 2015, Algorithm 1), in place on ``w``, ``m``, ``v``.

    ``t`` is the 1-based step number after this update.  With ``g`` the gradient::

        m <- β1 m + (1 − β1) g
        v <- β2 v + (1 − β2) g²
        m̂ = m / (1 − β1^t),  v̂ = v / (1 − β2^t)
        w <- w − lr · m̂ / (√v̂ + ε)

    All arrays are (P,) of one dtype; ``scratch`` is an optional pair of (P,) buffers.
    """
    dt = w.dtype.type
    a, b = scratch if scratch is not None else (np.empty_like(w), np.empty_like(w))
    m *= dt(beta1)
    np.multiply(g, dt(1.0 - beta1), out=a)
    m += a                                          # m = β1 m + (1-β1) g
    v *= dt(beta2)
    np.multiply(g, g, out=a)
    a *= dt(1.0 - beta2)
    v += a                                          # v = β2 v + (1-β2) g²
    np.divide(v, dt(1.0 - beta2 ** t), out=b)       # v̂
    np.sqrt(b, out=b)
    b += dt(eps)                                    # √v̂ + ε
    np.divide(m, dt(1.0 - beta1 ** t), out=a)       # m̂
    a /= b
    a *= dt(lr)
    w -= a


# ---------------------------------------------------------------------------
# Classes: hyper-parameters + state
# ---------------------------------------------------------------------------


class Optimizer:
    """Base class: holds hyper-parameters, lazily allocated state and the step count.

    Subclasses implement :meth:`_update` (the pure rule) and :meth:`_init_state`.
    ``clip_norm`` (None = off) applies :func:`clip_by_global_norm` to the
    gradient before the update (the caller's gradient array is rescaled in place).
    """

    #: the name stored in checkpoints; must match the class
    kind = "Optimizer"
    _hyper: tuple[str, ...] = ()

    def __init__(self, clip_norm: float | None = None):
        if clip_norm is not None and not clip_norm > 0:
            raise NetworkError(f"clip_norm must be positive or None, got {clip_norm!r}")
        self.clip_norm = clip_norm
        self.t = 0
        self.state: dict[str, np.ndarray] = {}
        self.last_grad_norm_: float | None = None
        self._buffers: list[np.ndarray] = []

    def _scratch(self, w: np.ndarray, k: int = 0) -> np.ndarray:
        """Work buffer ``k`` of the shape and dtype of ``w``, allocated once (not part of the state)."""
        while len(self._buffers) <= k:
            self._buffers.append(np.empty_like(w))
        buf = self._buffers[k]
        if buf.shape != w.shape or buf.dtype != w.dtype:
            buf = self._buffers[k] = np.empty_like(w)
        return buf

    # -- the update ---------------------------------------------------------
    def step(self, w: np.ndarray, g: np.ndarray) -> float:
        """Update ``w`` (P,) in place from the gradient ``g`` (P,); returns ``||g||_2`` before clipping.

        Typically ``opt.step(net.flat, net.grad)``.
        """
        if w.ndim != 1 or g.shape != w.shape:
            raise NetworkError(f"optimiser needs 1-D w and g of equal shape, got {w.shape} and {g.shape}")
        if g.dtype != w.dtype:
            raise NetworkError(f"gradient dtype {g.dtype} differs from parameter dtype {w.dtype}")
        if not self.state:
            self.state = self._init_state(w)
        elif self.state[next(iter(self.state))].shape != w.shape:
            raise NetworkError(
                f"optimiser state has {self.state[next(iter(self.state))].size} entries but the parameters "
                f"have {w.size}: one optimiser per network"
            )
        scratch = self._scratch(w) if w.dtype != np.float64 else None
        if self.clip_norm is not None:
            norm = clip_by_global_norm(g, self.clip_norm, scratch)
        else:
            norm = global_norm(g, scratch)
        self.last_grad_norm_ = norm
        self.t += 1
        self._update(w, g)
        return norm

    def _init_state(self, w: np.ndarray) -> dict[str, np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _update(self, w: np.ndarray, g: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- (de)serialisation ----------------------------------------------------
    def get_params(self) -> dict:
        """Hyper-parameters as a JSON-serialisable dict (includes ``kind``)."""
        d = {"kind": self.kind, "clip_norm": self.clip_norm}
        d.update({k: getattr(self, k) for k in self._hyper})
        return d

    def state_dict(self) -> dict:
        """Everything needed to continue exactly: hyper-parameters, step count ``t``
        (Python scalars) and state arrays (copies, keys ``state.<name>``)."""
        d = self.get_params()
        d["t"] = self.t
        for k, a in self.state.items():
            d["state." + k] = a.copy()
        return d

    def load_state_dict(self, d: dict) -> None:
        """Restore from :meth:`state_dict` output (hyper-parameters, ``t`` and state arrays)."""
        if d.get("kind") != self.kind:
            raise NetworkError(f"optimiser state is for {d.get('kind')!r}, not {self.kind!r}")
        self.clip_norm = d.get("clip_norm")
        for k in self._hyper:
            setattr(self, k, d[k])
        self.t = int(d["t"])
        self.state = {k[len("state."):]: np.array(v, copy=True) for k, v in d.items() if k.startswith("state.")}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items() if k != "kind")
        return f"{type(self).__name__}({args})"


class MomentumSGD(Optimizer):
    """Stochastic gradient descent with momentum, exactly Eq. 11 of Fan et al. (2015).

    ``Δw(r) = m Δw(r−1) − α ∂E/∂w``, ``w ← w + Δw(r)``; ``Δw(0) = 0``.
    The paper trains with ``lr = α = 1e-6`` and ``momentum = m = 0.9`` on
    gradients summed over the frames of a minibatch.

    State: ``velocity`` (P,) = ``Δw`` of the last step.
    """

    kind = "MomentumSGD"
    _hyper = ("lr", "momentum")

    def __init__(self, lr: float = 1e-6, momentum: float = 0.9, clip_norm: float | None = None):
        super().__init__(clip_norm)
        if not lr > 0:
            raise NetworkError(f"learning rate must be positive, got {lr!r}")
        if not 0 <= momentum < 1:
            raise NetworkError(f"momentum must be in [0, 1), got {momentum!r}")
        self.lr = float(lr)
        self.momentum = float(momentum)

    def _init_state(self, w):
        return {"velocity": np.zeros_like(w)}

    def _update(self, w, g):
        momentum_sgd_update(w, g, self.state["velocity"], self.lr, self.momentum, scratch=self._scratch(w))


class Adam(Optimizer):
    """Adam (Kingma & Ba 2015, Algorithm 1) — an option beyond the paper.

    State: first and second moment estimates ``m``, ``v`` (P,) and the step count ``t``.
    """

    kind = "Adam"
    _hyper = ("lr", "beta1", "beta2", "eps")

    def __init__(self, lr: float = 1e-3, beta1: float = 0.9, beta2: float = 0.999, eps: float = 1e-8,
                 clip_norm: float | None = None):
        super().__init__(clip_norm)
        if not lr > 0:
            raise NetworkError(f"learning rate must be positive, got {lr!r}")
        for name, b in (("beta1", beta1), ("beta2", beta2)):
            if not 0 <= b < 1:
                raise NetworkError(f"{name} must be in [0, 1), got {b!r}")
        self.lr, self.beta1, self.beta2, self.eps = float(lr), float(beta1), float(beta2), float(eps)

    def _init_state(self, w):
        return {"m": np.zeros_like(w), "v": np.zeros_like(w)}

    def _update(self, w, g):
        adam_update(w, g, self.state["m"], self.state["v"], self.t, self.lr, self.beta1, self.beta2, self.eps,
                    scratch=(self._scratch(w, 0), self._scratch(w, 1)))


_KINDS = {cls.kind: cls for cls in (MomentumSGD, Adam)}


def make_optimizer(params: dict) -> Optimizer:
    """Build an optimiser from :meth:`Optimizer.get_params` / ``state_dict`` output (uses ``kind``)."""
    kind = params.get("kind")
    if kind not in _KINDS:
        raise NetworkError(f"unknown optimiser kind {kind!r}; known: {sorted(_KINDS)}")
    cls = _KINDS[kind]
    kwargs = {k: params[k] for k in cls._hyper if k in params}
    opt = cls(clip_norm=params.get("clip_norm"), **kwargs)
    if "t" in params:
        opt.load_state_dict(params)
    return opt
