"""Layer objects: thin wrappers that own named parameter/gradient views and call :mod:`functional`.

A layer declares its parameters with :meth:`Layer.param_specs` (ordered ``(name, shape)`` pairs,
torch names), is *bound* to a 1-D slice of the network's flat parameter vector and the matching
slice of the flat gradient vector (:meth:`Layer.bind`), and then runs ``forward(X, mask)`` /
``backward(dY)`` on time-major batches, writing its gradients into the bound views.

=========  ====================  ===========================================================
letter     class                 parameters (torch names, gates ordered i, f, g, o)
=========  ====================  ===========================================================
``F``      :class:`Dense`        ``weight (H, D)``, ``bias (H,)``
``L``      :class:`LSTM`         ``weight_ih_l0 (4H, D)``, ``weight_hh_l0 (4H, H)``, ``bias_l0 (4H,)``
``B``      :class:`BLSTM`        the same for the forward direction and with suffix ``_reverse``
(output)   :class:`Linear`       ``weight (n_out, H)``, ``bias (n_out,)`` — identity, Eq. 12
=========  ====================  ===========================================================

With ``peepholes=True`` an LSTM direction also has ``weight_ci_l0, weight_cf_l0, weight_co_l0 (H,)``.
A BLSTM orders its tensors by kind (``weight_ih_l0, weight_ih_l0_reverse, weight_hh_l0, ...``)
so that the two directions of each kind are adjacent in the flat vector and the stacked
``(2, 4H, D)`` / ``(2, 4H, H)`` arrays the fused kernels use are free views, not copies.
"""

from __future__ import annotations

import math

import numpy as np

from talkinghead.errors import NetworkError
from talkinghead.nn import functional as Fn

__all__ = ["Layer", "Dense", "Linear", "LSTM", "BLSTM"]


class Layer:
    """Base class.  Subclasses set ``n_in``, ``n_out`` and implement the four methods below."""

    n_in: int
    n_out: int
    letter: str = "?"

    def param_specs(self) -> list[tuple[str, tuple[int, ...]]]:
        """Ordered ``(name, shape)`` of the layer's parameters."""
        raise NotImplementedError

    @property
    def n_params(self) -> int:
        return sum(math.prod(shape) for _, shape in self.param_specs())

    def bind(self, flat: np.ndarray | None = None, grad: np.ndarray | None = None, dtype=np.float64) -> None:
        """Attach the layer to 1-D parameter and gradient slices of length ``n_params``
        (allocated here when omitted).  Creates ``self.params`` / ``self.grads``: name -> view."""
        n = self.n_params
        flat = np.zeros(n, dtype=dtype) if flat is None else flat
        grad = np.zeros(n, dtype=flat.dtype) if grad is None else grad
        if flat.shape != (n,) or grad.shape != (n,):
            raise NetworkError(f"{type(self).__name__} needs parameter slices of length {n}")
        self.flat, self.grad = flat, grad
        self.params, self.grads = {}, {}
        off = 0
        for name, shape in self.param_specs():
            size = math.prod(shape)
            self.params[name] = flat[off : off + size].reshape(shape)
            self.grads[name] = grad[off : off + size].reshape(shape)
            off += size
        self._cache = None
        self._ws = None

    def use_workspace(self, on: bool = True) -> None:
        """Keep scratch arrays between calls (:class:`functional.Workspace`): repeated passes then
        allocate nothing.  The layer's outputs then live in the work space too and are
        overwritten by its next forward/backward, so :class:`Network` turns this on for its hidden
        layers only, whose outputs never escape."""
        self._ws = Fn.Workspace() if on else None

    def init_params(self, rng: np.random.Generator, std: float | None = None) -> None:
        """Gaussian initialisation (the paper: "Gaussian initial weights"): every weight matrix
        ~ N(0, σ²) with σ = ``std`` or, by default, 1/sqrt(fan_in) of that matrix (fan_in = its
        number of columns); biases and peepholes start at zero.  Draws in float64 from ``rng`` in
        parameter order, so nets of different dtypes built from one seed hold the same weights."""
        for name, shape in self.param_specs():
            view = self.params[name]
            if len(shape) == 2:
                sigma = (1.0 / math.sqrt(shape[1])) if std is None else float(std)
                view[...] = rng.standard_normal(shape) * sigma
            else:
                view[...] = 0.0

    def forward(self, X: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        raise NotImplementedError

    def infer(self, X: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        """Forward pass for synthesis: the output of :meth:`forward` in a fresh array (never the
        work space), and nothing is cached."""
        raise NotImplementedError

    def backward(self, dY: np.ndarray, need_dX: bool = True, consume: bool = False) -> np.ndarray | None:
        """Write the parameter gradients into :attr:`grads`; return ∂E/∂X (None if not ``need_dX``).

        ``consume=True`` allows the layer to use its forward cache up as work space (the recurrent
        layers write BPTT's errors over it); the cache is then dropped, so a second backward without
        a new forward raises.  Layers with nothing to gain ignore it."""
        raise NotImplementedError

    def _need_cache(self):
        if self._cache is None:
            raise NetworkError(f"{type(self).__name__}.backward called before forward")
        return self._cache


class Dense(Layer):
    """Feed-forward layer y = f(W x + b) on every frame (topology letter F; tanh by default)."""

    letter = "F"

    def __init__(self, n_in: int, n_out: int, activation: str = "tanh"):
        self.n_in, self.n_out, self.activation = int(n_in), int(n_out), Fn.check_activation(activation)

    def param_specs(self):
        return [("weight", (self.n_out, self.n_in)), ("bias", (self.n_out,))]

    def forward(self, X, mask=None):
        """``X (T, B, D)`` -> ``(T, B, H)``; padded frames are computed too (they carry no error)."""
        Y, self._cache = Fn.dense_forward(X, self.params, self.activation, ws=self._ws)
        return Y

    def infer(self, X, mask=None):
        return Fn.dense_forward(X, self.params, self.activation)[0]

    def backward(self, dY, need_dX=True, consume=False):
        dX, _ = Fn.dense_backward(dY, self._need_cache(), out=self.grads, need_dX=need_dX, ws=self._ws)
        return dX


class Linear(Dense):
    """The linear output layer ŷ = W h + b of Eq. 12 (a :class:`Dense` with identity activation)."""

    letter = "O"

    def __init__(self, n_in: int, n_out: int):
        super().__init__(n_in, n_out, activation="identity")


def _lstm_specs(n_in: int, H: int, peepholes: bool, suffixes: tuple[str, ...]):
    specs = [(f"weight_ih_l0{s}", (4 * H, n_in)) for s in suffixes]
    specs += [(f"weight_hh_l0{s}", (4 * H, H)) for s in suffixes]
    specs += [(f"bias_l0{s}", (4 * H,)) for s in suffixes]
    if peepholes:
        specs += [(f"weight_c{g}_l0{s}", (H,)) for s in suffixes for g in "ifo"]
    return specs


class _LSTMBase(Layer):
    """Shared parts of :class:`LSTM` and :class:`BLSTM` (K = 1 or 2 directions, stacked views)."""

    _suffixes: tuple[str, ...] = ("",)
    _reverse: tuple[bool, ...] = (False,)

    def __init__(self, n_in: int, n_hidden: int, peepholes: bool = False):
        if n_hidden < 1 or n_in < 1:
            raise NetworkError(f"LSTM sizes must be positive, got n_in={n_in}, n_hidden={n_hidden}")
        self.n_in, self.n_hidden, self.peepholes = int(n_in), int(n_hidden), bool(peepholes)
        self.n_out = self.n_hidden * len(self._suffixes)

    def param_specs(self):
        return _lstm_specs(self.n_in, self.n_hidden, self.peepholes, self._suffixes)

    def bind(self, flat=None, grad=None, dtype=np.float64):
        super().bind(flat, grad, dtype)
        K, H, D = len(self._suffixes), self.n_hidden, self.n_in
        # stacked views over the layer's slice: param_specs puts the K directions of each kind
        # next to each other, so (K*4H, D), (K, 4H, H), (K*4H,) and (K, 3, H) are plain reshapes
        def stacked(vec):
            n_ih, n_hh, n_b = K * 4 * H * D, K * 4 * H * H, K * 4 * H
            d = {
                "weight_ih": vec[:n_ih].reshape(K * 4 * H, D),
                "weight_hh": vec[n_ih : n_ih + n_hh].reshape(K, 4 * H, H),
                "bias": vec[n_ih + n_hh : n_ih + n_hh + n_b],
            }
            if self.peepholes:
                d["peephole"] = vec[n_ih + n_hh + n_b :].reshape(K, 3, H)
            return d

        self._p, self._g = stacked(self.flat), stacked(self.grad)

    def forward(self, X, mask=None, segments=None):
        """``X (T, B, D)``, ``mask (T, B)`` -> ``(T, B, K·H)`` (zero on padded frames).

        ``segments=(N, B)``: X is a segmented batch ``(N+L, C*B, D)`` of chunk N and B sequences
        (:func:`functional.chunk_segments`) and the layer runs latency-controlled
        (:func:`functional.lc_lstm_forward`, Zhang et al. 2016)."""
        p = self._p
        if segments is not None:
            if self._ws is not None and getattr(self, "_lc_ws", None) is None:
                self._lc_ws = {}
            Y, cache = Fn.lc_lstm_forward(X, mask, p["weight_ih"], p["weight_hh"], p["bias"], p.get("peephole"),
                                          self._reverse, chunk=segments[0], n_seq=segments[1],
                                          ws=getattr(self, "_lc_ws", None) if self._ws is not None else None)
            self._cache = ("lc", cache)
            return Y
        Y, self._cache = Fn.stacked_lstm_forward(X, mask, p["weight_ih"], p["weight_hh"], p["bias"],
                                                 p.get("peephole"), self._reverse, ws=self._ws)
        return Y

    def infer_segment(self, S, n_frames: int, state=None):
        """One segment of a stream (the latency-controlled layer with B = 1 and one chunk):
        ``S (n+L', 1, D)``, its first ``n_frames`` the chunk, the rest lookahead; ``state``: what
        the previous call returned (None: the start of the utterance).  Returns ``Y (n+L', 1, K·H)``
        and the state after the chunk's frames."""
        p = self._p
        kept = getattr(self, "_infer_kept", None)
        if kept is None or not np.array_equal(kept[0], self.flat):
            kept = (self.flat.copy(), {})
            self._infer_kept = kept
        return Fn.lc_lstm_infer_segment(S, p["weight_ih"], p["weight_hh"], p["bias"], p.get("peephole"),
                                        self._reverse, chunk=n_frames, state=state, prepared=kept[1])

    def infer(self, X, mask=None, segments=None):
        """Synthesis pass: :func:`functional.stacked_lstm_infer` (no cache, fewest numpy calls per step);
        with ``segments`` the latency-controlled pass of :meth:`forward` (its cache dropped).

        The kernel's reordered, pre-scaled weights are kept between calls together with a copy of
        the parameters they were made from, and rebuilt when the parameters differ (an exact
        comparison, ~10x cheaper than the rebuild), so training in between is safe."""
        p = self._p
        if segments is not None:
            return Fn.lc_lstm_forward(X, mask, p["weight_ih"], p["weight_hh"], p["bias"], p.get("peephole"),
                                      self._reverse, chunk=segments[0], n_seq=segments[1])[0]
        kept = getattr(self, "_infer_kept", None)
        if kept is None or not np.array_equal(kept[0], self.flat):
            kept = (self.flat.copy(), {})
            self._infer_kept = kept
        return Fn.stacked_lstm_infer(X, mask, p["weight_ih"], p["weight_hh"], p["bias"], p.get("peephole"),
                                     self._reverse, prepared=kept[1], ws=self._ws)

    def backward(self, dY, need_dX=True, consume=False):
        """See :meth:`Layer.backward`.  ``consume=True`` lets BPTT write δz over the cached gates
        instead of into a second array (faster; :meth:`Network.loss_and_grad` does this)."""
        g = self._g
        cache = self._need_cache()
        if consume:
            self._cache = None
        if isinstance(cache, tuple) and cache[0] == "lc":
            dX, _, _, _, dpeep = Fn.lc_lstm_backward(dY, cache[1], out=g, need_dX=need_dX)
            if self.peepholes:
                np.copyto(g["peephole"], dpeep)
            return dX
        dX, dW_ih, dW_hh, db, dpeep = Fn.stacked_lstm_backward(dY, cache, out=g, need_dX=need_dX, ws=self._ws,
                                                               consume=consume)
        if self.peepholes:
            np.copyto(g["peephole"], dpeep)
        return dX


class LSTM(_LSTMBase):
    """One LSTM direction (topology letter L), equations (L1)-(L7) of ``docs/nn.md``."""

    letter = "L"

    def __init__(self, n_in: int, n_hidden: int, peepholes: bool = False, reverse: bool = False):
        super().__init__(n_in, n_hidden, peepholes)
        self._reverse = (bool(reverse),)
        if reverse:
            self._suffixes = ("_reverse",)


class BLSTM(_LSTMBase):
    """Bidirectional LSTM (topology letter B): output concat(h_fwd, h_bwd), ``n_hidden`` per direction.
    The two directions are stepped together by the fused kernel of :func:`functional.blstm_forward`."""

    letter = "B"
    _suffixes = ("", "_reverse")
    _reverse = (False, True)
