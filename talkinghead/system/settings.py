"""The training settings of the system, defined once: :class:`TrainSettings`.

Everything that decides how a network is trained on a corpus (Section 4 and the AAM of Section
3.2) is one field of :class:`TrainSettings`, with its command-line option in the field's
metadata.  From the fields follow:

- :func:`talkinghead.system.training.train` (``train(corpus, out_dir, settings)``);
- ``talkinghead train``'s options (:meth:`TrainSettings.add_arguments`, :meth:`TrainSettings.from_args`),
  and those that ``talkinghead demo`` and ``talkinghead sweep`` share with it;
- the demo's settings (:class:`talkinghead.demo.DemoSettings` holds one);
- the sweep's jobs (:mod:`talkinghead.experiments.sweep`: its grid varies ``topology``,
  ``n_hidden`` and ``seed``, every other non-AAM field is an option of every job);
- ``run.json``'s ``train`` entry (:meth:`TrainSettings.to_dict`, :meth:`TrainSettings.from_dict`;
  run directories written before it existed are read by :meth:`TrainSettings.from_run`).

**Adding a training option** is adding a field here, and nothing else in the wiring:

1. ``name: type = default`` with ``metadata=option("--flag", help, type=..., choices=...)``;
   the default must reproduce what training did before the option existed, because run
   directories and sweeps written before it have no value for it and are read as having the
   default (so they still resume, and compare equal);
2. if the value does not change the trained weights by itself but only through the resolved
   optimiser or the AAM fingerprint (as ``lr`` or ``n_shape``), say ``run_key=False`` in
   :func:`option`; every other field is compared when a run directory is reused, so a rerun
   with another value is refused instead of resuming the old run;
3. an AAM setting says ``aam=True`` (the sweep builds its AAM once, from these);
4. use the value where it acts: :func:`talkinghead.system.training.network_and_trainer` builds the
   network, the optimiser and the trainer of both ``train`` and the sweep from a
   :class:`TrainSettings`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any, Mapping

from talkinghead._cliutil import (count_or_fraction, float_range, int_range, non_negative_float, positive_float,
                                  shape_weight)

__all__ = ["TrainSettings", "option"]


def option(flag: str, help: str, *, type=None, choices=None, metavar: str | None = None, run_key: bool = True,
           aam: bool = False) -> dict:
    """Metadata of a :class:`TrainSettings` field: its command-line ``flag`` and argparse ``help``,
    ``type`` and ``choices``; ``run_key=False`` for a field not compared by itself when a run
    directory is reused (see the module text); ``aam=True`` for a setting of the AAM."""
    return {"flag": flag, "help": help, "type": type, "choices": choices, "metavar": metavar, "run_key": run_key,
            "aam": aam}


@dataclass(frozen=True)
class TrainSettings:
    """How the network of Section 4 (and the AAM it is trained on) is made: one field per option.

    Add a new training option here and only here (see the module text: a default that keeps
    the earlier behaviour, ``run_key`` / ``aam`` in :func:`option`, then use it in
    :func:`~talkinghead.system.training.network_and_trainer`).  The command line of
    ``talkinghead train`` and the shared options of ``demo`` and ``sweep`` are built from these
    fields, ``run.json`` stores them, and the sweep's grid varies them.
    """

    # ------------------------------------------------------------------ the network
    topology: str = field(default="FBB", metadata=option(
        "--topology", "layers from input to output, F and B (default FBB)"))
    n_hidden: int = field(default=128, metadata=option(
        "--hidden", "nodes per layer (per direction for B unless --blstm-nodes total; default 128)",
        type=int_range(1)))
    blstm_nodes: str = field(default="per-direction", metadata=option(
        "--blstm-nodes", "read --hidden for a B layer per direction (default) or as both directions together "
        "(128 = 64 + 64)", choices=("per-direction", "total")))
    chunk: int | None = field(default=None, metadata=option(
        "--chunk", "latency-controlled BLSTM: chunks of this many frames (default: whole utterances)",
        type=int_range(1)))
    lookahead: int = field(default=0, metadata=option(
        "--lookahead", "with --chunk: future frames the reverse direction reads past each chunk (default 0)",
        type=int_range(0)))
    # ------------------------------------------------------------------ what the network reads
    input: str = field(default="labels", metadata=option(
        "--input", "what the network reads: text labels L (the paper; default), acoustic features of the corpus "
        "audio (speech-driven, Fan et al. 2016) or both", choices=("labels", "audio", "both")))
    audio_features: str = field(default="mfcc", metadata=option(
        "--audio-features", "acoustic features for --input audio/both: 13 MFCCs or 26 log-mel energies, + deltas "
        "(default mfcc)", choices=("mfcc", "logmel"), run_key=False))
    audio_order: int = field(default=2, metadata=option(
        "--audio-order", "acoustic features: 0 static only, 1 + deltas, 2 + delta-deltas (default 2); each order "
        "makes a streamed frame wait 2 more frames (80 ms) for the audio after it", type=int_range(0, 2),
        run_key=False))
    audio_norm: str = field(default="none", metadata=option(
        "--audio-norm", "per-utterance normalisation of the acoustic features: none (default) or utterance "
        "(cepstral mean and variance normalisation: another microphone, level or voice reaches the network on "
        "the scale it was trained on)", choices=("none", "utterance"), run_key=False))
    # ------------------------------------------------------------------ the recipe and the optimiser
    recipe: str = field(default="fast", metadata=option(
        "--recipe", "fast (default): Adam on z-scored inputs and targets; paper: Section 5.1, momentum SGD of "
        "Eq. 11 (lr 1e-6, momentum 0.9) on the SSE of the raw appearance vectors, no z-scoring, Gaussian "
        "initial weights", choices=("fast", "paper")))
    optimizer: str | None = field(default=None, metadata=option(
        "--optimizer", "override the recipe's optimiser: adam or sgd = momentum SGD of Eq. 11",
        choices=("adam", "sgd"), run_key=False))
    lr: float | None = field(default=None, metadata=option(
        "--lr", "learning rate (default: the recipe's; 1e-3 adam, 1e-6 sgd)", type=positive_float, run_key=False))
    momentum: float = field(default=0.9, metadata=option(
        "--momentum", "momentum for sgd (default 0.9)",
        type=float_range(0, 1, low_inclusive=True, high_inclusive=False), run_key=False))
    clip_norm: float | None = field(default=None, metadata=option(
        "--clip-norm", "rescale each step's gradient to this global L2 norm when it is larger (default: no "
        "clipping)", type=positive_float, run_key=False))
    # ------------------------------------------------------------------ minibatches and early stopping
    batch_size: int = field(default=8, metadata=option(
        "--batch-size", "whole utterances per minibatch (default 8; gradients summed over its frames)",
        type=int_range(1)))
    epochs: int = field(default=50, metadata=option(
        "--epochs", "maximum number of epochs (default 50)", type=int_range(1), run_key=False))
    patience: int = field(default=8, metadata=option(
        "--patience", "early stopping: stop after this many epochs (R) without an obvious improvement (default 8)",
        type=int_range(1)))
    min_delta: float = field(default=0.0, metadata=option(
        "--min-delta", "relative change of the best validation error that counts as an improvement "
        "(0.01 = 1 %%; default 0: any decrease)", type=non_negative_float))
    targets: str | None = field(default=None, metadata=option(
        "--targets", "scale of the targets trained on: raw V or z-scored per dimension (default: the recipe's, "
        "fast z, paper raw)", choices=("raw", "z"), run_key=False))  # run.json has its effect: normalise_targets
    stop_on: str = field(default="loss", metadata=option(
        "--stop-on", "early stopping watches the validation loss on the scale trained on (loss, default: the "
        "objective being minimised, as every earlier run) or the validation RMSE of raw V, Eq. 18 (rmse: the "
        "reported metric)", choices=("loss", "rmse")))
    seed: int = field(default=0, metadata=option(
        "--seed", "seed of the AAM sample, the initial weights and the minibatch order (default 0)",
        type=int_range(0)))
    # ------------------------------------------------------------------ the AAM (Section 3.2)
    aam_sample: int | None = field(default=20000, metadata=option(
        "--aam-sample", "random training frames for the AAM (default 20000)", type=int_range(1), run_key=False,
        aam=True))
    n_shape: int | float | None = field(default=66, metadata=option(
        "--n-shape", "shape components: count, fraction, all (default 66)", type=count_or_fraction, run_key=False,
        aam=True))
    n_texture: int | float | None = field(default=100, metadata=option(
        "--n-texture", "texture components (default 100)", type=count_or_fraction, run_key=False, aam=True))
    n_appearance: int | float | None = field(default=87, metadata=option(
        "--n-appearance", "appearance components (default 87)", type=count_or_fraction, run_key=False, aam=True))
    shape_weight: Any = field(default="cootes", metadata=option(
        "--shape-weight", "weight of the shape parameters in the AAM's combined PCA (Eq. 6): cootes (default, "
        "sqrt of texture/shape variance), none (Eq. 6 as printed) or a number", type=shape_weight, run_key=False,
        aam=True))

    # ------------------------------------------------------------------ derived values
    @property
    def name(self) -> str:
        """The network's name: ``"FBB-128"``, with the input when it is not the labels
        (``"FBB-128-audio"``) and the chunking of a latency-controlled network (``"-lc20+4"``)."""
        return (f"{self.topology}-{self.n_hidden}" + ("" if self.input == "labels" else f"-{self.input}")
                + ("" if self.chunk is None else f"-lc{self.chunk}+{self.lookahead}"))

    @property
    def audio_feature_settings(self):
        """The :class:`~talkinghead.audio.features.AudioFeatureSettings` of ``audio_features`` for
        an audio or both input; None for labels (the field is then unused)."""
        from talkinghead.audio.features import AudioFeatureSettings

        return None if self.input == "labels" else AudioFeatureSettings(kind=self.audio_features,
                                                                          normalise=self.audio_norm,
                                                                          order=self.audio_order)

    @property
    def aam_params(self) -> dict:
        """The component settings of the AAM (:func:`talkinghead.system.features.build_or_load_aam`),
        with ``shape_weight`` only when it is not the default (so AAMs of earlier runs are reused)."""
        params = {"n_shape": self.n_shape, "n_texture": self.n_texture, "n_appearance": self.n_appearance}
        if self.shape_weight != "cootes":
            params["shape_weight"] = self.shape_weight
        return params

    def run_key(self) -> dict:
        """The fields compared when a run directory is reused (``run_key`` in :func:`option`)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.metadata.get("run_key", True)}

    def replace(self, **changes) -> "TrainSettings":
        """A copy with ``changes`` (field names; an unknown name is a :class:`TypeError` naming the known ones)."""
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise TypeError(f"unknown training setting(s) {unknown}; known: {sorted(self.field_names())}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def field_names(cls, aam: bool | None = None) -> list[str]:
        """The names of the fields, in order; ``aam=True`` / ``False``: only the AAM's / only the others."""
        return [f.name for f in dataclasses.fields(cls) if aam is None or f.metadata.get("aam", False) == aam]

    # ------------------------------------------------------------------ run.json
    def to_dict(self) -> dict:
        """The settings as JSON values (``run.json``'s ``train`` entry)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, d: Mapping) -> "TrainSettings":
        """Settings from :meth:`to_dict`; a field the mapping lacks (written before the field existed)
        takes its default, which keeps the earlier behaviour; an unknown key is a :class:`TypeError`."""
        return cls().replace(**dict(d))

    @classmethod
    def from_run(cls, info: Mapping, aam_spec: Mapping | None = None) -> "TrainSettings":
        """The settings of a run from its ``run.json`` content ``info`` (and, for a run written
        before ``run.json`` held a ``train`` entry, the ``aam.json`` content ``aam_spec`` beside it):
        the ``train`` entry when there is one; otherwise rebuilt from the older ``settings``
        entry, the maximum ``epochs`` and the AAM's recorded sample and parameters."""
        if "train" in info:
            return cls.from_dict(info["train"])
        old = dict(info.get("settings") or {})
        opt = dict(old.get("optimizer") or {})
        kind = {"Adam": "adam", "MomentumSGD": "sgd"}.get(opt.get("kind"))
        recipe = old.get("recipe", "fast")
        default_kind = {"fast": "adam", "paper": "sgd"}.get(recipe)
        d = {k: old[k] for k in ("topology", "n_hidden", "blstm_nodes", "batch_size", "patience", "min_delta", "seed")
             if k in old}
        d.update(recipe=recipe, optimizer=None if kind == default_kind else kind, lr=opt.get("lr"),
                 clip_norm=opt.get("clip_norm"))
        if "momentum" in opt:
            d["momentum"] = opt["momentum"]
        if "epochs" in info:
            d["epochs"] = info["epochs"]
        spec = dict(aam_spec or {})
        params = dict(spec.get("params") or {})
        d.update({k: params[k] for k in ("n_shape", "n_texture", "n_appearance", "shape_weight") if k in params})
        if "sample" in spec:
            d["aam_sample"] = spec["sample"]
        return cls.from_dict(d)

    # ------------------------------------------------------------------ the command line
    @classmethod
    def add_arguments(cls, parser, only=None, exclude=(), defaults: Mapping | None = None) -> None:
        """Add one option per field to ``parser`` (an argparse parser or argument group): every field,
        or those in ``only``, minus ``exclude``.  ``defaults``: ``{field: text}`` shown instead of the
        field's default in the help (for a command with defaults of its own); such options default
        to :data:`argparse.SUPPRESS`, so :meth:`from_args` sees only what was given."""
        for f in dataclasses.fields(cls):
            if (only is not None and f.name not in only) or f.name in exclude:
                continue
            m = f.metadata
            kw = {"dest": f.name, "help": m["help"]}
            if m["type"] is not None:
                kw["type"] = m["type"]
            if m["choices"] is not None:
                kw["choices"] = m["choices"]
            if m["metavar"] is not None:
                kw["metavar"] = m["metavar"]
            if defaults is not None and f.name in defaults:
                kw["default"] = argparse.SUPPRESS
                kw["help"] = _with_default(m["help"], defaults[f.name])
            else:
                kw["default"] = f.default
            parser.add_argument(m["flag"], **kw)

    @classmethod
    def from_args(cls, args, base: "TrainSettings | None" = None) -> "TrainSettings":
        """``base`` (default :class:`TrainSettings`) with every field that ``args`` (parsed by a
        parser given :meth:`add_arguments`) holds."""
        given = {name: getattr(args, name) for name in cls.field_names() if hasattr(args, name)}
        return (base or cls()).replace(**given)


def _with_default(help_text: str, shown: str) -> str:
    """``help_text`` with its ``(default ...)`` replaced by ``(default shown)``, or that appended."""
    import re

    new, n = re.subn(r"\(default[^()]*(?:\([^()]*\)[^()]*)*\)", f"(default {shown})", help_text)
    return new if n else f"{help_text} (default {shown})"
