"""The system of Fan et al. (2015), Sections 2–5, end to end: the steps the CLI and notebooks share.

Each step is one function built on the public APIs of the other areas:

==================  ===========================================================================
:func:`features`    L ``(T, 3K+3)`` and V ``(T, n_a)`` per utterance of a corpus split (Section 3),
                    through :class:`talkinghead.corpus.features.FeatureExtractor` and its cache
:func:`train`       build (or reuse) the lower-face AAM on the training split, extract L/V, train
                    a network (default FBB-128, recipe ``fast`` or ``paper``) with early stopping
                    on the validation split (Section 4); writes ``aam.npz``, ``model.npz``,
                    ``train/history.json``
:func:`synthesize`  text -> Festival TTS -> alignment -> L -> V̂ -> rendered video with the TTS
                    audio (Section 2); or an alignment (natural speech) with its own audio
:func:`evaluate`    the metrics of Table 3 (Eqs. 16–19, :mod:`talkinghead.evaluate`) on a split,
                    for the network and for frame-wise baselines
:func:`demo`        all of it on the built-in synthetic speaker (``talkinghead demo``)
==================  ===========================================================================

A training run directory (``out_dir`` of :func:`train`) holds::

    aam.npz            the AAM the targets V were computed with (talkinghead.aam v1)
    aam.json           how it was built (corpus, sample, parameters): reused when they match
    model.npz          the trained network + normaliser (talkinghead.nn.model v1); its
                       metadata ``pipeline`` entry records the AAM fingerprint, the label
                       settings, the frame rate and the training settings
    run.json           the training settings (a rerun with other settings is refused), the
                       recipe and every value it implies, the layer sizes and parameter count
    train/             checkpoint.npz, history.json, history.csv (talkinghead.nn.train)

Every step is resumable where that is cheap: the features are cached beside the corpus, the
AAM is reused when its settings match, and training resumes from its last checkpoint (a
finished run is "resumed" in no time).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from talkinghead.errors import AAMError, CorpusError, FileFormatError, ModelFileError, TrainingError
from talkinghead.fileio import write_json

log = logging.getLogger(__name__)

__all__ = [
    "DEMO_TEXT",
    "DemoSettings",
    "SynthesisResult",
    "TrainResult",
    "background_from_utterance",
    "demo",
    "evaluate",
    "features",
    "label_settings_from_meta",
    "load_run",
    "make_optimizer",
    "open_corpus",
    "predict",
    "render_comparison",
    "synthesize",
    "text_to_alignment",
    "train",
]

#: AAM settings of the paper (Section 5.1): 66 / 100 / 87 components, 20,000 training frames.
PAPER_AAM = {"n_shape": 66, "n_texture": 100, "n_appearance": 87}
#: The sentence of the text-driven demo (``tts.mp4``).
DEMO_TEXT = "Hello. I am a talking head, driven by a deep bidirectional long short-term memory network."


# ----------------------------------------------------------------------------- small helpers

def open_corpus(corpus, validate: str = "fast"):
    """A :class:`talkinghead.corpus.format.Corpus` from a path (validated) or an opened corpus."""
    from talkinghead.corpus.format import Corpus

    return corpus if isinstance(corpus, Corpus) else Corpus.open(corpus, validate=validate)


def _load_aam(aam):
    from talkinghead.aam import AAM

    return aam if isinstance(aam, AAM) else AAM.load(aam)


def _load_model(model):
    """A model object as is (a network :class:`~talkinghead.nn.modelio.Model` or an HMM system,
    :class:`talkinghead.hmm.PhoneHMMs`: anything with ``predict`` and ``meta``), or a model file:
    ``talkinghead.hmm`` files load as HMMs, others as networks."""
    from talkinghead.hmm.model import is_hmm_file, load_hmms
    from talkinghead.nn.modelio import load_model

    if hasattr(model, "predict"):
        return model
    return load_hmms(model) if is_hmm_file(model) else load_model(model)


def label_settings_from_meta(meta: Mapping | None, phone_set: str = "arpabet"):
    """The :class:`~talkinghead.corpus.features.LabelSettings` recorded in a model's metadata
    (``meta["pipeline"]["labels"]``), or the defaults for ``phone_set`` when there is none."""
    from talkinghead.corpus.features import LabelSettings

    key = ((meta or {}).get("pipeline") or {}).get("labels")
    if not key:
        return LabelSettings(phone_set=phone_set)
    return LabelSettings(phone_set=key["phone_set"], states=key["states"], features=tuple(key["features"]),
                         keep_short_phones=key["keep_short_phones"], tolerance=key["tolerance"])


def _check_model_aam(model, aam) -> None:
    """Refuse an AAM other than the one the model's targets were computed with."""
    from talkinghead.corpus.features import aam_fingerprint

    want = ((model.meta or {}).get("pipeline") or {}).get("aam_fingerprint")
    if want is not None and want != aam_fingerprint(aam):
        raise AAMError(f"this model was trained on appearance vectors of AAM {want}, but the AAM given is "
                       f"{aam_fingerprint(aam)}: use the aam.npz of the model's training run")
    n_out = int(model.n_out if hasattr(model, "n_out") else model.net.config["n_out"])
    if n_out != aam.n_appearance_:
        raise AAMError(f"the model predicts {n_out} appearance parameters but the AAM has {aam.n_appearance_}")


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


# ----------------------------------------------------------------------------- features

@contextlib.contextmanager
def _labels_to_log():
    """Route :class:`talkinghead.labels.LabelWarning` (e.g. phones shorter than a frame, which
    own no frame under frame-centre sampling: routine at 25 fps) to the log instead of stderr;
    other warnings pass through unchanged."""
    from talkinghead.labels import LabelWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LabelWarning)
        yield
    n = 0
    for w in caught:
        if issubclass(w.category, LabelWarning):
            n += 1
            log.info("%s", w.message)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if n:
        log.info("%d label warning(s) (see above); they do not stop anything", n)


def features(corpus, aam, split: str | None = "train", labels=None, progress: bool = False,
             cache: bool = True) -> tuple[list[str], list[np.ndarray], list[np.ndarray]]:
    """Network inputs and targets of one split (Section 3): ``(ids, [L_k (T_k, 3K+3)], [V_k (T_k, n_a)])``.

    L is the frame-level contextual label matrix (Section 3.1, :func:`talkinghead.labels.encode`),
    V the AAM appearance vectors of the recorded frames (Section 3.2,
    :meth:`talkinghead.aam.AAM.project_sequence`).  Both are cached beside the corpus,
    keyed by the AAM and the label settings.  ``split`` is ``train`` / ``valid`` / ``test``
    or None (every utterance); ``labels`` a :class:`LabelSettings` (default: the corpus phone set).
    """
    from talkinghead.corpus.features import FeatureExtractor, LabelSettings

    c = open_corpus(corpus)
    if labels is None:
        labels = LabelSettings(phone_set=c.phone_set)
    fx = FeatureExtractor(aam=_load_aam(aam), labels=labels, cache=cache, progress=progress)
    with _labels_to_log():
        return fx.load(c, split)


# ----------------------------------------------------------------------------- AAM

def _aam_spec(corpus, sample, params: Mapping, seed: int) -> dict:
    """The inputs that decide the AAM of :func:`build_or_load_aam`, and nothing else: the corpus,
    its training utterances with their frame counts, the sample size, the component settings and
    the seed.  A training utterance counts by its frame count and the size and mtime of its video
    and landmark files (:func:`talkinghead.corpus.features.utterance_stamp`; its alignment does
    not shape the AAM).  What a build records beside them — its time, the resulting component
    counts — is not compared."""
    from talkinghead.corpus.features import utterance_stamp

    def stamp(u):
        full = utterance_stamp(u)
        return {k: full[k] for k in ("video", "landmarks", "n_frames")}

    return {"corpus": str(Path(corpus.root).resolve()),
            "train": {u.id: stamp(u) for u in corpus.split("train")}, "sample": sample,
            "params": {k: params[k] for k in sorted(params)}, "seed": int(seed)}


def _same_aam_spec(spec_path: Path, spec: dict) -> bool:
    """Whether ``spec_path`` (an ``aam.json``) records the same deciding inputs as ``spec``."""
    try:
        old = json.loads(spec_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(old, dict) and {k: old.get(k) for k in spec} == json.loads(json.dumps(spec))


def build_or_load_aam(corpus, path, sample: int | None = 20000, params: Mapping | None = None, seed: int = 0,
                      progress: bool = False):
    """The AAM of a training run: loaded from ``path`` when ``path.with_suffix('.json')``
    records the same corpus, training split, sample and parameters; else built on the
    training split (Section 3.2; :func:`talkinghead.corpus.features.build_aam`) and saved."""
    from talkinghead.aam import AAM
    from talkinghead.corpus.features import build_aam

    c = open_corpus(corpus)
    path = Path(path)
    params = dict(PAPER_AAM if params is None else params)
    spec = _aam_spec(c, sample, params, seed)
    spec_path = path.with_suffix(".json")
    if path.exists() and spec_path.exists():
        if _same_aam_spec(spec_path, spec):
            log.info("reusing the AAM in %s", path)
            return AAM.load(path)
        log.info("%s was built with other settings: rebuilding", path)
    t0 = time.perf_counter()
    aam = build_aam(c, "train", sample=sample, seed=seed, progress=progress, **params)
    aam.save(path)
    write_json(spec_path, dict(spec, seconds=round(time.perf_counter() - t0, 2),
                               n_shape=aam.n_shape_, n_texture=aam.n_texture_, n_appearance=aam.n_appearance_))
    log.info("built the AAM (%d shape, %d texture, %d appearance components) in %.1f s",
             aam.n_shape_, aam.n_texture_, aam.n_appearance_, time.perf_counter() - t0)
    return aam


# ----------------------------------------------------------------------------- training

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


def _run_settings(topology, n_hidden, opt, batch_size, patience, seed, labels_key, aam_fp, recipe: Mapping,
                  min_delta: float, blstm_nodes: str) -> dict:
    return {"topology": topology, "n_hidden": n_hidden, "optimizer": opt.get_params(), "batch_size": batch_size,
            "patience": patience, "seed": seed, "labels": labels_key, "aam_fingerprint": aam_fp,
            "recipe": recipe["recipe"], "normalise_inputs": recipe["normalise_inputs"],
            "normalise_targets": recipe["normalise_targets"], "init_std": recipe["init_std"],
            "min_delta": float(min_delta), "blstm_nodes": blstm_nodes}


#: Values of the settings added after run.json existed, as runs written before them were trained.
_LEGACY_SETTINGS = {"recipe": "fast", "normalise_inputs": True, "normalise_targets": True, "init_std": None,
                    "min_delta": 0.0, "blstm_nodes": "per-direction"}


def _aam_with_shape_weight(params: Mapping | None, shape_weight) -> dict:
    """The AAM parameters (default the paper's 66/100/87) with ``shape_weight`` (Eq. 6) added when
    it is not the default ``"cootes"`` (so AAMs of earlier runs, built before the choice existed,
    are still reused)."""
    params = dict(PAPER_AAM if params is None else params)
    if shape_weight != "cootes":
        params["shape_weight"] = shape_weight
    return params


def _output_dir(path) -> Path:
    """Create the output directory ``path`` (with parents); a file of that name is a :class:`FileFormatError`."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise FileFormatError("exists and is not a directory (expected an output directory)", out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def train(corpus, out_dir, topology: str = "FBB", n_hidden=128, optimizer=None, lr: float | None = None,
          momentum: float = 0.9, batch_size: int = 8, epochs: int = 50, patience: int = 8, seed: int = 0,
          aam=None, aam_params: Mapping | None = None, aam_sample: int | None = 20000, labels=None,
          resume: bool = True, overwrite: bool = False, progress: bool = True, recipe: str = "fast",
          min_delta: float = 0.0, blstm_nodes: str = "per-direction", shape_weight="cootes") -> TrainResult:
    """Train the talking-head network of Section 4 on a corpus; write the run to ``out_dir``.

    1. the AAM (``aam``: a built AAM or its file; None builds one on the training split with
       ``aam_params`` — default the paper's 66/100/87 — and ``shape_weight`` (Eq. 6:
       ``"cootes"``, ``"none"`` or a number, :class:`talkinghead.aam.AAM`) from ``aam_sample``
       random frames, or reuses ``out_dir/aam.npz`` built with the same settings);
    2. L and V of the training and validation splits (:func:`features`, cached);
    3. ``Network.from_topology(topology, 3K+3, sizes, n_a, seed=seed)`` with ``sizes`` from
       ``n_hidden`` nodes per layer read as ``blstm_nodes`` (``"per-direction"``: a B layer has
       ``n_hidden`` cells each way; ``"total"``: ``n_hidden // 2`` each way,
       :func:`talkinghead.nn.recipe.hidden_sizes`), trained by
       :class:`talkinghead.nn.train.Trainer` (minibatches of ``batch_size`` whole utterances,
       at most ``epochs`` epochs, early stopping once ``patience`` epochs in a row (the paper's
       R) have not lowered the best validation error by more than the relative ``min_delta``);
    4. ``out_dir/model.npz`` with the best weights.

    ``recipe`` (:mod:`talkinghead.nn.recipe`): ``"fast"`` (default: Adam, lr 1e-3, on z-scored
    inputs and targets; the tiny corpora of the demo need far fewer epochs with it) or
    ``"paper"`` (Section 5.1: momentum SGD of Eq. 11, lr 1e-6, momentum 0.9, on the SSE of the
    raw appearance vectors, no z-scoring, Gaussian initial weights).  ``optimizer`` (``"adam"``
    / ``"sgd"`` or an :class:`~talkinghead.nn.optim.Optimizer`), ``lr`` and ``momentum``
    override the recipe's.  ``run.json`` records the recipe and every value it implies, the
    layer sizes and the parameter count.  ``resume`` continues an interrupted run from its
    checkpoint; a run directory trained with other settings is refused unless ``overwrite``.
    """
    from talkinghead.corpus.features import LabelSettings, aam_fingerprint
    from talkinghead.nn import Network
    from talkinghead.nn.optim import Optimizer
    from talkinghead.nn.recipe import hidden_sizes, resolve_recipe

    t0 = time.perf_counter()
    c = open_corpus(corpus)
    rec = resolve_recipe(recipe, None if isinstance(optimizer, Optimizer) else optimizer, lr, momentum)
    sizes = hidden_sizes(topology, n_hidden, blstm_nodes)
    _check_network_fits(topology, sizes)
    Network.from_topology(topology, 1, sizes, 1)  # a bad topology / size fails now, not after the features
    if not (float(min_delta) >= 0):
        raise TrainingError(f"min_delta is a relative change and must be >= 0, got {min_delta!r}")
    out = _output_dir(out_dir)
    aam_path = out / "aam.npz"
    if aam is None:
        aam_obj = build_or_load_aam(c, aam_path, aam_sample, _aam_with_shape_weight(aam_params, shape_weight),
                                    seed, progress)
    else:
        aam_obj = _load_aam(aam)
        if shape_weight != "cootes" and aam_obj.shape_weight != shape_weight:
            raise AAMError(f"the AAM given was built with shape_weight={aam_obj.shape_weight!r}, not "
                           f"{shape_weight!r}: build it again or leave shape_weight out")
        if not aam_path.exists() or aam_fingerprint(_load_aam(aam_path)) != aam_fingerprint(aam_obj):
            aam_obj.save(aam_path)
    labels = labels or LabelSettings(phone_set=c.phone_set)
    opt = recipe_optimizer(rec, momentum, optimizer if isinstance(optimizer, Optimizer) else None)
    settings = _run_settings(topology, n_hidden, opt, batch_size, patience, seed, labels.key(c.fps),
                             aam_fingerprint(aam_obj), rec, min_delta, blstm_nodes)
    run_path = out / "run.json"
    ckpt_dir = out / "train"
    if run_path.exists():
        old = json.loads(run_path.read_text(encoding="utf-8")).get("settings")
        if isinstance(old, dict):
            old = {**_LEGACY_SETTINGS, **old}
        if old != json.loads(json.dumps(settings)):
            if not overwrite:
                raise TrainingError(
                    f"{out} holds a run trained with other settings ({_diff(old, settings)}); "
                    "use another output directory or --overwrite (overwrite=True in Python)")
            log.info("overwriting the run in %s", out)
            shutil.rmtree(ckpt_dir, ignore_errors=True)
            (out / "model.npz").unlink(missing_ok=True)
    elif overwrite:
        shutil.rmtree(ckpt_dir, ignore_errors=True)

    _, trL, trV = features(c, aam_obj, "train", labels, progress)
    _, vaL, vaV = features(c, aam_obj, "valid", labels, progress)
    if not trL:
        raise CorpusError("the training split is empty", c.root)
    if not vaL:
        log.warning("the validation split is empty: early stopping watches the training loss")
        vaL = vaV = None
    net, trainer = recipe_network_and_trainer(rec, opt, topology, sizes, trL[0].shape[1], trV[0].shape[1], seed,
                                              batch_size, epochs, patience, min_delta, ckpt_dir, progress)
    name = f"{topology}-{n_hidden}"
    recipe_record = _recipe_record(rec, opt, batch_size, patience, min_delta, epochs)
    network_record = {"name": name, "topology": topology, "nodes": n_hidden, "blstm_nodes": blstm_nodes,
                      "cells_per_direction": sizes, "n_params": net.n_params}
    log.info("%s (%s nodes, cells per layer %s): %d parameters; recipe %s (%s, lr %g)", name, blstm_nodes,
             sizes, net.n_params, rec["recipe"], rec["optimizer"], rec["lr"])
    write_json(run_path, {"settings": settings, "epochs": epochs, "corpus": str(Path(c.root).resolve()),
                          "recipe": recipe_record, "network": network_record,
                          "aam": {"shape_weight": aam_obj.shape_weight, "r": aam_obj.shape_weight_,
                                  "n_shape": aam_obj.n_shape_, "n_texture": aam_obj.n_texture_,
                                  "n_appearance": aam_obj.n_appearance_}})
    trainer.fit(net, trL, trV, vaL, vaV, resume=resume)
    meta = {"pipeline": {"name": name, "corpus": str(Path(c.root).resolve()), "aam_file": "aam.npz",
                         "aam_fingerprint": aam_fingerprint(aam_obj), "labels": labels.key(c.fps), "fps": c.fps,
                         "settings": settings, "train_ids": list(c.manifest["split"]["train"])}}
    model_path = trainer.save_model(out / "model.npz", meta=meta)
    res = TrainResult(out_dir=out, model_path=Path(model_path), aam_path=aam_path,
                      history_path=ckpt_dir / "history.json", history=list(trainer.history_),
                      best_epoch=trainer.best_epoch_, n_epochs=trainer.n_epochs_,
                      stopped_early=trainer.stopped_early_, n_train=len(trL), n_valid=len(vaL or []),
                      seconds=time.perf_counter() - t0, name=name, n_params=net.n_params,
                      recipe=recipe_record)
    log.info("trained %s: best epoch %d of %d in %.1f s", name, res.best_epoch, res.n_epochs, res.seconds)
    return res


def recipe_optimizer(rec: Mapping, momentum: float = 0.9, optimizer=None):
    """The optimiser of a resolved recipe (:func:`talkinghead.nn.recipe.resolve_recipe`): its
    optimiser name and lr, its momentum or else ``momentum``; an ``optimizer`` instance wins."""
    return make_optimizer(optimizer if optimizer is not None else rec["optimizer"], rec["lr"],
                          rec["momentum"] if rec["momentum"] is not None else momentum)


def recipe_network_and_trainer(rec: Mapping, opt, topology: str, sizes, n_in: int, n_out: int, seed: int,
                               batch_size: int, epochs: int, patience: int, min_delta: float,
                               checkpoint_dir=None, progress: bool = False):
    """``(Network, Trainer)`` of Section 4 as a resolved recipe sets them up: initial weights
    (``init_std``), z-scoring of inputs / targets, early stopping after ``patience`` epochs
    without a relative improvement above ``min_delta``.  Shared by :func:`train` and the sweep."""
    from talkinghead.nn import Network
    from talkinghead.nn.train import Trainer

    net = Network.from_topology(topology, n_in=n_in, n_hidden=sizes, n_out=n_out, seed=seed,
                                init_std=rec["init_std"])
    trainer = Trainer(opt, batch_size=batch_size, max_epochs=epochs, patience=patience, seed=seed,
                      normalise_inputs=rec["normalise_inputs"], normalise_targets=rec["normalise_targets"],
                      min_delta=min_delta, relative_delta=True, checkpoint_dir=checkpoint_dir, progress=progress)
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


def load_run(run_dir):
    """``(model, aam)`` of a run directory: a network run written by :func:`train`
    (``model.npz``) or an HMM baseline run written by ``talkinghead baseline train``
    (``hmm.npz``, :func:`talkinghead.hmm.run.train_baseline`), or one job of a sweep
    (``DIR/jobs/<TOPOLOGY>-<NODES>-s<SEED>/``).  The AAM is the run's ``aam.npz``, or where there
    is none the file the model's metadata names (``meta["pipeline"]["aam_file"]``, relative to
    the run: a sweep's jobs share ``../../aam.npz``).  Either model works with :func:`predict`,
    :func:`evaluate` and :func:`synthesize`."""
    run_dir = Path(run_dir)
    files = [run_dir / name for name in ("model.npz", "hmm.npz") if (run_dir / name).exists()]
    if not files:
        raise ModelFileError("no model.npz or hmm.npz here: not a finished training run", run_dir)
    if len(files) > 1:
        raise ModelFileError("holds both model.npz and hmm.npz: a run directory holds one system", run_dir)
    model = _load_model(files[0])
    aam_path = run_dir / "aam.npz"
    named = ((model.meta or {}).get("pipeline") or {}).get("aam_file")
    if not aam_path.exists() and isinstance(named, str) and named and not Path(named).is_absolute():
        aam_path = run_dir / named
    aam = _load_aam(aam_path)
    _check_model_aam(model, aam)
    return model, aam


# ----------------------------------------------------------------------------- synthesis

def predict(model, Ls) -> list[np.ndarray]:
    """V̂: list of label matrices ``(T_k, 3K+3)`` -> list of appearance trajectories ``(T_k, n_a)``
    float64, through the model's normaliser and network (Section 4, Eqs. 10–15 forward pass), or
    for an HMM system by MLPG from its state sequence (:meth:`talkinghead.hmm.PhoneHMMs.predict`)."""
    return [np.asarray(v, dtype=np.float64) for v in _load_model(model).predict(list(Ls))]


def text_to_alignment(text: str, tts: str = "auto"):
    """Text -> ``(alignment, audio or None)``: Festival (slt voice: speech + phone timings) when
    ``tts`` is ``"festival"``, or ``"auto"`` and Festival is installed; otherwise mean phone
    durations (:func:`talkinghead.labels.durations.text_alignment`, no audio, ARCTIC words only)."""
    from talkinghead.labels import durations, festival, festival_available
    from talkinghead.labels.tts import speakable_text

    if tts not in ("auto", "festival", "durations"):
        raise ValueError(f"tts must be 'auto', 'festival' or 'durations', got {tts!r}")
    text = speakable_text(text)  # typographic punctuation -> ASCII; other letters transliterated, with a warning
    if tts == "festival" or (tts == "auto" and festival_available()):
        wave, sr, alignment = festival(text)
        return alignment, (wave, sr)
    if tts == "auto":
        log.warning("Festival is not installed: phone timings from mean durations, and no audio")
    return durations.text_alignment(text), None


def background_from_utterance(utterance, fps: float = 25.0, scheme: str = "ibug68", max_frames: int | None = None):
    """A :class:`talkinghead.render.Background` from a corpus utterance's video and landmarks."""
    from talkinghead.render import Background
    from talkinghead.video import read_frames

    frames = read_frames(utterance.video, max_frames=max_frames)
    lm = utterance.load_landmarks()[: len(frames)]
    pose = utterance.load_pose3d()  # the 3D head pose of each frame, when ingested with --pose 3d
    if pose is not None:
        pose = {k: np.asarray(v)[: len(frames)] for k, v in pose.items()}
    return Background(frames, lm, fps=fps, scheme=scheme, source=str(utterance.video), pose3d=pose)


def _background(background, aam, fps):
    from talkinghead.corpus.format import Utterance
    from talkinghead.render import Background

    if isinstance(background, Background):
        return background
    if isinstance(background, Utterance):
        return background_from_utterance(background, fps, aam.scheme_.name)
    return Background.load(background, scheme=aam.scheme_.name)


@dataclass
class SynthesisResult:
    """What :func:`synthesize` wrote: the video, its frame count, V̂ ``(T, n_a)``, the alignment."""

    path: Path
    n_frames: int
    V: np.ndarray
    alignment: object
    audio: bool


def synthesize(model, aam, source, background, out, audio=None, fps: float | None = None, labels=None,
               tts: str = "auto", truth=None, captions: Sequence[str] | None = None, blend: str = "feather",
               crf: int = 18, preset: str | None = None, progress: bool = False, time_scale: float = 1.0,
               word_alignments: bool = False) -> SynthesisResult:
    """Photo-real synthesis (Section 2): ``source`` -> alignment -> L -> V̂ -> frames -> ``out``.

    ``source`` is text (a ``str``, always spoken, never taken for a file name: Festival, whose
    audio is muxed in; see :func:`text_to_alignment`), an :class:`~talkinghead.labels.Alignment`,
    or a :class:`~pathlib.Path` of an alignment file (natural speech: give its recording as
    ``audio``; ``time_scale`` converts the file's time unit to 100 ns, ``word_alignments``
    spreads a word-level file's phones over its words, :func:`talkinghead.labels.words.spread_words`).
    An alignment too fast to be speech, or much shorter or longer than ``audio``, is an
    :class:`~talkinghead.errors.AlignmentError` (never a video of a frame or two).
    ``background`` is a :class:`~talkinghead.render.Background`, a corpus
    :class:`~talkinghead.corpus.format.Utterance`, or a video/image path with landmarks beside
    it (one outside the model's training corpus is logged as a warning: another speaker?).  ``truth`` (frames or a video path) adds a left panel for side-by-side viewing.
    ``model`` / ``aam``: objects or files; the AAM must be the model's own.  ``out`` is a
    ``.mp4`` / ``.mkv`` / ``.mov`` (audio muxed), a ``.gif`` or a directory of PNG frames
    (:func:`talkinghead.video.output_kind`); ``crf`` / ``preset`` (None: the default
    :data:`talkinghead.video.DEFAULT_PRESET`) set the x264 encoder of video files.
    """
    from talkinghead.corpus.features import LabelSettings
    from talkinghead.labels import Alignment, encode, frame_count, read_alignment
    from talkinghead.labels.alignment import scale_alignment
    from talkinghead.labels.words import spread_words
    from talkinghead.render import Compositor, Renderer, side_by_side
    from talkinghead.render.background import warn_if_other_speaker
    from talkinghead.video import iter_frames, output_kind, write_output

    output_kind(out)  # a bad output name fails before any work
    model, aam = _load_model(model), _load_aam(aam)
    _check_model_aam(model, aam)
    pipe = (model.meta or {}).get("pipeline") or {}
    fps = float(fps or pipe.get("fps") or 25.0)
    labels = labels or label_settings_from_meta(model.meta)
    if not isinstance(labels, LabelSettings):
        raise TypeError("labels must be a talkinghead.corpus.features.LabelSettings")
    if isinstance(source, Alignment):
        alignment = source
    elif isinstance(source, os.PathLike):
        alignment = read_alignment(source)
        if time_scale != 1:
            alignment = scale_alignment(alignment, time_scale)
        if word_alignments:
            alignment = spread_words(alignment, labels.phone_set)
    else:
        alignment, tts_audio = text_to_alignment(str(source), tts)
        audio = audio if audio is not None else tts_audio
    _check_alignment_length(alignment, audio)
    n = frame_count(alignment, fps)
    with _labels_to_log():
        L = encode(alignment, n, fps, **labels.encode_kwargs())
    V = predict(model, [L])[0]
    bg = _background(background, aam, fps)
    warn_if_other_speaker(bg, pipe.get("corpus"), f"the model {pipe.get('name') or 'network'}")
    frames = Renderer(aam, bg, Compositor(blend)).render(V, progress=progress)
    if truth is not None:
        tstream = iter_frames(truth) if isinstance(truth, (str, Path)) else truth
        frames = side_by_side([tstream, frames], list(captions or ("recorded", "synthesised")))
    written = write_output(out, frames, fps=fps, audio=audio, crf=crf, **_preset_kw(preset))
    return SynthesisResult(Path(out), written, V, alignment, audio is not None)


def _check_alignment_length(alignment, audio) -> None:
    """An alignment must time speech (:func:`talkinghead.labels.alignment.check_time_unit`) and,
    with ``audio`` (a path or ``(wave, sr)``), last as long as it to within 0.5 s or 10 %."""
    from talkinghead.errors import AlignmentError
    from talkinghead.labels.alignment import check_time_unit

    check_time_unit(alignment)
    if audio is None:
        return
    if isinstance(audio, (str, os.PathLike)):
        from talkinghead.video import read_audio

        audio = read_audio(audio)
    seconds = len(audio[0]) / float(audio[1])
    if abs(alignment.duration_seconds - seconds) > max(0.5, 0.1 * seconds):
        raise AlignmentError(f"the alignment lasts {alignment.duration_seconds:.2f} s but the audio "
                             f"{seconds:.2f} s: wrong time unit (--time-scale) or not this recording's alignment",
                             alignment.path)


def render_comparison(aam, utterance, systems: Mapping[str, np.ndarray], out, fps: float = 25.0,
                      audio=True, blend: str = "feather", crf: int = 18, preset: str | None = None,
                      progress: bool = False, recorded: bool = True, captions: bool = True) -> int:
    """Side-by-side video of a corpus utterance: the recording, then each system's V ``(T, n_a)``
    rendered into the recording itself (same head pose, upper face and timing), with captions
    and the utterance's audio (``audio=True``; or a path / ``(wave, sr)`` / None).  Returns frames written.
    ``recorded=False`` leaves out the recording's panel and ``captions=False`` the caption bars
    (one system, neither: the blind video of an A/B trial, :mod:`talkinghead.experiments.abtest`)."""
    from talkinghead.render import Compositor, Renderer, side_by_side
    from talkinghead.video import write_video

    bg = background_from_utterance(utterance, fps, aam.scheme_.name)
    streams, names = ([iter(bg.frames)], ["recorded"]) if recorded else ([], [])
    for name, V in systems.items():
        if len(V) != utterance.n_frames:
            raise AAMError(f"{name}: {len(V)} frames of parameters for utterance {utterance.id} of "
                           f"{utterance.n_frames} frames")
        streams.append(Renderer(aam, bg, Compositor(blend), selection="segment").render(V, progress=progress))
        names.append(name)
    if audio is True:
        audio = utterance.audio if utterance.audio is not None and Path(utterance.audio).exists() else None
    frames = side_by_side(streams, names) if captions else side_by_side(streams, None, bar=0)
    return write_video(out, frames, fps=fps, audio=audio or None, crf=crf, **_preset_kw(preset))


def _preset_kw(preset: str | None) -> dict:
    """``{"preset": preset}``, or nothing for None (the writer's own default)."""
    return {} if preset is None else {"preset": preset}


# ----------------------------------------------------------------------------- evaluation

def evaluate(model, aam, corpus, split: str = "test", baselines: bool = True, name: str | None = None,
             progress: bool = False) -> dict[str, dict]:
    """The metrics of Table 3 (:func:`talkinghead.evaluate.evaluate_predictions`) on ``split``.

    Returns ``{system name: metrics}`` for the network (named ``name`` or as in its
    metadata, e.g. ``"FBB-128"``) and, with ``baselines``, for two frame-wise lookups fitted on
    the training split: the (current phone, state) mean of V
    (:class:`~talkinghead.evaluate.PhoneMeanBaseline`) and the global mean of V.
    """
    from talkinghead.evaluate import PhoneMeanBaseline, evaluate_predictions

    model, aam = _load_model(model), _load_aam(aam)
    _check_model_aam(model, aam)
    c = open_corpus(corpus)
    labels = label_settings_from_meta(model.meta, c.phone_set)
    _, teL, teV = features(c, aam, split, labels, progress)
    if not teL:
        raise CorpusError(f"the {split} split is empty", c.root)
    name = name or ((model.meta or {}).get("pipeline") or {}).get("name") or "network"
    rows = {name: evaluate_predictions(aam, predict(model, teL), teV)}
    if baselines:
        _, trL, trV = features(c, aam, "train", labels, progress)
        base = PhoneMeanBaseline().fit(trL, trV)
        rows["phone-state mean"] = evaluate_predictions(aam, base.predict(teL), teV)
        rows["global mean"] = evaluate_predictions(aam, [np.tile(base.global_mean_, (len(v), 1)) for v in teV], teV)
    return rows


# ----------------------------------------------------------------------------- demo

@dataclass
class DemoSettings:
    """Sizes of ``talkinghead demo``.  Defaults: a few minutes on 2 CPU cores (see docs/guide.md);
    :meth:`quick` is a smoke-test size.  ``recipe``, ``min_delta``, ``blstm_nodes`` and
    ``shape_weight`` are those of :func:`train`; ``optimizer`` / ``lr`` None take the recipe's
    (``lr`` of the fast recipe's Adam is 2e-3 here, see :meth:`train_kwargs`)."""

    utterances: int = 60
    epochs: int = 40
    patience: int = 8
    n_hidden: int = 128
    topology: str = "FBB"
    batch_size: int = 8
    optimizer: str | None = None
    lr: float | None = None
    seed: int = 0
    aam_sample: int | None = 1000
    aam_params: dict = field(default_factory=lambda: {"n_shape": 0.99, "n_texture": 0.95, "n_appearance": 0.95})
    festival: object = "auto"
    text: str | None = DEMO_TEXT
    jobs: int | None = None
    preset: str | None = None
    hmm_mge_epochs: int | None = 10  # the HMM baseline (Section 5.3) beside the network; None: no HMM
    recipe: str = "fast"
    min_delta: float = 0.0
    blstm_nodes: str = "per-direction"
    shape_weight: object = "cootes"

    #: The demo's learning rate of each recipe when ``lr`` is None (None: the recipe's own).
    DEMO_LR = {"fast": 2e-3, "paper": None}

    def train_kwargs(self) -> dict:
        """The keyword arguments of :func:`train` for these settings (network, recipe, AAM)."""
        lr = self.lr if self.lr is not None else self.DEMO_LR.get(self.recipe)
        return {"topology": self.topology, "n_hidden": self.n_hidden, "optimizer": self.optimizer, "lr": lr,
                "batch_size": self.batch_size, "epochs": self.epochs, "patience": self.patience, "seed": self.seed,
                "aam_params": self.aam_params, "aam_sample": self.aam_sample, "recipe": self.recipe,
                "min_delta": self.min_delta, "blstm_nodes": self.blstm_nodes, "shape_weight": self.shape_weight}

    @classmethod
    def quick(cls, **kw) -> "DemoSettings":
        base = dict(utterances=12, epochs=3, patience=3, n_hidden=16, aam_sample=300, hmm_mge_epochs=1,
                    aam_params={"n_shape": 0.99, "n_texture": 10, "n_appearance": 0.98})
        base.update(kw)
        return cls(**base)


def demo(out_dir, settings: DemoSettings | None = None, progress: bool = True) -> dict:
    """``talkinghead demo``: the paper's system end to end on the built-in synthetic speaker.

    In ``out_dir``: ``corpus/`` (the first ``utterances`` ARCTIC prompts spoken by the synthetic
    speaker, with Festival audio when installed), ``run/`` (AAM on the training split, FBB
    network, :func:`train`), ``hmm/`` (the HMM baseline of Section 5.3 on the same AAM and labels,
    :func:`talkinghead.hmm.run.train_baseline`, unless ``hmm_mge_epochs`` is None),
    ``metrics.json`` (test split, network vs HMM and frame-wise baselines), ``demo.mp4`` (a
    held-out test utterance: recorded | AAM resynthesis | network | HMM | baseline, with its
    audio), ``tts.mp4`` (:data:`DEMO_TEXT` spoken by Festival, when installed), ``report.html``
    (:mod:`talkinghead.report`: metrics beside the paper's, curves, trajectories, key frames,
    links to the videos) and ``demo.json`` (settings, timings, metrics).  Each stage reuses what
    an earlier run left.  Returns the content of ``demo.json``.
    """
    from talkinghead.corpus.build import synthesize_corpus
    from talkinghead.corpus.presets import speaker_options
    from talkinghead.evaluate import PhoneMeanBaseline
    from talkinghead.labels import festival_available
    from talkinghead.report import write_report

    s = settings or DemoSettings()
    out = _output_dir(out_dir)
    timings: dict[str, float] = {}
    use_festival = festival_available() if s.festival == "auto" else bool(s.festival)
    spoken = None
    if s.text and use_festival:  # the text of tts.mp4 fails now, not after all the training
        spoken = text_to_alignment(s.text, "festival")
    elif s.text and settings is not None and s.text != DEMO_TEXT:
        log.warning("no tts.mp4 without Festival: the text is not used")

    t = time.perf_counter()
    corpus_dir = out / "corpus"
    # resumes an interrupted corpus stage, reuses a finished one, replaces one with other settings
    synthesize_corpus(corpus_dir, n_utterances=s.utterances, seed=s.seed, use_festival=use_festival,
                      jobs=s.jobs, resume=True, overwrite=True, progress=progress,
                      speech=speaker_options(s.preset))
    c = open_corpus(corpus_dir)
    timings["corpus"] = time.perf_counter() - t

    t = time.perf_counter()
    res = train(c, out / "run", overwrite=True, progress=progress, **s.train_kwargs())
    timings["aam_features_train"] = time.perf_counter() - t

    t = time.perf_counter()
    model, aam = load_run(res.out_dir)
    rows = evaluate(model, aam, c, "test", name=res.name, progress=progress)
    timings["evaluate"] = time.perf_counter() - t
    hmm = None
    if s.hmm_mge_epochs is not None:  # the HMM baseline on the network's AAM and labels
        from talkinghead.hmm.run import train_baseline

        t = time.perf_counter()
        hres = train_baseline(c, out / "hmm", like=res.out_dir, mge_epochs=s.hmm_mge_epochs, overwrite=True,
                              progress=progress)
        hmm, _ = load_run(hres.out_dir)
        rows = {res.name: rows.pop(res.name),
                **evaluate(hmm, aam, c, "test", baselines=False, name=hres.name, progress=progress), **rows}
        timings["hmm_train_evaluate"] = time.perf_counter() - t
    write_json(out / "metrics.json", rows)

    t = time.perf_counter()
    labels = label_settings_from_meta(model.meta, c.phone_set)
    test = c.split("test") or c.split("valid")
    u = max(test, key=lambda x: x.n_frames)
    _, (L,), (V,) = features(c, aam, [u], labels)
    _, trL, trV = features(c, aam, "train", labels)
    base = PhoneMeanBaseline().fit(trL, trV)
    systems = {"AAM (true V)": V, res.name: predict(model, [L])[0]}
    if hmm is not None:
        systems[hres.name] = predict(hmm, [L])[0]
    systems["phone-state mean"] = base.predict([L])[0]
    n_demo = render_comparison(aam, u, systems, out / "demo.mp4", fps=c.fps, progress=progress)
    timings["render_demo"] = time.perf_counter() - t

    tts_info = None
    if spoken is not None:
        t = time.perf_counter()
        bg_utt = max(c.split("train"), key=lambda x: x.n_frames)
        r = synthesize(model, aam, spoken[0], bg_utt, out / "tts.mp4", audio=spoken[1], progress=progress)
        tts_info = {"path": "tts.mp4", "text": s.text, "n_frames": r.n_frames, "background": bg_utt.id}
        timings["render_tts"] = time.perf_counter() - t
    t = time.perf_counter()
    videos = [(out / "demo.mp4", f"held-out utterance {u.id}: {' | '.join(['recorded', *systems])}, with its audio")]
    if tts_info:
        videos.append((out / "tts.mp4", f"\u201c{s.text}\u201d: Festival TTS -> {res.name} -> rendered into {bg_utt.id}"))
    write_report(out / "report.html", res.out_dir, c, metrics=rows, utterance=u.id, videos=videos,
                 others=[hres.out_dir] if hmm is not None else [], progress=progress)
    timings["report"] = time.perf_counter() - t
    timings["total"] = sum(timings.values())
    summary = {
        "settings": {k: v for k, v in vars(s).items()},
        "festival": use_festival,
        "corpus": {"utterances": len(c), "frames": c.n_frames,
                   "split": {k: len(c.split(k)) for k in ("train", "valid", "test")}},
        "aam": {"n_shape": aam.n_shape_, "n_texture": aam.n_texture_, "n_appearance": aam.n_appearance_},
        "training": {"name": res.name, "best_epoch": res.best_epoch, "n_epochs": res.n_epochs,
                     "stopped_early": res.stopped_early, "n_params": res.n_params, "recipe": res.recipe},
        "hmm": None if hmm is None else {"name": hres.name, "n_models": hres.n_models, "mge_before": hres.mge_before,
                                         "mge_after": hres.mge_after, "seconds": hres.seconds},
        "metrics": rows,
        "demo_video": {"path": "demo.mp4", "utterance": u.id, "n_frames": n_demo, "panels": ["recorded", *systems]},
        "tts_video": tts_info,
        "report": "report.html",
        "timings_s": {k: round(v, 2) for k, v in timings.items()},
    }
    write_json(out / "demo.json", summary)
    return summary
