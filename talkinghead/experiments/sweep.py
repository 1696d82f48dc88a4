"""Tables 1–2 of Fan et al. (2015) as one command: the topology × nodes × seed grid.

Section 5.2 of the paper trains every network of Table 2 — the 14 topologies F, B, BB, BF, FB,
FF, BBB, BBF, BFB, BFF, FBB, FBF, FFB, FFF, each with 128, 256 and 512 nodes per layer — on the
same data, and Table 1 lists the four objective metrics (Eqs. 16–19) of each.  :func:`sweep`
does that::

    from talkinghead.experiments import sweep as S
    rows = S.sweep("corpus/", "sweep/", topologies=["FBB", "FFF"], nodes=[128], seeds=[0, 1, 2],
                   train_options={"epochs": 40})

1. the client builds the AAM on the training split once (``DIR/aam.npz``, reused when its
   settings match) and extracts L and V of the three splits once (:func:`prepare`);
2. each job — one (topology, nodes, seed) — is a call of :func:`run_job` on an executor: it
   trains ``Network.from_topology(topology, 3K+3, nodes, n_a, seed=seed)`` with early stopping
   on the validation split and scores it on the test split.  It touches no disk: it gets the
   arrays (scattered once to Dask workers, see :mod:`.executors`) and returns the model file's
   bytes, the history and the metrics;
3. the client writes ``DIR/jobs/<TOPOLOGY>-<NODES>-s<SEED>/{model.npz, history.json,
   metrics.json}`` as each job finishes (each file atomically, ``metrics.json`` last: it is the
   mark of a finished job), then ``DIR/results.json``, ``DIR/table1.md``, ``DIR/table1.csv`` and
   ``DIR/sweep.png`` (:mod:`.table1`).

A rerun **resumes**: a job whose three files are there, readable and written with the same
settings is skipped (its files are not touched); a missing or broken one is run again.  The
settings that decide a job's result (corpus, AAM, labels, training options) are kept in
``DIR/sweep.json``; a rerun with other ones is refused with the list of what differs.  The grid
itself (topologies, nodes, seeds) may change between runs: ``results.json`` and the tables hold
every finished job of the directory, so a grid can be filled in by several runs.

A job gives the same metrics, bit for bit, on every executor: the same arrays, the same seeds
and one BLAS thread in every worker (:func:`talkinghead.threads.blas_threads`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import tempfile
import time
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from talkinghead.errors import FileFormatError, ModelFileError, NetworkError, TrainingError
from talkinghead.experiments.table1 import TABLE1_NODES, TABLE2_TOPOLOGIES, topology_rank
from talkinghead.fileio import atomic_write, write_json
from talkinghead.outputs import locks_directory
from talkinghead.system.settings import TrainSettings

log = logging.getLogger(__name__)

__all__ = [
    "TABLE1_NODES",
    "TABLE2_TOPOLOGIES",
    "GRID_FIELDS",
    "NOT_IN_SWEEP",
    "Job",
    "SweepData",
    "grid",
    "job_settings",
    "prepare",
    "register",
    "run_job",
    "sweep",
    "resolve_train_options",
]


SWEEP_FORMAT = "talkinghead.sweep"
SWEEP_VERSION = 1
SETTINGS_NAME = "sweep.json"
RESULTS_NAME = "results.json"
RUNS_NAME = "runs.json"
JOB_FILES = ("model.npz", "history.json", "metrics.json")

#: The fields of :class:`~talkinghead.system.settings.TrainSettings` that the grid varies; every
#: other field that is not an AAM setting is a training option of every job.
GRID_FIELDS = ("topology", "n_hidden", "seed")
#: Fields a sweep does not offer: its data are the label matrices L of :func:`prepare`, so the
#: network input is always ``labels``.
NOT_IN_SWEEP = ("input", "audio_features", "audio_norm", "audio_order")


# ----------------------------------------------------------------------------- the grid

@dataclass(frozen=True, order=True)
class Job:
    """One cell of Table 1 for one seed: ``Job("FBB", 128, 0).name == "FBB-128-s0"``."""

    topology: str
    nodes: int
    seed: int = 0

    @property
    def name(self) -> str:
        return f"{self.topology}-{self.nodes}-s{self.seed}"

    def to_dict(self) -> dict:
        return {"topology": self.topology, "nodes": int(self.nodes), "seed": int(self.seed)}


def grid(topologies: Iterable[str] = TABLE2_TOPOLOGIES, nodes: Iterable[int] = TABLE1_NODES,
         seeds: Iterable[int] = (0,)) -> list[Job]:
    """The jobs of a grid, each once, in the order they are run: seed, then nodes, then the
    topologies in the order of Table 2 (so a sweep cut short has whole rows of seed 0 first).
    A topology string that is not F/B layers raises :class:`NetworkError` naming it."""
    from talkinghead.nn import Network

    tops = list(dict.fromkeys(str(t).strip().upper() for t in topologies))
    for t in tops:
        Network.from_topology(t, 1, 1, 1)  # a bad topology fails before any work
    ns = sorted({int(n) for n in nodes})
    if not tops or not ns:
        raise NetworkError("the grid is empty: give at least one topology and one node count")
    if ns[0] < 1:
        raise NetworkError(f"node counts must be >= 1, got {ns[0]}")
    ss = sorted({int(s) for s in seeds}) or [0]
    return [Job(t, n, s) for s in ss for n in ns for t in sorted(tops, key=topology_rank)]


# ----------------------------------------------------------------------------- options

def _train_defaults() -> dict:
    """The training options of a sweep job and their defaults: the fields of
    :class:`~talkinghead.system.settings.TrainSettings` but the grid's (:data:`GRID_FIELDS`), the
    AAM's (the sweep builds one AAM for all jobs) and :data:`NOT_IN_SWEEP`."""
    defaults = TrainSettings().to_dict()
    return {name: defaults[name] for name in TrainSettings.field_names(aam=False)
            if name not in GRID_FIELDS and name not in NOT_IN_SWEEP}


def job_settings(job: Job, options: Mapping | None = None) -> TrainSettings:
    """The :class:`~talkinghead.system.settings.TrainSettings` of one job: the training ``options``
    with the job's topology, nodes (``n_hidden``) and seed."""
    return TrainSettings().replace(**dict(options or {}), topology=job.topology, n_hidden=job.nodes, seed=job.seed)


def resolve_train_options(options: Mapping | None = None) -> dict:
    """The full training options of a sweep job: the defaults of :func:`_train_defaults` updated
    with ``options`` (e.g. ``{"epochs": 40, "optimizer": "sgd"}``).  An unknown key is a
    :class:`TypeError` naming it and the known ones."""
    defaults = _train_defaults()
    unknown = sorted(set(options or {}) - set(defaults))
    if unknown:
        raise TypeError(f"unknown training option(s) {unknown}; known: {sorted(defaults)}")
    return json.loads(json.dumps({**defaults, **dict(options or {})}))


# ----------------------------------------------------------------------------- data

@dataclass
class SweepData:
    """What every job needs, computed once by the client (:func:`prepare`): the AAM (for the
    metrics of Eqs. 16–17) and L ``(T_k, 3K+3)`` / V ``(T_k, n_a)`` of the three splits."""

    aam: object
    train_L: list
    train_V: list
    valid_L: list
    valid_V: list
    test_L: list
    test_V: list
    meta: dict = field(default_factory=dict)

    @property
    def n_in(self) -> int:
        return int(self.train_L[0].shape[1])

    @property
    def n_out(self) -> int:
        return int(self.train_V[0].shape[1])


def _split_digest(corpus) -> str:
    split = {k: list(corpus.manifest["split"][k]) for k in ("train", "valid", "test")}
    return hashlib.sha256(json.dumps(split, sort_keys=True).encode()).hexdigest()[:16]


def _corpus_key(corpus) -> dict:
    """What identifies the data of a corpus for a sweep (not its path: a moved corpus is the same)."""
    return {"utterances": len(corpus), "frames": int(corpus.n_frames), "fps": float(corpus.fps),
            "split": _split_digest(corpus)}


def prepare(corpus, out_dir, aam_params: Mapping | None = None, aam_sample: int | None = 20000, aam_seed: int = 0,
            progress: bool = False) -> SweepData:
    """Step 1 of a sweep, on the client: the AAM of the training split (``out_dir/aam.npz``,
    :func:`talkinghead.system.build_or_load_aam`) and L/V of every split (cached beside the corpus)."""
    from talkinghead.corpus.features import LabelSettings, aam_fingerprint
    from talkinghead.errors import CorpusError
    from talkinghead.system import build_or_load_aam, features, open_corpus

    c = open_corpus(corpus)
    aam = build_or_load_aam(c, Path(out_dir) / "aam.npz", aam_sample, aam_params, aam_seed, progress)
    labels = LabelSettings(phone_set=c.phone_set)
    parts = {}
    for split in ("train", "valid", "test"):
        _, L, V = features(c, aam, split, labels, progress)
        parts[split] = (L, V)
    for split in ("train", "test"):
        if not parts[split][0]:
            raise CorpusError(f"the {split} split is empty: a sweep needs training and test utterances", c.root)
    meta = {"aam_fingerprint": aam_fingerprint(aam), "labels": labels.key(c.fps), "fps": float(c.fps),
            "corpus": str(Path(c.root).resolve()),
            "n_utterances": {k: len(v[0]) for k, v in parts.items()}}
    return SweepData(aam, *parts["train"], *parts["valid"], *parts["test"], meta=meta)


# ----------------------------------------------------------------------------- one job

def _fit(data: SweepData, job: Job, options: Mapping):
    """Section 4 for one job, built as :func:`talkinghead.system.train` builds it
    (:func:`talkinghead.system.training.network_and_trainer` of :func:`job_settings`), on arrays
    instead of a corpus."""
    from talkinghead.system.training import network_and_trainer

    net, trainer = network_and_trainer(job_settings(job, options), data.n_in, data.n_out)
    valid = (data.valid_L, data.valid_V) if data.valid_L else (None, None)
    trainer.fit(net, data.train_L, data.train_V, *valid)
    return net, trainer


def _model_bytes(trainer, meta: dict) -> bytes:
    """The model file (talkinghead.nn.model, :meth:`Trainer.save_model`) as bytes, written in a
    private temporary directory of the worker and read back."""
    with tempfile.TemporaryDirectory(prefix="talkinghead-job-") as tmp:
        return trainer.save_model(Path(tmp) / "model.npz", meta=meta).read_bytes()


def score(data: SweepData, model, split: str = "test") -> dict:
    """The metrics of Table 1 (Eqs. 16–19, :func:`talkinghead.evaluate.evaluate_predictions`) of a
    :class:`~talkinghead.nn.modelio.Model` on the test (or ``"valid"``) split, with one BLAS thread
    (as in a job).  An empty split scores None."""
    from talkinghead.evaluate import evaluate_predictions
    from talkinghead.threads import blas_threads

    L, V = (data.test_L, data.test_V) if split == "test" else (data.valid_L, data.valid_V)
    if not L:
        return None
    with blas_threads(1):
        return evaluate_predictions(data.aam, model.predict(L), V)


def run_job(data: SweepData, job: Job, options: Mapping) -> dict:
    """One job of the sweep, as it runs on a worker: train ``job`` on ``data`` with the training
    ``options`` (:func:`resolve_train_options`), score it on the test split (Eqs. 16–19,
    :func:`talkinghead.evaluate.evaluate_predictions`).  Reads and keeps no file.

    Returns ``{"job", "model" (bytes of model.npz), "history", "metrics", "valid_metrics" (the same
    on the validation split: what a choice of configuration may look at), "n_params", "epochs",
    "best_epoch", "stopped_early", "seconds"}``."""
    from talkinghead.nn.modelio import Model
    from talkinghead.threads import blas_threads

    t0 = time.perf_counter()
    with blas_threads(1):
        net, trainer = _fit(data, job, options)
        model = Model(net, trainer.normaliser_)
        metrics = score(data, model)
        valid_metrics = score(data, model, "valid")
    meta = {"pipeline": {"name": f"{job.topology}-{job.nodes}", "aam_fingerprint": data.meta.get("aam_fingerprint"),
                         "labels": data.meta.get("labels"), "fps": data.meta.get("fps"),
                         "corpus": data.meta.get("corpus"), "aam_file": "../../aam.npz"},
            "sweep": {"job": job.to_dict(), "options": dict(options)}}
    return {"job": job.to_dict(), "model": _model_bytes(trainer, meta), "history": list(trainer.history_),
            "metrics": metrics, "valid_metrics": valid_metrics, "n_params": int(net.n_params), "epochs": int(trainer.n_epochs_),
            "best_epoch": int(trainer.best_epoch_), "stopped_early": bool(trainer.stopped_early_),
            "seconds": round(time.perf_counter() - t0, 3)}


# ----------------------------------------------------------------------------- files of a sweep

def _flatten(d, prefix: str = "") -> dict:
    out = {}
    for k, v in (d or {}).items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def settings_diff(old: Mapping, new: Mapping) -> list[str]:
    """``["train.epochs: 2 -> 3", ...]``: the settings that differ, as dotted names.

    A training option that ``old`` lacks and ``new`` has at its default is no difference: it is
    one that a later talkinghead added, whose default keeps the earlier behaviour, so an older
    sweep directory still resumes."""
    a, b = _flatten(old), _flatten(new)
    defaults = {f"train.{k}": v for k, v in json.loads(json.dumps(_train_defaults())).items()}
    return [f"{k}: {a.get(k, '(unset)')!r} -> {b.get(k, '(unset)')!r}"
            for k in sorted(set(a) | set(b))
            if a.get(k) != b.get(k) and not (k not in a and k in defaults and b[k] == defaults[k])]


def _digest(settings: Mapping) -> str:
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]


def _read_settings(out: Path) -> dict | None:
    """The ``sweep.json`` record of a sweep directory (None for a new one)."""
    path = out / SETTINGS_NAME
    if not path.exists():
        return None
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"not readable JSON ({exc})", path) from exc
    if rec.get("format") != SWEEP_FORMAT or rec.get("version") != SWEEP_VERSION or "digest" not in rec:
        raise FileFormatError(f"not a {SWEEP_FORMAT} v{SWEEP_VERSION} file", path)
    return rec


def _effective_train(train: Mapping) -> dict:
    """Training options as what they imply: the recipe resolved (optimiser, learning rate,
    momentum, z-scoring, initial weights), so that ``optimizer=None`` (the recipe's) and
    ``optimizer="adam"`` of the fast recipe compare equal, and options a later talkinghead added
    take their defaults."""
    from talkinghead.nn.recipe import resolve_recipe

    t = {**_train_defaults(), **dict(train)}
    rec = resolve_recipe(t["recipe"], t["optimizer"], t["lr"], t["momentum"])
    if t.get("targets") is not None:
        rec = {**rec, "normalise_targets": t["targets"] == "z"}
    t.update({k: rec[k] for k in ("optimizer", "lr", "momentum", "normalise_inputs", "normalise_targets",
                                  "init_std")})
    return json.loads(json.dumps(t))


def _refuse_changes(out: Path, old: Mapping | None, settings: Mapping) -> None:
    """:class:`TrainingError` naming each setting that differs from the directory's ``sweep.json``
    (only the keys ``settings`` has are compared: the AAM fingerprint is checked once it is known)."""
    if old is None:
        return
    stored = {k: v for k, v in old["settings"].items() if k in settings}
    if "aam" in settings and "fingerprint" not in settings["aam"]:
        stored["aam"] = {k: v for k, v in stored.get("aam", {}).items() if k != "fingerprint"}
    new = dict(settings, train=_effective_train(settings.get("train", {})))
    stored["train"] = _effective_train(stored.get("train", {}))
    diff = settings_diff(stored, new)
    if diff:
        raise TrainingError(f"{out} holds a sweep with other settings ({'; '.join(diff)}); use another "
                            "output directory, or the settings it was made with")


def job_dir(out_dir, job: Job) -> Path:
    return Path(out_dir) / "jobs" / job.name


def _read_finished(directory: Path, digest: str) -> dict | None:
    """The ``metrics.json`` record of a finished job in ``directory``, or None when any of its
    files is missing or unreadable or it was made with other settings (then the job is redone)."""
    from talkinghead.nn.modelio import load_model

    try:
        rec = json.loads((directory / "metrics.json").read_text(encoding="utf-8"))
        json.loads((directory / "history.json").read_text(encoding="utf-8"))
        load_model(directory / "model.npz")
    except (OSError, ValueError, ModelFileError) as exc:   # JSONDecodeError is a ValueError
        if (directory / "metrics.json").exists():
            log.warning("job %s is broken (%s): it will be run again", directory.name, exc)
        return None
    problem = _record_problem(rec, directory.name)
    if problem:
        log.warning("job %s: %s (%s): it will be run again", directory.name, problem, directory / "metrics.json")
        return None
    if rec.get("settings_digest") != digest:
        log.warning("job %s was made with other settings: it will be run again", directory.name)
        return None
    return rec


def _record_problem(rec, name: str) -> str | None:
    """Why a job's ``metrics.json`` record cannot be trusted for the job directory ``name``
    (None when it can): not an object; its ``job`` (topology, nodes, seed) or ``name`` is not the
    directory's (a file copied from another job would be counted under the wrong topology); a
    result key missing; ``metrics`` not ``{metric: number}`` (:func:`score`)."""
    if not isinstance(rec, dict):
        return f"metrics.json holds a {type(rec).__name__}, not a record"
    job = rec.get("job")
    try:
        named = Job(str(job["topology"]), int(job["nodes"]), int(job["seed"])).name
    except (TypeError, KeyError, ValueError):
        return f"its 'job' entry {job!r} is not {{topology, nodes, seed}}"
    if named != name or rec.get("name") != name:
        return f"metrics.json describes job {rec.get('name')!r} ({named}), not this directory's"
    missing = [k for k in _RESULT_KEYS if k not in rec]
    if missing:
        return f"metrics.json lacks {', '.join(missing)}"
    metrics = rec["metrics"]
    if not isinstance(metrics, dict) or not all(
            v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in metrics.values()):
        return f"its 'metrics' {str(metrics)[:60]!r} is not {{metric: number}}"
    return None


def _write_job(out_dir: Path, result: dict, digest: str) -> dict:
    """The client's half of a job: ``model.npz``, ``history.json``, then ``metrics.json`` (the
    mark of a finished job), each atomically.  Returns the ``metrics.json`` record."""
    job = Job(**result["job"])
    d = job_dir(out_dir, job)
    with atomic_write(d / "model.npz", "wb") as fh:
        fh.write(result["model"])
    write_json(d / "history.json", result["history"])
    rec = {k: v for k, v in result.items() if k not in ("model", "history")}
    rec.update(name=job.name, settings_digest=digest)
    write_json(d / "metrics.json", rec)
    return rec


#: What ``results.json`` holds of each job's ``metrics.json``, after topology, nodes and seed.
_RESULT_KEYS = ("name", "metrics", "valid_metrics", "n_params", "epochs", "best_epoch", "stopped_early", "seconds")


def collect(out_dir, digest: str) -> list[dict]:
    """Every finished job of a sweep directory (any grid), as ``results.json`` rows, in the order
    of Table 2, then nodes, then seed."""
    rows = []
    for d in sorted((Path(out_dir) / "jobs").glob("*")):
        rec = _read_finished(d, digest) if d.is_dir() else None
        if rec is not None:
            rows.append({**rec["job"], **{k: rec.get(k) for k in _RESULT_KEYS}})
    rows.sort(key=lambda r: (topology_rank(r["topology"]), r["nodes"], r["seed"]))
    return rows


def write_outputs(out_dir, rows: Sequence[Mapping], figure: bool = True) -> None:
    """``results.json``, ``table1.md``, ``table1.csv`` and (with ``figure``) ``sweep.png`` from
    the finished jobs."""
    from talkinghead.experiments import table1

    out = Path(out_dir)
    write_json(out / RESULTS_NAME, list(rows))
    if rows:
        summary = table1.summarise(rows)
        with atomic_write(out / "table1.md", "w") as fh:
            fh.write(table1.to_markdown(summary) + table1.oracle_markdown(read_oracles(out)))
        with atomic_write(out / "table1.csv", "w") as fh:
            fh.write(table1.to_csv(summary))
        if figure:
            table1.plot(summary, out / "sweep.png")


def remove_stale_temporaries(out_dir) -> int:
    """Delete the temporary files (``.<name>.<random>.tmp``, :func:`talkinghead.fileio.atomic_write`)
    that a killed sweep left in ``out_dir`` and its job directories; the files under their final
    names are whole, so nothing else needs repair.  Returns how many were removed."""
    out = Path(out_dir)
    stale = [p for d in [out, *sorted((out / "jobs").glob("*"))] if d.is_dir()
             for p in d.glob(".*.tmp*") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    if stale:
        log.info("removed %d temporary file(s) of an interrupted run", len(stale))
    return len(stale)


# ----------------------------------------------------------------------------- the sweep

@locks_directory("out_dir", "sweep")
def sweep(corpus, out_dir, topologies: Iterable[str] = TABLE2_TOPOLOGIES, nodes: Iterable[int] = TABLE1_NODES,
          seeds: Iterable[int] = (0,), train_options: Mapping | None = None, aam_params: Mapping | None = None,
          aam_sample: int | None = 20000, aam_seed: int = 0, executor: Executor | None = None,
          rescore: bool = False, progress: bool = True) -> list[dict]:
    """Run the grid ``topologies × nodes × seeds`` on ``corpus`` into ``out_dir`` (see the module
    docstring); returns the rows of ``results.json``.

    ``train_options``: fields of :class:`~talkinghead.system.settings.TrainSettings` for every job
    (all but the grid's and the AAM's, see :func:`resolve_train_options`); ``aam_params`` / ``aam_sample`` / ``aam_seed``: the AAM, as for
    ``train``.  ``executor``: any :class:`concurrent.futures.Executor`
    (:func:`.executors.local_executor`, :func:`.executors.dask_executor`, a thread pool...);
    None runs the jobs one after the other in this process.  Jobs already finished in
    ``out_dir`` are skipped; a directory made with other settings is refused
    (:class:`TrainingError`).  A job that fails is logged and the others go on; the failures are
    raised together (:class:`TrainingError`) after the finished jobs are written.
    ``rescore`` first computes the metrics of the finished jobs again from their ``model.npz``
    (after a change of :mod:`talkinghead.evaluate`; the models and histories are not touched).
    """
    from talkinghead.corpus.features import aam_fingerprint
    from talkinghead.system.features import PAPER_AAM, open_corpus
    from talkinghead.system.rundir import output_dir

    jobs = grid(topologies, nodes, seeds)
    options = resolve_train_options(train_options)
    c = open_corpus(corpus)
    out = output_dir(out_dir)
    settings = {"corpus": _corpus_key(c),
                "aam": {"params": dict(sorted(dict(PAPER_AAM if aam_params is None else aam_params).items())),
                        "sample": aam_sample, "seed": int(aam_seed)},
                "train": options}
    settings = json.loads(json.dumps(settings))
    old = _read_settings(out)
    _refuse_changes(out, old, settings)      # before the AAM: a changed setting is refused at once
    remove_stale_temporaries(out)
    _log_command(out)
    data = prepare(c, out, aam_params, aam_sample, aam_seed, progress)
    settings["aam"]["fingerprint"] = aam_fingerprint(data.aam)
    settings["labels"] = data.meta["labels"]
    _refuse_changes(out, old, settings)
    if old is None:
        digest = _digest(settings)
        write_json(out / SETTINGS_NAME, {"format": SWEEP_FORMAT, "version": SWEEP_VERSION, "settings": settings,
                                         "digest": digest, "corpus_path": data.meta["corpus"]})
    else:
        digest = old["digest"]                # the jobs of the directory carry this one

    write_oracles(out, c, data, progress)
    if rescore:
        _rescore(out, data, digest)
    todo = [j for j in jobs if _read_finished(job_dir(out, j), digest) is None]
    log.info("sweep: %d job(s), %d finished already, %d to run", len(jobs), len(jobs) - len(todo), len(todo))
    failures = []
    if todo:
        t0 = time.perf_counter()
        failures = _run(todo, data, options, executor, out, digest, progress)
        _log_run(out, executor, len(todo) - len(failures), time.perf_counter() - t0)
    rows = collect(out, digest)
    write_outputs(out, rows)
    if failures:
        raise TrainingError(f"{len(failures)} job(s) failed: " + "; ".join(f"{j.name}: {e}" for j, e in failures))
    return rows


ORACLES_NAME = "oracles.json"


def write_oracles(out: Path, corpus, data: SweepData, progress: bool = False) -> dict:
    """The oracle rows (:func:`talkinghead.system.evaluation.oracle_rows`) of the test split, with this
    sweep's AAM, in ``DIR/oracles.json`` (``{row name: metrics}``; ``{}`` for a corpus without
    oracles).  They do not depend on any job, so they are computed once per directory."""
    from talkinghead.system.evaluation import oracle_rows

    path = out / ORACLES_NAME
    if path.exists():
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            pass
    rows = oracle_rows(corpus, data.aam, "test", data.test_V, progress)
    write_json(path, rows)
    return rows


def read_oracles(out_dir) -> dict:
    """``DIR/oracles.json`` of a sweep directory (``{}`` when absent)."""
    path = Path(out_dir) / ORACLES_NAME
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else {}


def _rescore(out: Path, data: SweepData, digest: str) -> None:
    """Recompute ``metrics`` in the ``metrics.json`` of every finished job from its model."""
    from talkinghead.nn.modelio import load_model

    for d in sorted((out / "jobs").glob("*")):
        rec = _read_finished(d, digest) if d.is_dir() else None
        if rec is not None:
            model = load_model(d / "model.npz")
            rec["metrics"] = score(data, model)
            rec["valid_metrics"] = score(data, model, "valid")
            write_json(d / "metrics.json", rec)
            log.info("rescored %s", d.name)


PROVENANCE_NAME = "provenance.json"


def _log_command(out: Path) -> None:
    """Append this invocation's command, commit, date and machine
    (:func:`talkinghead.experiments.provenance.provenance`) to ``DIR/provenance.json``."""
    from talkinghead.experiments.provenance import provenance

    path = out / PROVENANCE_NAME
    try:
        done = json.loads(path.read_text(encoding="utf-8")) if path.exists() else []
    except json.JSONDecodeError:
        done = []
    write_json(path, [*done, provenance()])


def _log_run(out: Path, executor, n_done: int, seconds: float) -> dict:
    """Append this run's throughput to ``DIR/runs.json``: jobs finished, wall seconds of the job
    phase (submit to last result; the AAM and features excluded), configurations per hour, the
    executor and the load average at the end (the machine may be shared)."""
    import os

    runs_path = out / RUNS_NAME
    try:
        runs = json.loads(runs_path.read_text(encoding="utf-8")) if runs_path.exists() else []
    except json.JSONDecodeError:
        runs = []
    workers = getattr(executor, "_max_workers", None)
    client = getattr(executor, "_client", None)
    if client is not None:
        workers = len(client.scheduler_info().get("workers", {}))
    entry = {"finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "jobs": n_done,
             "seconds": round(seconds, 1), "configurations_per_hour": round(3600.0 * n_done / seconds, 2),
             "executor": "in-process" if executor is None else type(executor).__name__, "workers": workers,
             "load_average": [round(x, 2) for x in os.getloadavg()]}
    write_json(runs_path, [*runs, entry])
    log.info("ran %d job(s) in %.0f s: %.1f configurations per hour (%s, %s workers)", n_done, seconds,
             entry["configurations_per_hour"], entry["executor"], workers)
    return entry


def _run(todo, data, options, executor, out, digest, progress) -> list:
    """Submit ``todo`` to ``executor`` (None: run here), write each result as it arrives and
    refresh ``results.json`` and the tables; returns ``[(job, exception)]`` of failed jobs."""
    from tqdm.auto import tqdm

    from talkinghead.experiments.executors import ship

    failures = []
    bar = tqdm(total=len(todo), desc="sweep", unit="job", disable=not progress)

    def done(job, result):
        _write_job(out, result, digest)
        write_outputs(out, collect(out, digest), figure=False)   # the figure once, at the end
        m = result["metrics"]
        corr = "n/a" if m["correlation"] is None else f"{m['correlation']:.4g}"
        log.info("%s: shape %.4g, texture %.4g, appearance %.4g, corr %s; %d epochs, %.0f s", job.name,
                 m["shape_rmse"], m["texture_rmse"], m["appearance_rmse"], corr, result["epochs"],
                 result["seconds"])
        bar.update(1)

    try:
        if executor is None:
            for job in todo:
                try:
                    done(job, run_job(data, job, options))
                except (TrainingError, NetworkError) as exc:
                    log.error("job %s failed: %s", job.name, exc)
                    failures.append((job, exc))
            return failures
        shipped = ship(executor, data)
        futures = {executor.submit(run_job, shipped, job, options): job for job in todo}
        try:
            for fut in as_completed(futures):
                job = futures[fut]
                try:
                    result = fut.result()
                except Exception as exc:   # a failure in a worker arrives here, whatever its type
                    log.error("job %s failed: %s", job.name, exc)
                    failures.append((job, exc))
                    continue
                done(job, result)
        finally:
            for fut in futures:
                fut.cancel()
        return failures
    finally:
        bar.close()


# ----------------------------------------------------------------------------- command line

def _csv(kind):
    def parse(text: str):
        try:
            return [kind(x) for x in text.split(",") if x.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}") from None

    parse.__name__ = "list"
    return parse


def register(subparsers) -> None:
    from talkinghead._cliutil import examples, int_range

    p = subparsers.add_parser(
        "sweep", help="Tables 1-2: train and score a topology x nodes x seed grid (resumable, local or Dask)",
        description="Section 5.2: every topology of Table 2 with every node count of Table 1, trained on the "
        "same AAM and features and scored on the test split (Eqs. 16-19). Writes DIR/jobs/<TOPOLOGY>-<NODES>-"
        "s<SEED>/ (model.npz, history.json, metrics.json), DIR/results.json, DIR/table1.md, DIR/table1.csv and "
        "DIR/sweep.png. A rerun skips finished jobs and redoes broken ones; other settings are refused.",
        epilog=examples("talkinghead sweep corpus/ -o sweep/ --nodes 128 --seeds 0,1,2",
                        "talkinghead sweep corpus/ -o sweep/ --executor dask --workers 2"))
    p.add_argument("corpus", type=Path, help="corpus directory (talkinghead corpus synth / ingest)")
    p.add_argument("-o", "--output", required=True, type=Path, help="sweep directory")
    p.add_argument("--topologies", type=_csv(str), default=list(TABLE2_TOPOLOGIES),
                   help="comma-separated topologies (default: the 14 of Table 2)")
    p.add_argument("--nodes", type=_csv(int), default=list(TABLE1_NODES),
                   help="comma-separated nodes per layer (default 128,256,512)")
    p.add_argument("--seeds", type=_csv(int), default=[0], help="comma-separated seeds (default 0)")
    TrainSettings.add_arguments(p.add_argument_group("training and AAM options (as for talkinghead train)"),
                                exclude=GRID_FIELDS + NOT_IN_SWEEP)
    e = p.add_argument_group("where the jobs run")
    e.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local: a process pool (default); dask: dask.distributed (extra [distributed])")
    e.add_argument("--workers", type=int_range(1), default=1,
                   help="worker processes, each with one BLAS thread (default 1)")
    e.add_argument("--scheduler", default=None,
                   help="dask scheduler address (tcp://host:8786) to join instead of starting a LocalCluster")
    p.add_argument("--rescore", action="store_true",
                   help="first compute the metrics of the finished jobs again from their models (after an "
                   "update of the metrics); models and histories are kept")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cli)


def _cli(args) -> int:
    from talkinghead.experiments import table1
    from talkinghead.experiments.executors import dask_executor, local_executor

    settings = TrainSettings.from_args(args)
    options = {k: getattr(settings, k) for k in _train_defaults()}
    if args.scheduler and args.executor != "dask":
        raise TrainingError("--scheduler is an address of a dask cluster: add --executor dask")
    make = (lambda: dask_executor(args.workers, args.scheduler)) if args.executor == "dask" else \
        (lambda: local_executor(args.workers))
    t0 = time.perf_counter()
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    with make() as ex:
        rows = sweep(args.corpus, args.output, args.topologies, args.nodes, args.seeds, train_options=options,
                     aam_params=settings.aam_params, aam_sample=settings.aam_sample, executor=ex, rescore=args.rescore,
                     progress=not args.no_progress)
    print(table1.to_markdown(table1.summarise(rows)) if rows else "no finished job", end="")
    runs_path = Path(args.output) / RUNS_NAME
    last = json.loads(runs_path.read_text(encoding="utf-8"))[-1] if runs_path.exists() else None
    if last is not None and last["finished"] >= started:
        print(f"ran {last['jobs']} job(s) in {last['seconds']:.0f} s: {last['configurations_per_hour']:.1f} "
              f"configurations per hour ({last['executor']}, {last['workers']} workers)")
    print(f"{len(rows)} finished job(s) in {args.output}; this run took {time.perf_counter() - t0:.0f} s")
    return 0
