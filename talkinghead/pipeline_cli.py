"""Deprecated: :mod:`talkinghead.system.cli` (train, synthesize, evaluate) and
:mod:`talkinghead.demo.cli` (demo) in place of ``talkinghead.pipeline_cli``.

The old names resolve here for one release, with a :class:`DeprecationWarning`.
"""

from __future__ import annotations

import importlib
import warnings

#: Old name -> (new module, new name).
MOVED = {
    "OTHER_READINGS": ("talkinghead.system.cli", "OTHER_READINGS"),
    "register": ("talkinghead.pipeline_cli", "_register_both"),
}


def _register_both(subparsers) -> None:
    """``train``, ``synthesize``, ``evaluate`` and ``demo``, as the old ``register`` added them."""
    importlib.import_module("talkinghead.system.cli").register(subparsers)
    importlib.import_module("talkinghead.demo.cli").register(subparsers)


def __getattr__(name: str):
    """Resolve an old name from its new module, with a :class:`DeprecationWarning` (PEP 562)."""
    if name not in MOVED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, new = MOVED[name]
    shown = "talkinghead.system.cli.register and talkinghead.demo.cli.register" if name == "register" \
        else f"{module}.{new}"
    warnings.warn(f"talkinghead.pipeline_cli.{name} is deprecated: use {shown}", DeprecationWarning, stacklevel=2)
    return globals()[new] if module == __name__ else getattr(importlib.import_module(module), new)
