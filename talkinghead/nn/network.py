"""The deep (B)LSTM regression network of Section 4: a topology string of F / B / L layers plus a
linear output layer, with every parameter in one flat vector.

>>> import numpy as np
>>> from talkinghead.nn import Network
>>> net = Network.from_topology("FBB", n_in=123, n_hidden=128, n_out=87, seed=0)
>>> [y.shape for y in net.predict([np.zeros((5, 123)), np.zeros((3, 123))])]
[(5, 87), (3, 87)]

``net.flat`` holds all parameters, ``net.params`` maps torch-style names
(``layers.{i}.weight``, ``layers.{i}.weight_ih_l0``, ...) to views into it, and ``net.grad`` /
``net.grads`` are the same for the gradient, so an optimiser updates one array in place.
"""

from __future__ import annotations

import logging
from collections import OrderedDict

import numpy as np

from talkinghead.errors import NetworkError
from talkinghead.nn import functional as Fn
from talkinghead.nn.layers import BLSTM, LSTM, Dense, Linear
from talkinghead.nn.loss import sse_and_grad

__all__ = ["Network", "TOPOLOGY_LETTERS"]

log = logging.getLogger(__name__)

#: topology letter -> layer kind
TOPOLOGY_LETTERS = {"F": "feed-forward (Dense)", "B": "bidirectional LSTM", "L": "unidirectional LSTM"}

_DTYPES = {"float32": np.float32, "float64": np.float64}


def _parse_dtype(dtype) -> np.dtype:
    dt = np.dtype(dtype)
    if dt.name not in _DTYPES:
        raise NetworkError(f"network dtype must be float32 or float64, got {dt.name}")
    return dt


class Network:
    """A stack of layers read from input to output, e.g. ``"FBB"``, then a linear output layer.

    Parameters
    ----------
    topology : str over {F, B, L}; F = Dense (``activation``), B = BLSTM (``n_hidden`` per
        direction, output 2·n_hidden), L = one forward LSTM.
    n_in, n_out : input and output sizes (3K+3 labels -> AAM appearance vector).
    n_hidden : int, or one int per layer of ``topology``.
    seed : seeds the Gaussian initialisation (:meth:`Layer.init_params`).
    dtype : float32 (training) or float64 (gradient checks).
    peepholes : diagonal peephole weights in every LSTM (Graves 2012); zero at initialisation.
    activation : of the F layers: tanh (default), sigmoid, relu or identity.
    init_std : None for σ = 1/sqrt(fan_in) per weight matrix, or one σ for all weights.
    chunk, lookahead : None (default) reads the whole utterance; an int N runs every recurrent
        layer latency-controlled (Zhang et al. 2016): chunks of N frames, the forward direction
        carrying its state across chunks, the reverse direction starting fresh at the end of each
        chunk plus ``lookahead`` L frames; the whole stack then sees at most L future frames.
        Training and synthesis both run this way (:func:`functional.chunk_segments`).
    """

    def __init__(self, topology: str, n_in: int, n_hidden, n_out: int, *, seed: int = 0, dtype=np.float32,
                 peepholes: bool = False, activation: str = "tanh", init_std: float | None = None,
                 chunk: int | None = None, lookahead: int = 0):
        if not isinstance(topology, str) or not topology:
            raise NetworkError(f"topology must be a non-empty string over {sorted(TOPOLOGY_LETTERS)}, "
                               f"got {topology!r}")
        bad = sorted(set(topology) - set(TOPOLOGY_LETTERS))
        if bad:
            raise NetworkError(f"topology {topology!r} has unknown letter(s) {bad}; known: {TOPOLOGY_LETTERS}")
        if np.ndim(n_hidden) == 0:
            hidden = [int(n_hidden)] * len(topology)
        else:
            hidden = [int(h) for h in n_hidden]
            if len(hidden) != len(topology):
                raise NetworkError(f"n_hidden has {len(hidden)} entries but topology {topology!r} "
                                   f"has {len(topology)} layers")
        for name, v in [("n_in", n_in), ("n_out", n_out)] + [(f"n_hidden[{k}]", h) for k, h in enumerate(hidden)]:
            if int(v) < 1:
                raise NetworkError(f"{name} must be a positive integer, got {v!r}")
        Fn.check_activation(activation)
        if init_std is not None and not float(init_std) > 0:
            raise NetworkError(f"init_std must be positive or None, got {init_std!r}")
        self.topology = topology
        self.n_in, self.n_out, self.n_hidden = int(n_in), int(n_out), hidden
        self.seed = seed
        self.dtype = _parse_dtype(dtype)
        self.peepholes, self.activation = bool(peepholes), activation
        self.init_std = None if init_std is None else float(init_std)
        self.chunk, self.lookahead = Fn.check_chunking(chunk, lookahead)

        self.layers = []
        d = self.n_in
        for letter, h in zip(topology, hidden):
            if letter == "F":
                layer = Dense(d, h, activation)
            elif letter == "B":
                layer = BLSTM(d, h, peepholes=self.peepholes)
            else:
                layer = LSTM(d, h, peepholes=self.peepholes)
            self.layers.append(layer)
            d = layer.n_out
        self.layers.append(Linear(d, self.n_out))

        n = sum(layer.n_params for layer in self.layers)
        self.flat = np.zeros(n, dtype=self.dtype)
        self.grad = np.zeros(n, dtype=self.dtype)
        self.params: OrderedDict[str, np.ndarray] = OrderedDict()
        self.grads: OrderedDict[str, np.ndarray] = OrderedDict()
        off = 0
        for i, layer in enumerate(self.layers):
            k = layer.n_params
            layer.bind(self.flat[off : off + k], self.grad[off : off + k])
            for name in layer.params:
                self.params[f"layers.{i}.{name}"] = layer.params[name]
                self.grads[f"layers.{i}.{name}"] = layer.grads[name]
            off += k
        rng = np.random.default_rng(seed)
        for layer in self.layers:
            layer.init_params(rng, self.init_std)
        for layer in self.layers:           # scratch arrays reused from call to call (see forward)
            layer.use_workspace(True)
        self._ws = Fn.Workspace()           # padded minibatch and loss gradient of loss_and_grad
        self._mask = None

    # ----------------------------------------------------------------------------- construction
    @classmethod
    def from_topology(cls, topology: str, n_in: int, n_hidden, n_out: int, seed: int = 0, dtype=np.float32,
                      peepholes: bool = False, activation: str = "tanh", init_std: float | None = None,
                      chunk: int | None = None, lookahead: int = 0) -> "Network":
        """Build a network from a topology string such as ``"FBB"`` (see the class docstring)."""
        return cls(topology, n_in, n_hidden, n_out, seed=seed, dtype=dtype, peepholes=peepholes,
                   activation=activation, init_std=init_std, chunk=chunk, lookahead=lookahead)

    @property
    def config(self) -> dict:
        """JSON-serialisable architecture: enough for :meth:`from_config` to rebuild it (``chunk``
        and ``lookahead`` appear only for a latency-controlled network, so the configs of
        whole-utterance networks are as they always were)."""
        cfg = {"topology": self.topology, "n_in": self.n_in, "n_hidden": list(self.n_hidden),
               "n_out": self.n_out, "activation": self.activation, "peepholes": self.peepholes,
               "dtype": self.dtype.name, "init_std": self.init_std}
        if self.chunk is not None:
            cfg.update(chunk=self.chunk, lookahead=self.lookahead)
        return cfg

    @classmethod
    def from_config(cls, cfg: dict, seed: int = 0) -> "Network":
        """The architecture described by ``cfg`` (a :attr:`config`), weights initialised from ``seed``."""
        if not isinstance(cfg, dict):
            raise NetworkError(f"network config must be a dict, got {type(cfg).__name__}")
        missing = [k for k in ("topology", "n_in", "n_hidden", "n_out") if k not in cfg]
        if missing:
            raise NetworkError(f"network config lacks {missing}")
        known = {"topology", "n_in", "n_hidden", "n_out", "activation", "peepholes", "dtype", "init_std",
                 "chunk", "lookahead"}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise NetworkError(f"network config has unknown keys {unknown}")
        return cls(cfg["topology"], cfg["n_in"], cfg["n_hidden"], cfg["n_out"], seed=seed,
                   dtype=cfg.get("dtype", "float32"), peepholes=cfg.get("peepholes", False),
                   activation=cfg.get("activation", "tanh"), init_std=cfg.get("init_std"),
                   chunk=cfg.get("chunk"), lookahead=cfg.get("lookahead", 0))

    @property
    def n_params(self) -> int:
        return int(self.flat.size)

    def with_chunking(self, chunk: int | None, lookahead: int = 0) -> "Network":
        """A copy with the same weights that runs with another chunk / lookahead (e.g. a network
        trained on whole utterances, run latency-controlled)."""
        net = type(self).from_config(dict(self.config, chunk=chunk, lookahead=lookahead), seed=0)
        net.flat[...] = self.flat
        return net

    def astype(self, dtype) -> "Network":
        """A copy of this network (same weights, cast) in ``dtype``."""
        cfg = dict(self.config, dtype=_parse_dtype(dtype).name)
        net = type(self).from_config(cfg, seed=0)
        net.flat[...] = self.flat
        return net

    def copy(self) -> "Network":
        """An independent copy with the same weights and dtype."""
        return self.astype(self.dtype)

    def __repr__(self) -> str:
        sizes = ",".join(str(h) for h in self.n_hidden)
        lc = "" if self.chunk is None else f", chunk={self.chunk}, lookahead={self.lookahead}"
        return (f"Network({self.topology!r}, n_in={self.n_in}, n_hidden=[{sizes}], n_out={self.n_out}, "
                f"dtype={self.dtype.name}, peepholes={self.peepholes}{lc}, n_params={self.n_params})")

    # ----------------------------------------------------------------------------- time-major core
    def forward(self, X: np.ndarray, mask=None) -> np.ndarray:
        """``X (T, B, n_in)``, ``mask (T, B)`` bool/0-1 (None: all real) -> ``Y (T, B, n_out)``,
        zero on padded frames.  Caches what :meth:`backward` needs."""
        return self._forward(X, mask).copy()    # the output layer's result lives in its work space

    def _checked_input(self, X, mask) -> tuple[np.ndarray, np.ndarray, bool]:
        """Validate ``X (T, B, n_in)`` and cast it to the network's dtype; the mask as a
        ``(T, B)`` 0/1 array of that dtype, and whether every frame is real."""
        X = np.asarray(X)
        if X.ndim != 3 or X.shape[2] != self.n_in:
            raise NetworkError(f"network input must have shape (T, B, {self.n_in}); got {X.shape}")
        if X.dtype != self.dtype:
            X = X.astype(self.dtype)
        m = Fn.check_mask(mask, X.shape[0], X.shape[1], self.dtype)
        return X, m, bool(m.all())

    def _forward(self, X: np.ndarray, mask=None) -> np.ndarray:
        """:meth:`forward` returning the output layer's work-space array itself (no copy): valid
        until the next forward; for :meth:`loss_and_grad`."""
        H, m, full = self._checked_input(X, mask)
        if self.chunk is not None:
            return self._forward_chunked(H, m, full, infer=False)
        for layer in self.layers:
            H = layer.forward(H, None if full else m)
        if not full:
            H *= m[..., None]
        self._mask = (m, full)
        return H

    def _forward_chunked(self, X, m, full, infer: bool) -> np.ndarray:
        """The latency-controlled pass: ``X (T, B, n_in)`` cut into segments (chunk + lookahead,
        :func:`functional.chunk_segments`), every layer run on them (the recurrent ones
        latency-controlled), the first N frames of each segment put back in time order."""
        T, B = X.shape[:2]
        S, sm = Fn.chunk_segments(X, m, self.chunk, self.lookahead)
        smask = None if sm.all() else sm
        for layer in self.layers:
            seg = {"segments": (self.chunk, B)} if isinstance(layer, (BLSTM, LSTM)) else {}
            S = layer.infer(S, smask, **seg) if infer else layer.forward(S, smask, **seg)
        Y = Fn.unchunk(S, self.chunk, T, B)
        if not full:
            Y *= m[..., None]
        if not infer:
            self._mask = (m, full)
            self._segments = (sm, T, B)
        return Y

    def infer(self, X: np.ndarray, mask=None) -> np.ndarray:
        """The output of :meth:`forward` (same shapes and masking) computed by the layers'
        cache-free synthesis kernels (:meth:`Layer.infer`); nothing is kept for :meth:`backward`."""
        H, m, full = self._checked_input(X, mask)
        if self.chunk is not None:
            return self._forward_chunked(H, m, full, infer=True)
        for layer in self.layers:
            H = layer.infer(H, None if full else m)
        if not full:
            H *= m[..., None]
        return H

    def backward(self, dY: np.ndarray, need_input_grad: bool = True) -> np.ndarray | None:
        """Back-propagate ``dY = ∂E/∂Y (T, B, n_out)`` after :meth:`forward`: fills :attr:`grad`
        (overwriting it) and returns ``∂E/∂X (T, B, n_in)`` (None with ``need_input_grad=False``,
        which saves the first layer's input-gradient GEMM during training)."""
        return self._backward(dY, need_input_grad, consume=False)

    def _backward(self, dY, need_input_grad: bool, consume: bool) -> np.ndarray | None:
        """:meth:`backward`; with ``consume=True`` the layers may use their caches up
        (:meth:`Layer.backward`; no second backward without a new forward; for :meth:`loss_and_grad`)."""
        if self._mask is None:
            raise NetworkError("Network.backward called before forward")
        m, full = self._mask
        dY = np.asarray(dY, dtype=self.dtype)
        if dY.shape != m.shape + (self.n_out,):
            raise NetworkError(f"output gradient must have shape {m.shape + (self.n_out,)}; got {dY.shape}")
        if not full:
            dY = dY * m[..., None]
        if self.chunk is not None:          # back through unchunk: no error on lookahead rows
            dY = Fn.unchunk_adjoint(dY, self.chunk, self.lookahead)
        for k in range(len(self.layers) - 1, -1, -1):
            dY = self.layers[k].backward(dY, need_dX=(k > 0 or need_input_grad), consume=consume)
        if dY is not None and self.chunk is not None:
            sm, T, B = self._segments       # back through chunk_segments: a sum over segments
            return Fn.chunk_segments_adjoint(dY, sm, self.chunk, T, B)
        if dY is not None and len(self.layers) > 1:
            dY = dY.copy()                  # the first layer's dX lives in its work space
        return dY

    # ----------------------------------------------------------------------------- streaming
    def stream_segment(self, X: np.ndarray, n_frames: int, state=None):
        """One step of streaming synthesis with a latency-controlled network (B = 1).

        ``X (n + L', n_in)``: ``n_frames`` new chunk frames followed by the L' <= L lookahead frames
        that have arrived (fewer only at the end of the input); ``state``: what the previous call
        returned (None at the start).  Returns ``(Y (n_frames, n_out), state)``: exactly the rows
        the whole-utterance pass (:meth:`infer`) gives those frames."""
        if self.chunk is None:
            raise NetworkError("stream_segment needs a latency-controlled network (chunk is None)")
        X = np.asarray(X, dtype=self.dtype)
        if X.ndim != 2 or X.shape[1] != self.n_in or not 1 <= n_frames <= X.shape[0]:
            raise NetworkError(f"stream segment must be (n + L', {self.n_in}) with n >= 1; got {X.shape}, n={n_frames}")
        H = X[:, None, :]
        new_state = []
        for k, layer in enumerate(self.layers):
            if isinstance(layer, (BLSTM, LSTM)):
                H, st = layer.infer_segment(H, n_frames, None if state is None else state[k])
            else:
                H, st = layer.infer(H, None), None
            new_state.append(st)
        return H[:n_frames, 0].copy(), new_state

    # ----------------------------------------------------------------------------- list API
    def predict(self, X, batch_size: int = 16):
        """Synthesis: one ``(T, n_in)`` label array -> one ``(T, n_out)`` array, or a list of
        ``(T_k, n_in)`` sequences -> a list of ``(T_k, n_out)`` outputs.

        Sequences are sorted by length and padded in batches of ``batch_size`` (less padding, bounded
        memory); results come back in the input order and do not depend on the batching."""
        if isinstance(X, np.ndarray) and X.ndim == 2:
            return self.predict([X], batch_size)[0]
        xs = Fn.check_sequences(X, self.n_in, "input")
        if int(batch_size) < 1:
            raise NetworkError(f"batch_size must be a positive integer, got {batch_size!r}")
        order = sorted(range(len(xs)), key=lambda k: xs[k].shape[0])
        out: list = [None] * len(xs)
        for start in range(0, len(xs), int(batch_size)):
            idx = order[start : start + int(batch_size)]
            Xb, mask = Fn.pad_batch([xs[k] for k in idx], dtype=self.dtype)
            Y = self.infer(Xb, mask)
            for k, y in zip(idx, Fn.unpad(Y, mask)):
                out[k] = y
        return out

    def loss_and_grad(self, list_of_X, list_of_Y) -> tuple[float, dict]:
        """E = ½ Σ over real frames ||ŷ − v||² (Eq. 10) on one minibatch of whole sequences, and its
        gradient, **summed** over frames and sequences (not averaged).

        Returns ``(E, grads)``: ``grads`` maps the names of :attr:`params` to the caller's own
        arrays (views into one fresh copy of :attr:`grad`), so a later call does not change them;
        :attr:`grad` / :attr:`grads` hold the same values until the next call."""
        xs = Fn.check_sequences(list_of_X, self.n_in, "input")
        ys = Fn.check_sequences(list_of_Y, self.n_out, "target")
        if len(xs) != len(ys):
            raise NetworkError(f"{len(xs)} input sequences but {len(ys)} target sequences")
        for k, (x, y) in enumerate(zip(xs, ys)):
            if x.shape[0] != y.shape[0]:
                raise NetworkError(f"sequence {k}: input has {x.shape[0]} frames, target {y.shape[0]}")
        X, mask = Fn.pad_batch(xs, dtype=self.dtype, ws=self._ws, name="X")
        Yt, _ = Fn.pad_batch(ys, dtype=self.dtype, ws=self._ws, name="Y")
        Yhat = self._forward(X, mask)
        E, dY = sse_and_grad(Yhat, Yt, mask, out=self._ws.get("dY", Yhat.shape, Yhat.dtype))
        self._backward(dY, need_input_grad=False, consume=True)
        self._drop_caches()
        return E, self._grads_copy()

    def _grads_copy(self) -> "OrderedDict[str, np.ndarray]":
        """:attr:`grads` as views into one new copy of :attr:`grad` (one memcpy of the vector)."""
        flat = self.grad.copy()
        out: OrderedDict[str, np.ndarray] = OrderedDict()
        off = 0
        for name, g in self.grads.items():
            out[name] = flat[off : off + g.size].reshape(g.shape)
            off += g.size
        return out

    def _drop_caches(self) -> None:
        for layer in self.layers:
            layer._cache = None
        self._mask = None
