"""A baseline run directory, the same shape as a network run (:func:`talkinghead.system.train`)::

    aam.npz          the AAM the targets V were computed with (copied from ``like``'s run, given,
                     or built on the training split with the network's defaults)
    aam.json         how it was built (only when built here)
    hmm.npz          the trained phone HMMs (``talkinghead.hmm`` v1); metadata ``pipeline`` entry
                     as in a network's model.npz: name, corpus, AAM fingerprint, label settings, fps
    run.json         the settings; a rerun with other settings is refused unless ``overwrite``
    train/history.json   ML log-likelihood per iteration, MGE per epoch, before / after, timings

so :func:`talkinghead.system.load_run`, ``evaluate`` and ``synthesize`` take it like a network run.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from talkinghead.errors import AAMError, CorpusError, TrainingError
from talkinghead.fileio import write_json

log = logging.getLogger(__name__)

__all__ = ["BaselineResult", "baseline_name", "train_baseline"]


@dataclass
class BaselineResult:
    """What :func:`train_baseline` wrote and measured."""

    out_dir: Path
    hmm_path: Path
    aam_path: Path
    history_path: Path
    name: str
    n_models: int
    n_train: int
    n_valid: int
    ml_iterations: int
    mge_before: dict = field(default_factory=dict)
    mge_after: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MB (``resource.getrusage``; Linux reports kB):
    written to ``train/history.json`` with the CPU seconds (``time.process_time``, this process)
    of the ML and MGE stages, which a loaded machine distorts less than wall time."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _like_run(like):
    """The AAM and label settings of a network run (``like``)."""
    from talkinghead.system import label_settings_from_meta, load_run

    model, aam = load_run(like)
    return aam, label_settings_from_meta(model.meta), model.meta


def _ml_source(run, est, corpus, fingerprint: str, labels, mge_epochs: int):
    """The ML models of the baseline run ``run`` for MGE to start from, and what identifies them
    (``{"run", "sha256"}``); a :class:`TrainingError` naming the run if they are not this run's ML
    stage: another corpus split, AAM, label settings, context or training, or a run with MGE."""
    import hashlib

    from talkinghead.hmm.model import load_hmms

    path = Path(run)
    hmm_path = path / "hmm.npz" if path.is_dir() else path
    if not hmm_path.is_file():
        raise TrainingError(f"--ml-from {run}: no baseline run there (no hmm.npz)")
    if mge_epochs == 0:
        raise TrainingError(f"--ml-from {run} with --mge-epochs 0 would only copy that run")
    h = load_hmms(hmm_path)
    pipe = h.meta.get("pipeline") or {}
    problems = []
    if pipe.get("aam_fingerprint") != fingerprint:
        problems.append(f"AAM {pipe.get('aam_fingerprint')} (this run: {fingerprint})")
    if pipe.get("labels") != labels.key(corpus.fps):
        problems.append("other label settings")
    if list(pipe.get("train_ids") or []) != list(corpus.manifest["split"]["train"]):
        problems.append("another training split")
    if (h.context, h.training) != (est.context, est.training):
        problems.append(f"context {h.context} / training {h.training} (asked: {est.context} / {est.training})")
    if (pipe.get("settings") or {}).get("mge", {}).get("epochs", 0) != 0:
        problems.append("MGE already ran on it (give an ML-only run, --mge-epochs 0)")
    if problems:
        raise TrainingError(f"--ml-from {hmm_path}: not this run's ML stage: " + "; ".join(problems))
    sha = hashlib.sha256(hmm_path.read_bytes()).hexdigest()
    return h, {"run": str(hmm_path.resolve()), "sha256": sha}


def baseline_name(context: str, training: str, mge_epochs: int) -> str:
    """The system's name in tables: ``HMM-<context>``, ``-Viterbi`` for Viterbi-only training (the
    default, Baum–Welch, has no suffix), ``+MGE`` when MGE ran: ``HMM-mono-Viterbi``, ``HMM-tree+MGE``."""
    return f"HMM-{context}" + ("-Viterbi" if training == "viterbi" else "") + ("+MGE" if mge_epochs > 0 else "")


def train_baseline(corpus, out_dir, like=None, context: str = "mono", mge_epochs: int = 10, aam=None,
                   aam_params=None, aam_sample: int | None = 20000, n_states: int = 5, upsample: int = 5,
                   var_floor: float = 0.01, min_count: int = 10, max_iter: int = 20, mge_lr: float = 1.0,
                   seed: int = 0, overwrite: bool = False, progress: bool = True, training: str = "baum-welch",
                   bw_iter: int = 5, embedded_iter: int = 5, mdl_factor: float = 1.0, min_occupancy: float = 10.0,
                   boundary_slack: int | None = 4, mge_variances: bool = False, ml_from=None) -> BaselineResult:
    """Train the HMM baseline (Section 5.3) on a corpus; write the run to ``out_dir``.

    ``like``: a network run directory whose AAM and label settings are reused, so both systems
    predict the same V (``aam``, if also given, must be that AAM).  Otherwise the AAM is ``aam``
    or built on the training split as :func:`talkinghead.system.train` would.  ML training
    (:class:`talkinghead.hmm.PhoneHMMs`, ``context`` mono / tri / tree, ``training`` viterbi /
    baum-welch) on the training split, then ``mge_epochs`` epochs of MGE
    (:class:`talkinghead.hmm.MGE`, 0 for none; ``mge_variances``: the variances too) stopping on the validation split.

    ``ml_from``: an ML-only baseline run (``mge_epochs=0``) on the same corpus, AAM and labels whose
    models MGE starts from, instead of training them again: ``context`` and ``training`` must be that
    run's, and its ML settings are recorded as this run's.  A Table 3 set (ML, then ML + MGE) then
    pays for the ML stage once.
    """
    from talkinghead.corpus.features import LabelSettings, aam_fingerprint
    from talkinghead.hmm.mge import MGE
    from talkinghead.hmm.model import PhoneHMMs
    from talkinghead.labels.phoneset import get_phone_set
    from talkinghead.system.features import build_or_load_aam, features, open_corpus
    from talkinghead.system.rundir import load_aam, output_dir

    t0 = time.perf_counter()
    c = open_corpus(corpus)
    like_meta = None
    if like is not None:  # a bad --like fails before the run directory exists
        aam_obj, labels, like_meta = _like_run(like)
        if aam is not None and aam_fingerprint(load_aam(aam)) != aam_fingerprint(aam_obj):
            raise AAMError(f"--aam is AAM {aam_fingerprint(load_aam(aam))} but the run {like} was trained on "
                           f"AAM {aam_fingerprint(aam_obj)}: give one of them")
        want = (like_meta.get("pipeline") or {}).get("corpus")
        if want and Path(want).resolve() != Path(c.root).resolve():
            log.warning("the network run %s was trained on corpus %s, not %s", like, want, c.root)
    else:
        labels = LabelSettings(phone_set=c.phone_set)
        aam_obj = load_aam(aam) if aam is not None else None
    est = PhoneHMMs(context=context, n_states=n_states, upsample=upsample, var_floor=var_floor,
                    min_count=min_count, max_iter=max_iter, training=training, bw_iter=bw_iter,
                    embedded_iter=embedded_iter, mdl_factor=mdl_factor, min_occupancy=min_occupancy,
                    boundary_slack=boundary_slack)
    mge = MGE(epochs=mge_epochs, lr=mge_lr, variances=mge_variances)
    source = None
    if ml_from is not None and aam_obj is not None:  # a bad --ml-from fails before the run directory exists
        est, source = _ml_source(ml_from, est, c, aam_fingerprint(aam_obj), labels, mge_epochs)
    out = output_dir(out_dir)
    aam_path = out / "aam.npz"
    if aam_obj is None:
        aam_obj = build_or_load_aam(c, aam_path, aam_sample, aam_params, seed, progress)
    fp = aam_fingerprint(aam_obj)
    if ml_from is not None and source is None:
        est, source = _ml_source(ml_from, est, c, fp, labels, mge_epochs)
    settings = {"system": "hmm", "hmm": est.get_params(), "mge": mge.get_params(), "labels": labels.key(c.fps),
                "aam_fingerprint": fp, "like": str(Path(like).resolve()) if like is not None else None}
    if source is not None:
        settings["ml_from"] = source
    if (out / "model.npz").exists():
        raise TrainingError(f"{out} holds a network run (model.npz): use another output directory")
    run_path = out / "run.json"
    if run_path.exists():
        old = json.loads(run_path.read_text(encoding="utf-8")).get("settings")
        if old != json.loads(json.dumps(settings)):
            if not overwrite:
                raise TrainingError(f"{out} holds a run trained with other settings; use another output "
                                    "directory or overwrite=True (--overwrite)")
            log.info("overwriting the run in %s", out)
            shutil.rmtree(out / "train", ignore_errors=True)
            (out / "hmm.npz").unlink(missing_ok=True)
    if not aam_path.exists() or aam_fingerprint(load_aam(aam_path)) != fp:  # after the check: never
        aam_obj.save(aam_path)                                                  # replace another run's AAM
    write_json(run_path, {"settings": settings, "corpus": str(Path(c.root).resolve())})

    t = time.perf_counter()
    _, trL, trV = features(c, aam_obj, "train", labels, progress)
    _, vaL, vaV = features(c, aam_obj, "valid", labels, progress)
    if not trL:
        raise CorpusError("the training split is empty", c.root)
    seconds = {"features": time.perf_counter() - t}
    phones = list(get_phone_set(labels.phone_set).phones)

    t, cpu = time.perf_counter(), time.process_time()
    if source is None:
        est.fit(trL, trV, phones)
    seconds["ml"] = time.perf_counter() - t
    cpu_seconds = {"ml": time.process_time() - cpu}
    t, cpu = time.perf_counter(), time.process_time()
    mge_info = {}
    if mge_epochs > 0:
        mge.fit(est, trL, trV, vaL, vaV)
        mge_info = {"history": mge.history_, "before": mge.before_, "after": mge.after_,
                    "best_epoch": mge.best_epoch_}
    seconds["mge"] = time.perf_counter() - t
    cpu_seconds["mge"] = time.process_time() - cpu
    name = baseline_name(context, training, mge_epochs)
    est.meta = {"pipeline": {"name": name, "corpus": str(Path(c.root).resolve()), "aam_file": "aam.npz",
                             "aam_fingerprint": fp, "labels": labels.key(c.fps), "fps": c.fps,
                             "settings": settings, "train_ids": list(c.manifest["split"]["train"])}}
    hmm_path = out / "hmm.npz"
    est.save(hmm_path)
    seconds["total"] = time.perf_counter() - t0
    history_path = out / "train" / "history.json"
    write_json(history_path, {"ml": est.history_, "ml_from": source, "mge": mge_info, "seconds": seconds, "cpu_seconds": cpu_seconds,
                              "peak_rss_mb": peak_rss_mb(), "n_models": len(est.names_), "models": est.names_})
    log.info("trained %s (%d models) in %.1f s", name, len(est.names_), seconds["total"])
    return BaselineResult(out, hmm_path, aam_path, history_path, name, len(est.names_), len(trL), len(vaL),
                          len(est.history_), mge_info.get("before", {}), mge_info.get("after", {}), seconds)
