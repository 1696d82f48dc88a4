"""Training of the system (Section 4): the network of a corpus, written to a run directory.

:func:`train` builds (or reuses) the lower-face AAM on the training split, extracts L/V
(:mod:`talkinghead.system.features`), trains a network (default FBB-128, recipe ``fast`` or
``paper``, :mod:`talkinghead.nn.recipe`) with early stopping on the validation split and writes
the run directory described in :mod:`talkinghead.system.rundir`.  Training resumes from its last
checkpoint (a finished run is "resumed" in no time).  What it trains is a
:class:`~talkinghead.system.settings.TrainSettings`; :func:`network_and_trainer` is the set-up it
shares with the sweep (:mod:`talkinghead.experiments.sweep`).
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from talkinghead.errors import AAMError, CorpusError, FileFormatError, TrainingError
from talkinghead.fileio import write_json
from talkinghead.outputs import directory_lock, refuse_symlinks_leaving
from talkinghead.system.features import build_or_load_aam, network_inputs, open_corpus
from talkinghead.system.rundir import load_aam, output_dir
from talkinghead.system.settings import TrainSettings

log = logging.getLogger(__name__)

__all__ = ["TrainResult", "TrainSettings", "make_optimizer", "network_and_trainer", "recipe_network_and_trainer",
           "recipe_optimizer", "resolve", "settings_of_run", "train"]


def make_optimizer(optimizer="adam", lr: float | None = None, momentum: float = 0.9, clip_norm=None):
    """An optimiser from a name: ``"sgd"`` — momentum SGD of Eq. 11 (default ``lr`` 1e-6, the
    paper's, with gradients summed over frames) — or ``"adam"`` (Kingma & Ba 2015; default
    ``lr`` 1e-3).  An :class:`~talkinghead.nn.optim.Optimizer` instance is returned as is."""
    from talkinghead.nn.optim import Adam, MomentumSGD, Optimizer

    if isinstance(optimizer, Optimizer):
        return optimizer
    name = str(optimizer).lower()
    if name in ("sgd", "momentum", "momentum_sgd"):
        return MomentumSGD(lr=1e-6 if lr is None else lr, momentum=momentum, clip_norm=clip_norm)
    if name == "adam":
        return Adam(lr=1e-3 if lr is None else lr, clip_norm=clip_norm)
    raise ValueError(f"unknown optimizer {optimizer!r} (use 'sgd' or 'adam')")


@dataclass
class TrainResult:
    """What :func:`train` produced: file paths, the per-epoch history and a few numbers."""

    out_dir: Path
    model_path: Path
    aam_path: Path
    history_path: Path
    history: list = field(default_factory=list)
    best_epoch: int = 0
    n_epochs: int = 0
    stopped_early: bool = False
    n_train: int = 0
    n_valid: int = 0
    seconds: float = 0.0
    name: str = ""
    n_params: int = 0
    recipe: dict = field(default_factory=dict)


def _run_settings(settings: TrainSettings, opt, labels_key, aam_fp, rec: Mapping) -> dict:
    """What decides a run's weights, compared when a run directory is reused: the fields of
    :meth:`TrainSettings.run_key`, the resolved optimiser and recipe, the labels, the AAM and
    the acoustic features (None for label input)."""
    audio = settings.audio_feature_settings
    return json.loads(json.dumps({
        **settings.run_key(), "optimizer": opt.get_params(), "labels": labels_key, "aam_fingerprint": aam_fp,
        "normalise_inputs": rec["normalise_inputs"], "normalise_targets": rec["normalise_targets"],
        "init_std": rec["init_std"], "min_delta": float(settings.min_delta),
        "audio_features": None if audio is None else audio.to_dict()}))


#: What a training run writes in its directory (and ``--overwrite`` may replace).
RUN_ENTRIES = ("aam.npz", "aam.json", "model.npz", "run.json", "train")

#: Values of the resolved settings added after run.json existed, as runs written before them were
#: trained (a field of :class:`TrainSettings` missing from an older run.json takes its default).
_LEGACY_SETTINGS = {"normalise_inputs": True, "normalise_targets": True, "init_std": None, "audio_features": None}


def _stored_settings(old: Mapping) -> dict:
    """The ``settings`` entry of an existing run.json with what an older version did not record
    filled in: the defaults of :class:`TrainSettings` fields and :data:`_LEGACY_SETTINGS`."""
    return {**TrainSettings().run_key(), **_LEGACY_SETTINGS, **json.loads(json.dumps(dict(old)))}


def train(corpus, out_dir, settings: TrainSettings | None = None, *, aam=None, labels=None, resume: bool = True,
          overwrite: bool = False, progress: bool = True, **changes) -> TrainResult:
    """Train the talking-head network of Section 4 on a corpus; write the run to ``out_dir``.

    ``settings`` (:class:`~talkinghead.system.settings.TrainSettings`, default its defaults, with
    any field given by name in ``changes``: ``train(c, out, topology="FB")``) says everything
    about how:

    1. the AAM (``aam``: a built AAM or its file; None builds one on the training split with the
       settings' ``n_shape`` / ``n_texture`` / ``n_appearance`` — default the paper's 66/100/87 —
       and ``shape_weight`` (Eq. 6, :class:`talkinghead.aam.AAM`) from ``aam_sample`` random
       frames, or reuses ``out_dir/aam.npz`` built with the same settings);
    2. L and V of the training and validation splits (:func:`~talkinghead.system.features.features`,
       cached; ``labels``: a :class:`~talkinghead.corpus.features.LabelSettings`, default the
       corpus phone set);
    3. the network, optimiser and trainer of :func:`network_and_trainer`: ``topology`` with
       ``n_hidden`` nodes per layer read as ``blstm_nodes``, the ``recipe``
       (:mod:`talkinghead.nn.recipe`: ``"fast"``, Adam on z-scored inputs and targets, or
       ``"paper"``, Section 5.1's momentum SGD on the raw appearance vectors) with
       ``optimizer`` / ``lr`` / ``momentum`` / ``clip_norm`` overriding it, minibatches of
       ``batch_size`` whole utterances, at most ``epochs`` epochs, early stopping once
       ``patience`` epochs in a row (the paper's R) have not lowered the best validation error by
       more than the relative ``min_delta``;
    4. ``out_dir/model.npz`` with the best weights, and ``run.json``: the settings
       (:meth:`TrainSettings.to_dict`, under ``train``), what decides the weights (under
       ``settings``), the recipe and every value it implies, the layer sizes and parameter count.

    ``chunk`` / ``lookahead`` (frames): a latency-controlled network (Zhang et al. 2016,
    :class:`talkinghead.nn.Network`), the chunking stored in the model for streaming.  ``input``:
    what the network reads, ``labels`` (the paper), ``audio`` (acoustic features of the corpus
    recordings, ``audio_features`` ``mfcc`` or ``logmel`` with deltas; Fan et al., MTAP 2016) or
    ``both``; recorded in the model metadata.

    ``resume`` continues an interrupted run from its checkpoint; a run directory trained with
    other settings is refused unless ``overwrite``.
    """
    from talkinghead.audio.inputs import check_input_kind
    from talkinghead.nn import Network
    from talkinghead.nn.functional import check_chunking
    from talkinghead.nn.recipe import hidden_sizes

    s = (settings or TrainSettings()).replace(**changes)
    t0 = time.perf_counter()
    c = open_corpus(corpus)
    _check_trainable(c)
    rec, opt = resolve(s)  # a bad recipe or optimiser fails now
    sizes = hidden_sizes(s.topology, s.n_hidden, s.blstm_nodes)
    _check_network_fits(s.topology, sizes)
    if s.lookahead and s.chunk is None:
        raise TrainingError("lookahead needs a chunk (--lookahead needs --chunk: without one the network reads whole "
                            "utterances)")
    check_chunking(s.chunk, s.lookahead)
    check_input_kind(s.input)
    Network.from_topology(s.topology, 1, sizes, 1)  # a bad topology / size fails now, not after the features
    if not (float(s.min_delta) >= 0):
        raise TrainingError(f"min_delta is a relative change and must be >= 0, got {s.min_delta!r}")
    out = output_dir(out_dir)
    with directory_lock(out, "run"):  # one writer per run directory: two trainings would mix their files
        return _train_locked(c, out, t0, s, rec, opt, sizes, aam, labels, resume, overwrite, progress)


def _check_trainable(c) -> None:
    """A corpus with no utterances, or none in its training split, is one line before any work."""
    sizes = {k: len(c.split(k)) for k in ("train", "valid", "test")}
    if len(c) == 0:
        raise CorpusError("the corpus has no utterances: nothing to train on", c.root)
    if sizes["train"] == 0:
        raise CorpusError(f"the training split is empty ({len(c)} utterances: train 0, valid {sizes['valid']}, "
                          f"test {sizes['test']}); draw a new split with 'talkinghead corpus resplit "
                          f"{c.root} --seed N'", c.root)


def _train_locked(c, out, t0, s: TrainSettings, rec, opt, sizes, aam, labels, resume, overwrite,
                  progress) -> TrainResult:
    """:func:`train` from step 1 on, holding the run directory's lock."""
    from talkinghead.audio.inputs import input_meta
    from talkinghead.corpus.features import LabelSettings, aam_fingerprint

    # a run is written only inside its own tree (docs/formats.md): no link of its files leaving it
    refuse_symlinks_leaving(out, RUN_ENTRIES, "run")

    aam_path = out / "aam.npz"
    if aam is None:
        aam_obj = build_or_load_aam(c, aam_path, s.aam_sample, s.aam_params, s.seed, progress)
    else:
        aam_obj = load_aam(aam)
        if s.shape_weight != "cootes" and aam_obj.shape_weight != s.shape_weight:
            raise AAMError(f"the AAM given was built with shape_weight={aam_obj.shape_weight!r}, not "
                           f"{s.shape_weight!r}: build it again or leave shape_weight out")
        if not aam_path.exists() or aam_fingerprint(load_aam(aam_path)) != aam_fingerprint(aam_obj):
            aam_obj.save(aam_path)
    labels = labels or LabelSettings(phone_set=c.phone_set)
    run_settings = _run_settings(s, opt, labels.key(c.fps), aam_fingerprint(aam_obj), rec)
    run_path = out / "run.json"
    ckpt_dir = out / "train"
    if run_path.exists():
        old = json.loads(run_path.read_text(encoding="utf-8")).get("settings")
        if isinstance(old, dict):
            old = _stored_settings(old)
        if old != run_settings:
            if not overwrite:
                raise TrainingError(
                    f"{out} holds a run trained with other settings ({_diff(old, run_settings)}); "
                    "use another output directory or --overwrite")
            log.info("overwriting the run in %s", out)
            shutil.rmtree(ckpt_dir, ignore_errors=True)
            (out / "model.npz").unlink(missing_ok=True)
    elif overwrite:
        shutil.rmtree(ckpt_dir, ignore_errors=True)

    audio = s.audio_feature_settings
    _, trL, trV = network_inputs(c, aam_obj, "train", labels, s.input, audio, progress)
    _, vaL, vaV = network_inputs(c, aam_obj, "valid", labels, s.input, audio, progress)
    if not trL:
        raise CorpusError("the training split is empty", c.root)
    if not vaL:
        log.warning("the validation split is empty: early stopping watches the training loss")
        vaL = vaV = None
    net, trainer = network_and_trainer(s, trL[0].shape[1], trV[0].shape[1], ckpt_dir, progress)
    recipe_record = _recipe_record(rec, opt, s.batch_size, s.patience, s.min_delta, s.epochs)
    network_record = {"name": s.name, "topology": s.topology, "nodes": s.n_hidden, "blstm_nodes": s.blstm_nodes,
                      "cells_per_direction": sizes, "n_params": net.n_params}
    log.info("%s (%s nodes, cells per layer %s): %d parameters; recipe %s (%s, lr %g)", s.name, s.blstm_nodes,
             sizes, net.n_params, rec["recipe"], rec["optimizer"], rec["lr"])
    write_json(run_path, {"train": s.to_dict(), "settings": run_settings, "epochs": s.epochs,
                          "corpus": str(Path(c.root).resolve()),
                          "recipe": recipe_record, "network": network_record,
                          "aam": {"shape_weight": aam_obj.shape_weight, "r": aam_obj.shape_weight_,
                                  "n_shape": aam_obj.n_shape_, "n_texture": aam_obj.n_texture_,
                                  "n_appearance": aam_obj.n_appearance_}})
    trainer.fit(net, trL, trV, vaL, vaV, resume=resume)
    meta = {"pipeline": {"name": s.name, "corpus": str(Path(c.root).resolve()), "aam_file": "aam.npz",
                         "aam_fingerprint": aam_fingerprint(aam_obj), "labels": labels.key(c.fps), "fps": c.fps,
                         "settings": run_settings, "train_ids": list(c.manifest["split"]["train"]),
                         "split": {k: list(c.manifest["split"][k]) for k in ("train", "valid", "test")},
                         **input_meta(s.input, audio)}}
    model_path = trainer.save_model(out / "model.npz", meta=meta)
    res = TrainResult(out_dir=out, model_path=Path(model_path), aam_path=aam_path,
                      history_path=ckpt_dir / "history.json", history=list(trainer.history_),
                      best_epoch=trainer.best_epoch_, n_epochs=trainer.n_epochs_,
                      stopped_early=trainer.stopped_early_, n_train=len(trL), n_valid=len(vaL or []),
                      seconds=time.perf_counter() - t0, name=s.name, n_params=net.n_params,
                      recipe=recipe_record)
    log.info("trained %s: best epoch %d of %d in %.1f s", s.name, res.best_epoch, res.n_epochs, res.seconds)
    return res


def settings_of_run(run_dir) -> TrainSettings:
    """The :class:`TrainSettings` a run directory was trained with, from its ``run.json`` (and,
    for a run written before ``run.json`` held them, its ``aam.json``): :meth:`TrainSettings.from_run`."""
    run_dir = Path(run_dir)
    path = run_dir / "run.json"
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(f"not a readable run.json ({exc})", path) from exc
    spec = None
    if "train" not in info and (run_dir / "aam.json").exists():
        spec = json.loads((run_dir / "aam.json").read_text(encoding="utf-8"))
    return TrainSettings.from_run(info, spec)


def resolve(settings: TrainSettings) -> tuple[dict, object]:
    """``(recipe, optimiser)``: every value the settings' recipe implies with their ``optimizer`` /
    ``lr`` / ``momentum`` overriding it (:func:`talkinghead.nn.recipe.resolve_recipe`), and the
    :class:`~talkinghead.nn.optim.Optimizer` they make (with ``clip_norm``)."""
    from talkinghead.nn.recipe import resolve_recipe

    rec = resolve_recipe(settings.recipe, settings.optimizer, settings.lr, settings.momentum)
    if settings.targets is not None:  # raw V (the metric's scale) or z-scored, over the recipe's choice
        rec = {**rec, "normalise_targets": settings.targets == "z"}
    return rec, recipe_optimizer(rec, settings.momentum, clip_norm=settings.clip_norm)


def network_and_trainer(settings: TrainSettings, n_in: int, n_out: int, checkpoint_dir=None, progress: bool = False):
    """``(Network, Trainer)`` of Section 4 as ``settings`` say: the network ``topology`` with
    ``n_hidden`` read as ``blstm_nodes`` (:func:`talkinghead.nn.recipe.hidden_sizes`) on ``n_in``
    inputs (3K+3) and ``n_out`` outputs (n_a), the recipe's initial weights and z-scoring, the
    optimiser of :func:`resolve`, minibatches, epochs and early stopping.  Shared by :func:`train`
    and the sweep (:mod:`talkinghead.experiments.sweep`), so a new field of
    :class:`TrainSettings` reaches both once it is used here."""
    from talkinghead.nn.recipe import hidden_sizes

    rec, opt = resolve(settings)
    sizes = hidden_sizes(settings.topology, settings.n_hidden, settings.blstm_nodes)
    return recipe_network_and_trainer(rec, opt, settings.topology, sizes, n_in, n_out, settings.seed,
                                      settings.batch_size, settings.epochs, settings.patience, settings.min_delta,
                                      checkpoint_dir, progress, chunk=settings.chunk, lookahead=settings.lookahead,
                                      stop_on=settings.stop_on)


def recipe_optimizer(rec: Mapping, momentum: float = 0.9, optimizer=None, clip_norm: float | None = None):
    """The optimiser of a resolved recipe (:func:`talkinghead.nn.recipe.resolve_recipe`): its
    optimiser name and lr, its momentum or else ``momentum``, gradients clipped to the global
    norm ``clip_norm`` (None: not clipped); an ``optimizer`` instance wins."""
    return make_optimizer(optimizer if optimizer is not None else rec["optimizer"], rec["lr"],
                          rec["momentum"] if rec["momentum"] is not None else momentum, clip_norm)


def recipe_network_and_trainer(rec: Mapping, opt, topology: str, sizes, n_in: int, n_out: int, seed: int,
                               batch_size: int, epochs: int, patience: int, min_delta: float,
                               checkpoint_dir=None, progress: bool = False, chunk: int | None = None,
                               lookahead: int = 0, stop_on: str = "loss"):
    """``(Network, Trainer)`` of Section 4 as a resolved recipe sets them up: initial weights
    (``init_std``), z-scoring of inputs / targets, early stopping after ``patience`` epochs
    without a relative improvement above ``min_delta``.  Shared by :func:`train` and the sweep.
    ``chunk`` / ``lookahead``: a latency-controlled network (:class:`talkinghead.nn.Network`)."""
    from talkinghead.nn import Network
    from talkinghead.nn.train import Trainer

    net = Network.from_topology(topology, n_in=n_in, n_hidden=sizes, n_out=n_out, seed=seed,
                                init_std=rec["init_std"], chunk=chunk, lookahead=lookahead)
    trainer = Trainer(opt, batch_size=batch_size, max_epochs=epochs, patience=patience, seed=seed,
                      normalise_inputs=rec["normalise_inputs"], normalise_targets=rec["normalise_targets"],
                      min_delta=min_delta, relative_delta=True, checkpoint_dir=checkpoint_dir, progress=progress,
                      stop_on=stop_on)
    return net, trainer


def _recipe_record(rec: Mapping, opt, batch_size: int, patience: int, min_delta: float, epochs: int) -> dict:
    """What run.json says about how the network was trained: the recipe and every value it implies."""
    return {"name": rec["recipe"], "optimizer": opt.get_params(), "normalise_inputs": rec["normalise_inputs"],
            "normalise_targets": rec["normalise_targets"],
            "init": {"kind": rec["init"], "std": rec["init_std"] if rec["init_std"] is not None else "1/sqrt(fan_in)",
                     "biases": 0.0},
            "loss": rec["loss"], "gradients": rec["gradients"],
            "batch_size": {"utterances": batch_size}, "max_epochs": epochs,
            "early_stopping": {"patience": patience, "min_delta": float(min_delta), "min_delta_mode": "relative",
                               "watches": "validation error ½‖v̂ − v‖² per frame, in the units trained on"}}


def _check_network_fits(topology: str, n_hidden) -> None:
    """Refuse, before any allocation, a network whose weights, gradients and optimiser state
    (five float32 copies) exceed the memory available (Linux ``MemAvailable``; elsewhere unchecked)."""
    from talkinghead.nn.recipe import count_params

    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            avail = next(int(ln.split()[1]) * 1024 for ln in fh if ln.startswith("MemAvailable:"))
    except (OSError, StopIteration, ValueError, IndexError):
        return
    try:
        need = 5 * 4 * count_params(topology, n_hidden)
    except (TypeError, ValueError):
        return  # a malformed topology / size: Network.from_topology names the problem
    if need > avail:
        raise TrainingError(f"a {topology}-{n_hidden} network needs about {need / 2**30:.1f} GiB (weights, gradients "
                            f"and optimiser state) but {avail / 2**30:.1f} GiB of memory is available: use a smaller "
                            "--hidden")


def _diff(old, new) -> str:
    if not isinstance(old, dict):
        return "unreadable run.json"
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != json.loads(json.dumps(new.get(k))))
    return ", ".join(f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in keys[:4])

