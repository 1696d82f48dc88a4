"""Exact export to and import from torch (optional dependency, imported lazily).

:func:`to_torch` builds a ``torch.nn.Module`` that computes the same function as a
:class:`~talkinghead.nn.Network` on time-major input ``(T, B, D)``; :func:`from_torch` turns such a
module back into a Network.  The module's ``state_dict`` uses the *same names* as ``net.params``
(``layers.{i}.weight``, ``layers.{i}.weight_ih_l0``, ``..._reverse``), because its layers sit in an
``nn.ModuleList`` called ``layers`` holding ``nn.Linear`` (F and output layers) and ``nn.LSTM``
(B: ``bidirectional=True``; L: one direction) modules.

Layout differences, and how they are bridged:

* torch has two biases per direction, ``bias_ih_l0`` and ``bias_hh_l0``, which are simply added.
  Export writes our ``bias_l0`` to ``bias_ih_l0`` and zeros to ``bias_hh_l0``; import sums them.
* torch's LSTM has no peepholes: export refuses a network whose peephole weights are non-zero
  (:class:`NetworkError`); a network with all-zero peepholes exports as the plain LSTM it computes.
* Masks: ``module(X, lengths)`` packs the batch (``pack_padded_sequence``, unsorted) for every
  LSTM layer — torch's reverse direction then also starts at each sequence's own end — and zeros
  the outputs on padded frames, as :meth:`Network.forward` does.
* Gates are ordered i, f, g, o in both.
"""

from __future__ import annotations

import numpy as np

from talkinghead.errors import MissingDependencyError, NetworkError

__all__ = ["to_torch", "from_torch", "import_torch"]


def import_torch():
    """Import torch or raise :class:`MissingDependencyError` with the install hint."""
    try:
        import torch
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependencyError("torch", "torch interoperability (talkinghead.nn.interop)",
                                     'pip install "talkinghead[torch]"  (or: pip install torch)') from exc
    return torch


def _module_class():
    torch = import_torch()
    nn = torch.nn

    class TorchNetwork(nn.Module):
        """torch twin of a talkinghead Network; ``forward(X (T, B, D), lengths=None) -> (T, B, n_out)``."""

        def __init__(self, config: dict):
            super().__init__()
            self.th_config = dict(config)
            acts = {"tanh": torch.tanh, "sigmoid": torch.sigmoid, "relu": torch.relu, "identity": lambda x: x}
            self._act = acts[config["activation"]]
            layers = []
            d = config["n_in"]
            for letter, h in zip(config["topology"], config["n_hidden"]):
                if letter == "F":
                    layers.append(nn.Linear(d, h))
                    d = h
                else:
                    layers.append(nn.LSTM(d, h, num_layers=1, bidirectional=(letter == "B")))
                    d = h * (2 if letter == "B" else 1)
            layers.append(nn.Linear(d, config["n_out"]))
            self.layers = nn.ModuleList(layers)

        def forward(self, X, lengths=None):
            T = X.shape[0]
            mask = None
            if lengths is not None:
                lengths = torch.as_tensor(lengths, dtype=torch.int64, device="cpu")
                mask = (torch.arange(T)[:, None] < lengths[None, :]).to(X.dtype)[..., None]   # (T, B, 1)
            H = X
            for letter, layer in zip(self.th_config["topology"] + "O", self.layers):
                if letter == "F":
                    H = self._act(layer(H))
                elif letter == "O":
                    H = layer(H)
                elif lengths is None:
                    H, _ = layer(H)
                else:
                    packed = nn.utils.rnn.pack_padded_sequence(H, lengths, enforce_sorted=False)
                    out, _ = layer(packed)
                    H, _ = nn.utils.rnn.pad_packed_sequence(out, total_length=T)
            if mask is not None:
                H = H * mask
            return H

    return TorchNetwork


_CLASS = None


def _torch_network_class():
    global _CLASS
    if _CLASS is None:
        _CLASS = _module_class()
    return _CLASS


def _torch_name(name: str, letter: str) -> list[str]:
    """Our parameter name -> the torch parameter name(s) it maps to."""
    if letter in "BL" and "bias_l0" in name:
        return [name.replace("bias_l0", "bias_ih_l0"), name.replace("bias_l0", "bias_hh_l0")]
    return [name]


def to_torch(net):
    """A ``torch.nn.Module`` computing the same function as ``net`` (same dtype, weights copied).

    Raises :class:`NetworkError` if ``net`` has non-zero peephole weights (torch has none).
    """
    torch = import_torch()
    peep = [n for n in net.params if "weight_c" in n.rsplit(".", 1)[-1]]
    nonzero = [n for n in peep if np.any(net.params[n] != 0)]
    if nonzero:
        raise NetworkError(f"torch.nn.LSTM has no peepholes; these are non-zero and cannot be exported: {nonzero}")
    cfg = dict(net.config)
    module = _torch_network_class()(cfg)
    module = module.to(getattr(torch, np.dtype(net.dtype).name))
    letters = cfg["topology"] + "O"
    state = {}
    for name, value in net.params.items():
        if name in peep:
            continue
        i = int(name.split(".")[1])
        t_names = _torch_name(name, letters[i])
        state[t_names[0]] = torch.from_numpy(np.array(value, copy=True))
        if len(t_names) == 2:
            state[t_names[1]] = torch.zeros(value.shape, dtype=state[t_names[0]].dtype)
    module.load_state_dict(state, strict=True)
    return module


def from_torch(module, dtype=None):
    """The :class:`Network` equivalent of a module made by :func:`to_torch` (possibly trained in
    torch since).  ``bias_l0 = bias_ih_l0 + bias_hh_l0``; peepholes (if the config has them) are zero.
    ``dtype`` defaults to the module's parameter dtype."""
    import_torch()
    from talkinghead.nn.network import Network

    cfg = getattr(module, "th_config", None)
    if cfg is None:
        raise NetworkError("from_torch needs a module made by talkinghead.nn.interop.to_torch "
                           f"(with a 'th_config'); got {type(module).__name__}")
    sd = {k: v.detach().cpu().numpy() for k, v in module.state_dict().items()}
    if dtype is None:
        dtype = next(iter(sd.values())).dtype
    net = Network.from_config(dict(cfg, dtype=np.dtype(dtype).name), seed=0)
    letters = cfg["topology"] + "O"
    used = set()
    for name, view in net.params.items():
        if "weight_c" in name.rsplit(".", 1)[-1]:
            view[...] = 0.0
            continue
        t_names = _torch_name(name, letters[int(name.split(".")[1])])
        missing = [t for t in t_names if t not in sd]
        if missing:
            raise NetworkError(f"torch module lacks parameter(s) {missing}")
        value = sum(sd[t].astype(np.float64) for t in t_names)
        if value.shape != view.shape:
            raise NetworkError(f"torch parameter {t_names[0]} has shape {value.shape}; expected {view.shape}")
        view[...] = value
        used.update(t_names)
    extra = sorted(set(sd) - used)
    if extra:
        raise NetworkError(f"torch module has parameters this network does not: {extra}")
    return net
