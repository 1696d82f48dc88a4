"""Training loop: minibatches of whole sequences, validation, early stopping, exact resume.

Section 4 of Fan et al. (2015): the network is trained by momentum SGD (Eq. 11)
on the squared error of Eq. 10, and "training stops when the validation error
shows no improvement for R epochs".  :class:`Trainer` does exactly that::

    from talkinghead.nn import Network
    from talkinghead.nn.optim import MomentumSGD
    from talkinghead.nn.train import Trainer

    net = Network.from_topology("FBB", n_in=123, n_hidden=128, n_out=87, seed=0)
    tr = Trainer(MomentumSGD(1e-6, 0.9), batch_size=16, patience=10, max_epochs=200,
                 checkpoint_dir="run1", seed=0)
    tr.fit(net, train_L, train_V, val_L, val_V)            # lists of (T_k, 3K+3) and (T_k, 87)
    tr.save_model("fbb128.npz")                            # net + normaliser + history summary

One epoch:

1. the training sequences are put in a random order drawn from the trainer's
   own ``np.random.Generator`` (seeded; its state is in every checkpoint);
2. they are cut into minibatches of ``batch_size`` whole sequences; for each,
   ``net.loss_and_grad`` gives E (Eq. 10, summed over the real frames) and its
   gradient, and the optimiser updates ``net.flat`` in place;
3. the validation error is computed (per-frame ½‖v̂ − v‖², in the normalised
   units the network is trained in; also the RMSE in target units);
4. if it is the best so far, the weights are remembered; a checkpoint holding
   everything needed to continue (weights, best weights, optimiser state,
   RNG state, counters, history) is written atomically, then the history
   files ``history.json`` and ``history.csv``;
5. training stops after ``patience`` epochs without improvement or after
   ``max_epochs``, and the best weights are put back into the network.

``fit(..., resume=True)`` continues from the checkpoint of the last finished
epoch.  Because the data order, the optimiser state and the weights all come
from the checkpoint, a run that is killed and resumed ends with the same
weights, bit for bit, as one that was never interrupted (with the same seed,
data, thread count and BLAS).

A non-finite loss or gradient stops training with :class:`TrainingError`; the
network is put back to the weights of the last good epoch and the checkpoint
on disk is left as it was.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import logging
import math
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from tqdm.auto import tqdm

from talkinghead.errors import ModelFileError, NetworkError, TrainingError
from talkinghead.fileio import atomic_write, load_npz, save_npz, write_json
from talkinghead.nn import functional as Fn
from talkinghead.nn.modelio import Model, Normaliser, model_from_arrays, model_to_arrays, save_model
from talkinghead.nn.optim import MomentumSGD, Optimizer

__all__ = ["Trainer", "improves", "CHECKPOINT_FORMAT", "CHECKPOINT_VERSION", "sequence_sse", "minibatches", "data_fingerprint"]

log = logging.getLogger(__name__)

CHECKPOINT_FORMAT = "talkinghead.nn.checkpoint"
CHECKPOINT_VERSION = 1
CHECKPOINT_NAME = "checkpoint.npz"
HISTORY_JSON = "history.json"
HISTORY_CSV = "history.csv"
HISTORY_FIELDS = ("epoch", "train_loss", "val_loss", "val_rmse", "grad_norm", "best", "time", "elapsed")


# ---------------------------------------------------------------------------
# Small pure helpers
# ---------------------------------------------------------------------------


def sequence_sse(y_hat: Sequence[np.ndarray], y: Sequence[np.ndarray]) -> tuple[float, int]:
    """Eq. 10 over a list of sequences: ``(½ Σ_k Σ_t ‖ŷ_kt − y_kt‖², number of frames)``.

    ``y_hat[k]`` and ``y[k]`` are (T_k, D); the sum is accumulated in float64.
    """
    total, frames = 0.0, 0
    for a, b in zip(y_hat, y):
        d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
        total += 0.5 * float(np.einsum("ij,ij->", d, d))
        frames += d.shape[0]
    return total, frames


def frame_rmse(y_hat: Sequence[np.ndarray], y: Sequence[np.ndarray]) -> float:
    """Eq. 18 over a list of sequences: ``(1/N) Σ_k Σ_t sqrt( ‖ŷ_kt − y_kt‖² / D )`` (the per-frame
    RMSE averaged over all ``N`` frames), in the units of ``y``."""
    total, frames = 0.0, 0
    for a, b in zip(y_hat, y):
        d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
        total += float(np.sqrt(np.einsum("ij,ij->i", d, d) / d.shape[1]).sum())
        frames += d.shape[0]
    return total / max(frames, 1)


#: What early stopping watches (:class:`Trainer` ``stop_on``).
STOP_ON = ("loss", "rmse")


def minibatches(n: int, batch_size: int, rng: np.random.Generator) -> list[np.ndarray]:
    """A random order of the ``n`` sequence indices, cut into consecutive groups of ``batch_size``
    (the last one may be smaller).  Draws exactly one ``rng.permutation(n)``."""
    order = rng.permutation(n)
    return [order[i:i + batch_size] for i in range(0, n, batch_size)]


def data_fingerprint(xs, ys) -> str:
    """SHA-256 over the shapes, dtypes and bytes of the training data (to refuse resuming on other data)."""
    h = hashlib.sha256()
    for seqs in (xs, ys):
        h.update(str(len(seqs)).encode())
        for s in seqs:
            a = np.ascontiguousarray(s)
            h.update(f"{a.shape}{a.dtype.str}".encode())
            h.update(a.tobytes())
    return h.hexdigest()


def _check_data(xs, ys, n_in: int, n_out: int, what: str) -> None:
    """Clear errors for mismatched lists, lengths or feature sizes (naming the sequence)."""
    if len(xs) != len(ys):
        raise NetworkError(f"{what}: {len(xs)} input sequences but {len(ys)} target sequences")
    xs = Fn.check_sequences(xs, n_in, f"{what} input", finite=True)
    ys = Fn.check_sequences(ys, n_out, f"{what} target", finite=True)
    for k, (x, y) in enumerate(zip(xs, ys)):
        if x.shape[0] != y.shape[0]:
            raise NetworkError(f"{what} sequence {k}: {x.shape[0]} input frames but {y.shape[0]} target frames")


def improves(val: float, best: float, min_delta: float = 0.0, relative: bool = False) -> bool:
    """Early stopping's test of "an obvious change" (Section 4's R epochs count epochs without one):
    ``val < best − δ`` with ``δ = min_delta`` (absolute) or ``δ = min_delta · best`` (``relative``).
    The first epoch (``best`` infinite) always improves on nothing."""
    if not math.isfinite(best):
        return val < best
    return val < best - (min_delta * abs(best) if relative else min_delta)


def _write_history_csv(path: Path, history: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=HISTORY_FIELDS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for rec in history:
        w.writerow({k: ("" if rec.get(k) is None else rec.get(k)) for k in HISTORY_FIELDS})
    with atomic_write(path, "w") as fh:
        fh.write(buf.getvalue())


# ---------------------------------------------------------------------------
# Trainer
# ---------------------------------------------------------------------------


class Trainer:
    """Minibatch training of a :class:`talkinghead.nn.Network` with early stopping (Section 4).

    Parameters
    ----------
    optimizer:
        An :class:`~talkinghead.nn.optim.Optimizer`; default ``MomentumSGD(1e-6, 0.9)`` (the paper's).
        It is copied at the start of :meth:`fit` (the copy is ``optimizer_``).
    batch_size:
        Whole sequences per minibatch.
    max_epochs:
        Upper limit on the number of epochs.
    patience:
        Stop after this many epochs without a new best validation error (the paper's R).
    normalise_inputs, normalise_targets:
        Z-score inputs / targets with mean and std of the training set (stored with the model).
    min_delta:
        A validation error must beat the best by more than this to count as an improvement.
    relative_delta:
        Read ``min_delta`` as a fraction of the best validation error so far (0.01: an epoch must
        lower it by more than 1 %) instead of an absolute amount (:func:`improves`).
    stop_on:
        What "validation error" means for early stopping and the best epoch: ``"loss"`` (default:
        the training loss Eq. 10 per frame on the validation split, on the trainer's target scale,
        so the stopping rule watches the objective being minimised) or ``"rmse"`` (Eq. 18, the
        per-frame RMSE of the *raw* targets, :func:`frame_rmse`: the reported metric, so that with
        z-scored targets the loss, the stopping rule and the metric still agree on what is better).
    seed:
        Seed of the generator that orders the training sequences.
    checkpoint_dir:
        Directory for ``checkpoint.npz``, ``history.json``, ``history.csv`` (None: keep nothing on disk).
    progress:
        Show a tqdm progress bar over epochs.
    callbacks:
        Callables ``cb(event, info)``; ``event`` is ``"batch_end"`` (info: epoch, batch, loss,
        grad_norm) or ``"epoch_end"`` (info: the epoch's history record).  An exception raised in a
        callback (e.g. ``KeyboardInterrupt``) propagates and aborts training like a kill would.

    Learned attributes
    ------------------
    ``net_`` (the trained network, best weights), ``normaliser_``, ``optimizer_``, ``history_``
    (list of per-epoch dicts), ``best_epoch_``, ``best_val_loss_``, ``n_epochs_``, ``stopped_early_``.
    """

    def __init__(
        self,
        optimizer: Optimizer | None = None,
        batch_size: int = 16,
        max_epochs: int = 100,
        patience: int = 10,
        normalise_inputs: bool = True,
        normalise_targets: bool = True,
        min_delta: float = 0.0,
        seed: int = 0,
        checkpoint_dir=None,
        progress: bool = True,
        callbacks: Sequence[Callable] = (),
        relative_delta: bool = False,
        stop_on: str = "loss",
    ):
        if stop_on not in STOP_ON:
            raise NetworkError(f"stop_on must be one of {STOP_ON}, got {stop_on!r}")
        self.stop_on = stop_on
        if batch_size < 1:
            raise NetworkError(f"batch_size must be >= 1, got {batch_size}")
        if max_epochs < 1:
            raise NetworkError(f"max_epochs must be >= 1, got {max_epochs}")
        if patience < 1:
            raise NetworkError(f"patience must be >= 1, got {patience}")
        self.optimizer = optimizer if optimizer is not None else MomentumSGD(1e-6, 0.9)
        self.batch_size = int(batch_size)
        self.max_epochs = int(max_epochs)
        self.patience = int(patience)
        self.normalise_inputs = bool(normalise_inputs)
        self.normalise_targets = bool(normalise_targets)
        if not float(min_delta) >= 0:
            raise NetworkError(f"min_delta must be >= 0, got {min_delta!r}")
        self.min_delta = float(min_delta)
        self.relative_delta = bool(relative_delta)
        self.seed = int(seed)
        self.checkpoint_dir = None if checkpoint_dir is None else Path(checkpoint_dir)
        self.progress = bool(progress)
        self.callbacks = list(callbacks)

    # -- paths ---------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path | None:
        return None if self.checkpoint_dir is None else self.checkpoint_dir / CHECKPOINT_NAME

    def _settings(self) -> dict:
        """The parameters a resumed run must share with the original one."""
        return {
            "batch_size": self.batch_size,
            "patience": self.patience,
            "normalise_inputs": self.normalise_inputs,
            "normalise_targets": self.normalise_targets,
            "min_delta": self.min_delta,
            "relative_delta": self.relative_delta,
            **({"stop_on": self.stop_on} if self.stop_on != "loss" else {}),
            "seed": self.seed,
            "optimizer": self.optimizer.get_params(),
        }

    # -- the public entry point ------------------------------------------------
    def fit(self, net, xs, ys, val_xs=None, val_ys=None, resume: bool = False) -> "Trainer":
        """Train ``net`` in place on lists of (T_k, n_in) inputs ``xs`` and (T_k, n_out) targets ``ys``.

        ``val_xs, val_ys``: validation sequences for early stopping (without them the
        training loss is used, with a warning).  ``resume=True`` continues from
        ``checkpoint_dir/checkpoint.npz`` if it exists (else starts afresh); the
        network, data and settings must be those of the original run.
        Returns ``self``; ``net`` ends with the best weights.
        """
        cfg = net.config
        n_in, n_out = int(cfg["n_in"]), int(cfg["n_out"])
        _check_data(xs, ys, n_in, n_out, "training")
        has_val = val_xs is not None
        if has_val:
            _check_data(val_xs, val_ys, n_in, n_out, "validation")
        else:
            log.warning("no validation set: early stopping watches the training loss")
        fingerprint = data_fingerprint(xs, ys)

        self.net_ = net
        self.optimizer_ = copy.deepcopy(self.optimizer)
        ckpt = self.checkpoint_path
        if resume and ckpt is not None and ckpt.exists():
            state = self._load_checkpoint(ckpt, net, fingerprint)
        else:
            if resume:
                log.info("resume requested but no checkpoint at %s: starting afresh", ckpt)
            state = self._fresh_state(net, xs, ys)

        dtype = net.dtype
        nz = self.normaliser_
        txs, tys = nz.transform_x(xs, dtype=dtype), nz.transform_y(ys, dtype=dtype)
        if has_val:
            vxs, vys = nz.transform_x(val_xs, dtype=dtype), nz.transform_y(val_ys, dtype=dtype)
            raw_vys = val_ys
        else:
            vxs, vys, raw_vys = txs, tys, ys

        # the loop condition (not the checkpoint's "finished" flag) decides, so a run that hit
        # max_epochs can be resumed with a larger max_epochs
        self._run(net, txs, tys, vxs, vys, raw_vys, state, fingerprint, has_val)
        net.flat[...] = state["best_flat"]
        self.history_ = state["history"]
        self.best_epoch_ = state["best_epoch"]
        self.best_val_loss_ = state["best_val"]
        self.n_epochs_ = state["epoch"]
        self.stopped_early_ = state["bad_epochs"] >= self.patience
        return self

    # -- state -----------------------------------------------------------------
    def _fresh_state(self, net, xs, ys) -> dict:
        self.normaliser_ = Normaliser(self.normalise_inputs, self.normalise_targets).fit(xs, ys)
        self.rng_ = np.random.default_rng(self.seed)
        return {
            "epoch": 0,
            "best_epoch": 0,
            "best_val": math.inf,
            "bad_epochs": 0,
            "best_flat": net.flat.copy(),
            "history": [],
            "elapsed": 0.0,
            "finished": False,
        }

    def _save_checkpoint(self, net, state: dict, fingerprint: str) -> None:
        arrays, meta = model_to_arrays(net, self.normaliser_)
        names = list(net.params.keys())
        # best weights are kept as the flat vector (same layout as net.flat, whose order the
        # current network defines; the checkpoint is only ever read back by this library)
        arrays["best/flat"] = state["best_flat"]
        opt_state = self.optimizer_.state_dict()
        opt_scalars = {}
        for k, v in opt_state.items():
            if isinstance(v, np.ndarray):
                arrays["optim/" + k] = v
            else:
                opt_scalars[k] = v
        meta.update({
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "param_names": names,
            "settings": self._settings(),
            "optimizer_state": opt_scalars,
            "rng_state": self.rng_.bit_generator.state,
            "fingerprint": fingerprint,
            "epoch": state["epoch"],
            "best_epoch": state["best_epoch"],
            "best_val": None if not math.isfinite(state["best_val"]) else state["best_val"],
            "bad_epochs": state["bad_epochs"],
            "history": state["history"],
            "elapsed": state["elapsed"],
            "finished": state["finished"],
        })
        save_npz(self.checkpoint_path, arrays, meta)

    def _load_checkpoint(self, path: Path, net, fingerprint: str) -> dict:
        arrays, meta = load_npz(path, CHECKPOINT_FORMAT, (CHECKPOINT_VERSION,))
        if meta.get("config") != net.config:
            raise ModelFileError(f"checkpoint is for network {meta.get('config')}, not {net.config}", path)
        saved = dict(meta.get("settings") or {})
        saved.setdefault("relative_delta", False)  # checkpoints written before it existed
        if saved != self._settings():
            raise ModelFileError(
                f"checkpoint was written with trainer settings {meta.get('settings')}, "
                f"but this trainer has {self._settings()}", path)
        if meta.get("fingerprint") != fingerprint:
            raise ModelFileError("checkpoint was written for different training data", path)
        loaded, normaliser = model_from_arrays(arrays, meta, path)
        if loaded.flat.shape != net.flat.shape:
            raise ModelFileError("checkpoint parameter vector does not fit the network", path)
        net.flat[...] = loaded.flat
        self.normaliser_ = normaliser
        opt_state = dict(meta["optimizer_state"])
        opt_state.update({k[len("optim/"):]: v for k, v in arrays.items() if k.startswith("optim/")})
        self.optimizer_.load_state_dict(opt_state)
        self.rng_ = np.random.default_rng()
        self.rng_.bit_generator.state = meta["rng_state"]
        best_flat = arrays["best/flat"]
        if best_flat.shape != net.flat.shape or best_flat.dtype != net.flat.dtype:
            raise ModelFileError("best-weights vector in the checkpoint does not fit the network", path)
        log.info("resuming from %s after epoch %d", path, meta["epoch"])
        return {
            "epoch": int(meta["epoch"]),
            "best_epoch": int(meta["best_epoch"]),
            "best_val": math.inf if meta["best_val"] is None else float(meta["best_val"]),
            "bad_epochs": int(meta["bad_epochs"]),
            "best_flat": best_flat.copy(),
            "history": list(meta["history"]),
            "elapsed": float(meta["elapsed"]),
            "finished": bool(meta["finished"]),
        }

    def _write_history(self, history: list[dict]) -> None:
        write_json(self.checkpoint_dir / HISTORY_JSON, history)
        _write_history_csv(self.checkpoint_dir / HISTORY_CSV, history)

    def _emit(self, event: str, info: dict) -> None:
        for cb in self.callbacks:
            cb(event, info)

    # -- the loop ------------------------------------------------------------
    def _run(self, net, txs, tys, vxs, vys, raw_vys, state, fingerprint, has_val) -> None:
        n = len(txs)
        opt = self.optimizer_
        bar = tqdm(total=self.max_epochs, initial=state["epoch"], disable=not self.progress,
                   desc="training", unit="epoch", leave=False)
        try:
            while state["epoch"] < self.max_epochs and state["bad_epochs"] < self.patience:
                epoch = state["epoch"] + 1
                t0 = time.perf_counter()
                good_flat = net.flat.copy()
                total, frames, norms = 0.0, 0, []
                for b, idx in enumerate(minibatches(n, self.batch_size, self.rng_)):
                    bx = [txs[i] for i in idx]
                    by = [tys[i] for i in idx]
                    E, _ = net.loss_and_grad(bx, by)
                    E = float(E)
                    if not math.isfinite(E) or not np.all(np.isfinite(net.grad)):
                        net.flat[...] = good_flat
                        where = f"epoch {epoch}, minibatch {b + 1}"
                        kept = (f"checkpoint {self.checkpoint_path} (epoch {state['epoch']}) is kept"
                                if self.checkpoint_path is not None else "no checkpoint directory was set")
                        what = "loss" if not math.isfinite(E) else "gradient"
                        raise TrainingError(
                            f"the {what} became non-finite (E={E}) at {where}; the network is back at the "
                            f"weights after epoch {state['epoch']}; {kept}. Try a smaller learning rate "
                            f"or gradient clipping (clip_norm).")
                    norm = opt.step(net.flat, net.grad)
                    total += E
                    frames += sum(x.shape[0] for x in bx)
                    norms.append(norm)
                    self._emit("batch_end", {"epoch": epoch, "batch": b + 1, "loss": E, "grad_norm": norm})
                if not np.all(np.isfinite(net.flat)):
                    net.flat[...] = good_flat
                    raise TrainingError(f"the weights became non-finite in epoch {epoch}; back at epoch "
                                        f"{state['epoch']}")
                train_loss = total / frames
                y_hat = net.predict(vxs)
                sse, vframes = sequence_sse(y_hat, vys)
                val_loss = sse / vframes
                if not math.isfinite(val_loss):
                    net.flat[...] = good_flat
                    raise TrainingError(f"the validation error became non-finite in epoch {epoch}")
                raw_hat = self.normaliser_.inverse_y(y_hat)
                raw_sse, _ = sequence_sse(raw_hat, raw_vys)
                val_rmse = math.sqrt(2.0 * raw_sse / (vframes * vys[0].shape[1]))
                crit = val_loss if self.stop_on == "loss" else frame_rmse(raw_hat, raw_vys)
                improved = improves(crit, state["best_val"], self.min_delta, self.relative_delta)
                if improved:
                    state["best_val"], state["best_epoch"], state["bad_epochs"] = crit, epoch, 0
                    state["best_flat"] = net.flat.copy()
                else:
                    state["bad_epochs"] += 1
                dt = time.perf_counter() - t0
                state["elapsed"] += dt
                state["epoch"] = epoch
                rec = {
                    "epoch": epoch,
                    "train_loss": train_loss,
                    "val_loss": val_loss if has_val else None,
                    "val_rmse": val_rmse if has_val else None,
                    "grad_norm": float(np.mean(norms)),
                    "best": bool(improved),
                    "time": dt,
                    "elapsed": state["elapsed"],
                }
                state["history"].append(rec)
                stop = state["epoch"] >= self.max_epochs or state["bad_epochs"] >= self.patience
                state["finished"] = stop
                if self.checkpoint_dir is not None:
                    self._save_checkpoint(net, state, fingerprint)
                    self._write_history(state["history"])
                log.info("epoch %d: train %.6g  val %.6g%s", epoch, train_loss, val_loss, "  *" if improved else "")
                bar.update(1)
                bar.set_postfix(train=f"{train_loss:.4g}", val=f"{val_loss:.4g}", best=state["best_epoch"])
                self._emit("epoch_end", rec)
        finally:
            bar.close()

    # -- convenience -------------------------------------------------------------
    def model(self) -> Model:
        """The trained network with its normaliser and a summary of the run, as a :class:`Model`."""
        return Model(net=self.net_, normaliser=self.normaliser_, meta=self.summary())

    def summary(self) -> dict:
        """JSON-serialisable description of the finished run (stored in saved models)."""
        return {
            "trainer": self._settings(),
            "best_epoch": self.best_epoch_,
            "best_val_loss": self.best_val_loss_ if math.isfinite(self.best_val_loss_) else None,
            "n_epochs": self.n_epochs_,
            "stopped_early": self.stopped_early_,
        }

    def save_model(self, path, meta: dict | None = None) -> Path:
        """Write the trained network + normaliser + :meth:`summary` (+ ``meta``) with :func:`save_model`."""
        m = {"training": self.summary()}
        m.update(meta or {})
        return save_model(path, self.net_, self.normaliser_, m)
