"""Model files: a trained network, its data normalisation and free metadata, in one ``.npz``.

Format ``talkinghead.nn.model``, version 1 (read with ``allow_pickle=False``):

====================  =====================================================================
array key             content
====================  =====================================================================
``param/<name>``      every tensor of ``net.params`` under its torch-style name, in ``dtype``
``norm/x_mean``       (n_in,) float64 input mean   — only if inputs are normalised
``norm/x_std``        (n_in,) float64 input std    — only if inputs are normalised
``norm/y_mean``       (n_out,) float64 target mean — only if targets are normalised
``norm/y_std``        (n_out,) float64 target std  — only if targets are normalised
``__meta__``          JSON: ``format``, ``version``, ``config`` (``net.config``: topology,
                      sizes, activation, peepholes, dtype), ``dtype``, ``n_params``,
                      ``param_names`` (in order), ``normaliser`` (which parts, ``min_std``),
                      ``meta`` (the caller's own JSON-serialisable dict)
====================  =====================================================================

Parameters are stored by name rather than as the flat vector, so a file stays
readable by anything that knows the torch layout, and a change of the flat
ordering inside the library cannot silently scramble an old file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from talkinghead.errors import ModelFileError, NetworkError, TalkingHeadError
from talkinghead.fileio import load_npz, save_npz
from talkinghead.nn import functional as Fn

__all__ = [
    "MODEL_FORMAT",
    "MODEL_VERSION",
    "Normaliser",
    "Model",
    "save_model",
    "load_model",
    "model_to_arrays",
    "model_from_arrays",
]

MODEL_FORMAT = "talkinghead.nn.model"
MODEL_VERSION = 1


# ---------------------------------------------------------------------------
# Normalisation
# ---------------------------------------------------------------------------


def _concat_frames(seqs, what: str) -> np.ndarray:
    """Stack a list of (T_k, D) arrays into (sum T_k, D) float64, checking they agree on D."""
    if len(seqs) == 0:
        raise NetworkError(f"no {what} sequences to compute normalisation statistics from")
    arrs = Fn.check_sequences(seqs, what=what)
    return np.concatenate(arrs, axis=0).astype(np.float64, copy=False)


def mean_std(frames: np.ndarray, min_std: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-dimension mean and (population) standard deviation of ``frames`` (N, D).

    Dimensions whose std is below ``min_std`` (constant, e.g. a phone that never
    occurs in a one-hot code) get std 1, so they are only centred, never blown up.
    Returns two (D,) float64 arrays.
    """
    mean = frames.mean(axis=0)
    std = frames.std(axis=0)
    std = np.where(std < min_std, 1.0, std)
    return mean, std


class Normaliser:
    """Z-score normalisation of network inputs and/or targets: ``(x − mean) / std``.

    Statistics come from the *training* set only (:meth:`fit`) and are stored in
    the model file, so synthesis applies exactly the same transform.  Learned
    attributes: ``x_mean_``, ``x_std_`` (n_in,), ``y_mean_``, ``y_std_`` (n_out,),
    float64, or ``None`` for a part that is not normalised.
    """

    def __init__(self, inputs: bool = True, targets: bool = True, min_std: float = 1e-6):
        self.inputs = bool(inputs)
        self.targets = bool(targets)
        self.min_std = float(min_std)
        self.x_mean_ = self.x_std_ = self.y_mean_ = self.y_std_ = None

    def fit(self, xs, ys=None) -> "Normaliser":
        """Compute the statistics from lists of (T_k, n_in) inputs and (T_k, n_out) targets."""
        if self.inputs:
            self.x_mean_, self.x_std_ = mean_std(_concat_frames(xs, "input"), self.min_std)
        if self.targets:
            if ys is None:
                raise NetworkError("target normalisation needs the training targets")
            self.y_mean_, self.y_std_ = mean_std(_concat_frames(ys, "target"), self.min_std)
        return self

    @staticmethod
    def _apply(seqs, mean, std, inverse: bool, dtype):
        if mean is None:
            return [np.asarray(s, dtype=dtype) if dtype is not None else np.asarray(s) for s in seqs]
        out = []
        for s in seqs:
            s = np.asarray(s)
            dt = dtype if dtype is not None else (s.dtype if s.dtype.kind == "f" else np.float64)
            r = s * std + mean if inverse else (s - mean) / std
            out.append(r.astype(dt, copy=False))
        return out

    def transform_x(self, xs, dtype=None) -> list[np.ndarray]:
        """Normalise a list of (T_k, n_in) input sequences (identity if inputs are not normalised)."""
        return self._apply(xs, self.x_mean_, self.x_std_, False, dtype)

    def transform_y(self, ys, dtype=None) -> list[np.ndarray]:
        """Normalise a list of (T_k, n_out) target sequences."""
        return self._apply(ys, self.y_mean_, self.y_std_, False, dtype)

    def inverse_y(self, ys, dtype=None) -> list[np.ndarray]:
        """Map normalised (T_k, n_out) network outputs back to target units: ``y·std + mean``."""
        return self._apply(ys, self.y_mean_, self.y_std_, True, dtype)

    # -- storage -------------------------------------------------------------
    def get_params(self) -> dict:
        return {"inputs": self.inputs, "targets": self.targets, "min_std": self.min_std}

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The learned statistics as ``norm/...`` arrays (see the module docstring)."""
        out = {}
        for name in ("x_mean_", "x_std_", "y_mean_", "y_std_"):
            a = getattr(self, name)
            if a is not None:
                out["norm/" + name.rstrip("_")] = np.asarray(a, dtype=np.float64)
        return out

    @classmethod
    def from_arrays(cls, params: dict, arrays: dict) -> "Normaliser":
        self = cls(**params)
        for name in ("x_mean_", "x_std_", "y_mean_", "y_std_"):
            key = "norm/" + name.rstrip("_")
            if key in arrays:
                setattr(self, name, np.asarray(arrays[key], dtype=np.float64))
        return self

    def __repr__(self) -> str:
        return f"Normaliser(inputs={self.inputs}, targets={self.targets}, min_std={self.min_std})"


# ---------------------------------------------------------------------------
# The model object
# ---------------------------------------------------------------------------


@dataclass
class Model:
    """A network with its normaliser and metadata, as :func:`load_model` returns it.

    ``net, normaliser, meta = load_model(path)`` also works (the object unpacks).
    :meth:`predict` is the synthesis-time entry point: it normalises inputs,
    runs the network and maps the outputs back to target units.
    """

    net: object
    normaliser: Normaliser | None = None
    meta: dict = field(default_factory=dict)

    def __iter__(self):
        return iter((self.net, self.normaliser, self.meta))

    def with_chunking(self, chunk: int | None, lookahead: int = 0) -> "Model":
        """The same model run latency-controlled with ``chunk`` / ``lookahead`` frames
        (:meth:`talkinghead.nn.Network.with_chunking`; ``chunk`` None: whole utterances), e.g. a
        network trained on whole utterances, scored as :mod:`talkinghead.stream` would run it."""
        return type(self)(net=self.net.with_chunking(chunk, lookahead), normaliser=self.normaliser, meta=self.meta)

    def predict(self, xs) -> list[np.ndarray]:
        """List of (T_k, n_in) inputs -> list of (T_k, n_out) outputs in target units."""
        dtype = self.net.dtype
        if self.normaliser is None:
            return self.net.predict([np.asarray(x, dtype=dtype) for x in xs])
        ys = self.net.predict(self.normaliser.transform_x(xs, dtype=dtype))
        return self.normaliser.inverse_y(ys, dtype=dtype)


def model_to_arrays(net, normaliser: Normaliser | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and the format-independent metadata that describe ``net`` (+ normaliser).

    Shared by :func:`save_model` and training checkpoints.
    """
    arrays = {"param/" + name: np.array(view, copy=True) for name, view in net.params.items()}
    if normaliser is not None:
        arrays.update(normaliser.to_arrays())
    meta = {
        "config": dict(net.config),
        "dtype": np.dtype(net.dtype).name,
        "n_params": int(net.n_params),
        "param_names": list(net.params.keys()),
        "normaliser": None if normaliser is None else normaliser.get_params(),
    }
    return arrays, meta


def model_from_arrays(arrays: dict, meta: dict, path) -> tuple[object, Normaliser | None]:
    """Rebuild ``(net, normaliser)`` from :func:`model_to_arrays` output, checking every tensor.

    Any inconsistency raises :class:`ModelFileError` naming ``path``.
    """
    from talkinghead.nn import Network  # late: nn-core's module, and avoids an import cycle

    try:
        cfg = meta["config"]
        names = list(meta["param_names"])
        dtype = np.dtype(meta["dtype"])
    except (KeyError, TypeError) as exc:
        raise ModelFileError(f"metadata lacks {exc} (config, param_names, dtype)", path) from exc
    try:
        net = Network.from_config(cfg, seed=0)
    except (TalkingHeadError, KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"cannot build the network described in the file ({exc})", path) from exc
    if np.dtype(net.dtype) != dtype:
        net = net.astype(dtype)
    if list(net.params.keys()) != names:
        raise ModelFileError(
            f"parameter names in the file {names} do not match the network {list(net.params.keys())}", path
        )
    for name, view in net.params.items():
        key = "param/" + name
        if key not in arrays:
            raise ModelFileError(f"parameter {name!r} missing", path)
        a = arrays[key]
        if a.shape != view.shape:
            raise ModelFileError(f"parameter {name!r} has shape {a.shape}, expected {view.shape}", path)
        if a.dtype != dtype:
            raise ModelFileError(f"parameter {name!r} has dtype {a.dtype}, expected {dtype}", path)
        view[...] = a
    normaliser = None
    if meta.get("normaliser") is not None:
        try:
            normaliser = Normaliser.from_arrays(meta["normaliser"], arrays)
        except TypeError as exc:
            raise ModelFileError(f"bad normaliser description ({exc})", path) from exc
        for part, n in (("x", int(cfg["n_in"])), ("y", int(cfg["n_out"]))):
            on = normaliser.inputs if part == "x" else normaliser.targets
            for stat in ("mean", "std"):
                a = getattr(normaliser, f"{part}_{stat}_")
                if on and (a is None or a.shape != (n,)):
                    raise ModelFileError(f"normalisation array norm/{part}_{stat} missing or not of shape ({n},)", path)
    return net, normaliser


def save_model(path, net, normaliser: Normaliser | None = None, meta: dict | None = None) -> Path:
    """Write ``net`` (+ its normaliser and the caller's JSON-serialisable ``meta``) to ``path`` atomically.

    Returns the path.  Read it back with :func:`load_model`.
    """
    path = Path(path)
    arrays, m = model_to_arrays(net, normaliser)
    m.update({"format": MODEL_FORMAT, "version": MODEL_VERSION, "meta": dict(meta or {})})
    try:
        save_npz(path, arrays, m)
    except TypeError as exc:  # meta not JSON-serialisable
        raise ModelFileError(f"model metadata is not JSON-serialisable ({exc})", path) from exc
    return path


def load_model(path) -> Model:
    """Read a file written by :func:`save_model`; returns a :class:`Model` (unpacks to ``net, normaliser, meta``).

    A missing, truncated, foreign (other ``format``), unknown-version or
    internally inconsistent file raises :class:`ModelFileError` naming it.
    """
    arrays, meta = load_npz(path, MODEL_FORMAT, (MODEL_VERSION,))
    extra = meta.get("meta")
    if extra is not None and not isinstance(extra, dict):
        raise ModelFileError(f"metadata entry 'meta' is a {type(extra).__name__}, expected an object", path)
    try:
        net, normaliser = model_from_arrays(arrays, meta, path)
    except ModelFileError:
        raise
    except (TalkingHeadError, TypeError, ValueError, KeyError, AttributeError, IndexError, OverflowError) as exc:
        # a hand-edited entry of a type the checks above did not foresee (e.g. config.n_in a list)
        raise ModelFileError(f"inconsistent metadata ({type(exc).__name__}: {str(exc)[:120]})", path) from exc
    return Model(net=net, normaliser=normaliser, meta=dict(extra or {}))
