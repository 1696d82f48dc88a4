"""Deprecated: :mod:`talkinghead.system` (and :mod:`talkinghead.demo`) in place of ``talkinghead.pipeline``.

Every name of the old module still resolves here, for one release, with a
:class:`DeprecationWarning` that names its new home::

    from talkinghead.pipeline import train        # DeprecationWarning: use talkinghead.system.train
    from talkinghead.system import train          # the same function

=====================================  ==============================================
old name                               new home
=====================================  ==============================================
``train``, ``TrainResult``,            :mod:`talkinghead.system.training`
``make_optimizer``, ``recipe_*``
``features``, ``open_corpus``,         :mod:`talkinghead.system.features`
``build_or_load_aam``, ``PAPER_AAM``
``load_run``,                          :mod:`talkinghead.system.rundir`
``label_settings_from_meta``
``predict``, ``synthesize``,           :mod:`talkinghead.system.synthesis`
``text_to_alignment``, ...
``evaluate``                           :mod:`talkinghead.system.evaluation`
``demo``, ``DemoSettings``,            :mod:`talkinghead.demo`
``DEMO_TEXT``
=====================================  ==============================================
"""

from __future__ import annotations

import importlib
import warnings

#: Old name -> (new module, new name).
MOVED = {
    "DEMO_TEXT": ("talkinghead.demo.run", "DEMO_TEXT"),
    "DemoSettings": ("talkinghead.demo.run", "DemoSettings"),
    "demo": ("talkinghead.demo.run", "demo"),
    "PAPER_AAM": ("talkinghead.system.features", "PAPER_AAM"),
    "open_corpus": ("talkinghead.system.features", "open_corpus"),
    "features": ("talkinghead.system.features", "features"),
    "build_or_load_aam": ("talkinghead.system.features", "build_or_load_aam"),
    "_aam_with_shape_weight": ("talkinghead.system.features", "aam_with_shape_weight"),
    "_labels_to_log": ("talkinghead.system.features", "labels_to_log"),
    "TrainResult": ("talkinghead.system.training", "TrainResult"),
    "train": ("talkinghead.system.training", "train"),
    "make_optimizer": ("talkinghead.system.training", "make_optimizer"),
    "recipe_optimizer": ("talkinghead.system.training", "recipe_optimizer"),
    "recipe_network_and_trainer": ("talkinghead.system.training", "recipe_network_and_trainer"),
    "load_run": ("talkinghead.system.rundir", "load_run"),
    "label_settings_from_meta": ("talkinghead.system.rundir", "label_settings_from_meta"),
    "_load_aam": ("talkinghead.system.rundir", "load_aam"),
    "_load_model": ("talkinghead.system.rundir", "load_model"),
    "_check_model_aam": ("talkinghead.system.rundir", "check_model_aam"),
    "_output_dir": ("talkinghead.system.rundir", "output_dir"),
    "SynthesisResult": ("talkinghead.system.synthesis", "SynthesisResult"),
    "predict": ("talkinghead.system.synthesis", "predict"),
    "text_to_alignment": ("talkinghead.system.synthesis", "text_to_alignment"),
    "synthesize": ("talkinghead.system.synthesis", "synthesize"),
    "render_comparison": ("talkinghead.system.synthesis", "render_comparison"),
    "background_from_utterance": ("talkinghead.system.synthesis", "background_from_utterance"),
    "evaluate": ("talkinghead.system.evaluation", "evaluate"),
}

__all__ = sorted(n for n in MOVED if not n.startswith("_"))


def __getattr__(name: str):
    """Resolve an old name from its new module, with a :class:`DeprecationWarning` (PEP 562)."""
    if name not in MOVED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, new = MOVED[name]
    warnings.warn(f"talkinghead.pipeline.{name} is deprecated: use {module}.{new}", DeprecationWarning, stacklevel=2)
    return getattr(importlib.import_module(module), new)


def __dir__():
    return sorted([*globals(), *MOVED])
