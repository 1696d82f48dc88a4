"""Minimum generation error (MGE) refinement of the state means (Wu & Wang, ICASSP 2006;
Wang et al., ICASSP 2011 — the paper's reference [9]).

For one utterance with state sequence fixed by the labels (exactly as at synthesis:
:meth:`talkinghead.hmm.model.PhoneHMMs.state_sequence`), the generated trajectory is linear in
the stacked state means ``μ`` (rows of ``W c``, see :mod:`talkinghead.hmm.mlpg`):

    c̄ = P⁻¹ Wᵀ U⁻¹ μ,      P = Wᵀ U⁻¹ W,

and the generation error is measured where the data are — at the video-frame centres, through
the read-out ``R`` ``(T, r·T)`` of :func:`talkinghead.hmm.features.readout_matrix`:

    D = Σ_t ‖(R c̄)_t − v_t‖².

Its gradient costs O(T) per utterance and reuses the banded Cholesky factor of MLPG: solve
``P g = Rᵀ (v − R c̄)`` (the issue's ``P g = c − c̄`` with the read-out), then
``∂D/∂μ = −2 U⁻¹ W g``, summed over the frames of each state (:func:`generation_error`).

:class:`MGE` runs full-batch gradient descent on the training utterances with a decaying step
``η_k = η₀ / (1 + k / τ)`` and a diagonal preconditioner (each state's gradient scaled by its
variance and divided by its frame count, so the step has the units of the features), keeps the
means of the best validation generation error and stops when that has not improved for
``patience`` epochs.  Variances are not refined.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import scipy.sparse as sp

from talkinghead.errors import NetworkError
from talkinghead.hmm.features import readout_matrix, split_blocks
from talkinghead.hmm.mlpg import generate

log = logging.getLogger(__name__)

__all__ = ["MGE", "generation_error", "total_generation_error"]


def generation_error(hmms, L: np.ndarray, V: np.ndarray, gradient: bool = True
                     ) -> tuple[float, np.ndarray | None, np.ndarray]:
    """``D = Σ_t ‖(R c̄)_t − v_t‖²`` of one utterance, its gradient with respect to every state
    mean ``(M, S, 3D)`` (None unless ``gradient``), and the frames per state ``(M, S)``.
    ``L`` ``(T, 3K+3)``, ``V`` ``(T, D)``."""
    states = hmms.state_sequence(L)
    mean, var = hmms.frame_statistics(states)
    gen = generate(mean, var, hmms.windows)
    R = readout_matrix(len(L), hmms.upsample)
    resid = np.asarray(R @ gen.c) - V  # (T, D)
    err = float(np.einsum("ij,ij->", resid, resid))
    M, S, E = hmms.means_.shape
    counts = np.bincount(states, minlength=M * S).reshape(M, S).astype(np.float64)
    if not gradient:
        return err, None, counts
    g = gen.solve(np.asarray(R.T @ (-resid)))  # P g = Rᵀ (v − R c̄)
    G_rows = -2.0 * gen.precision_rows * np.asarray(gen.W @ g)  # (3·rT, D): ∂D/∂μ per row of W c
    n_win = G_rows.shape[0] // len(g)
    G = np.concatenate(np.split(G_rows, n_win, axis=0), axis=1)  # (rT, 3D) column blocks
    A = sp.csr_matrix((np.ones(len(states)), (states, np.arange(len(states)))), shape=(M * S, len(states)))
    return err, np.asarray(A @ G).reshape(M, S, E), counts


def total_generation_error(hmms, Ls, Vs) -> tuple[float, int]:
    """``(Σ_utterances D, number of values)`` over a list of utterances (RMSE = sqrt(D / n))."""
    total, n = 0.0, 0
    for L, V in zip(Ls, Vs):
        total += generation_error(hmms, L, V, gradient=False)[0]
        n += V.size
    return total, n


class MGE:
    """Minimum-generation-error training of the state means (module text).

    Parameters: ``epochs`` (maximum), ``lr`` (η₀), ``decay`` (τ, epochs per halving of the
    step), ``patience`` (epochs without a better validation error before stopping).
    Learned: ``history_`` (per epoch: step, train and validation RMSE), ``before_`` / ``after_``
    (train and validation generation RMSE), ``best_epoch_``.
    """

    def __init__(self, epochs: int = 10, lr: float = 0.5, decay: float = 5.0, patience: int = 2):
        self.epochs = epochs
        self.lr = lr
        self.decay = decay
        self.patience = patience

    def get_params(self) -> dict:
        return {"epochs": self.epochs, "lr": self.lr, "decay": self.decay, "patience": self.patience}

    @staticmethod
    def _rmse(hmms, Ls, Vs) -> float | None:
        if not Ls:
            return None
        e, n = total_generation_error(hmms, Ls, Vs)
        return math.sqrt(e / n)

    def fit(self, hmms, Ls, Vs, val_Ls=None, val_Vs=None):
        """Refine ``hmms.means_`` in place on ``Ls``/``Vs`` (lists of ``(T_k, 3K+3)`` / ``(T_k, D)``),
        stopping on the validation lists (or the training error without them).  Returns ``hmms``."""
        if not Ls:
            raise NetworkError("MGE needs training utterances")
        val_Ls, val_Vs = (list(val_Ls or []), list(val_Vs or []))
        watch = (val_Ls, val_Vs) if val_Ls else (Ls, Vs)
        tr0, va0 = self._rmse(hmms, Ls, Vs), self._rmse(hmms, val_Ls, val_Vs)
        best, best_err, bad = hmms.means_.copy(), self._rmse(hmms, *watch), 0
        self.history_ = [{"epoch": 0, "step": 0.0, "train_rmse": tr0, "valid_rmse": va0}]
        self.best_epoch_ = 0
        log.info("MGE before: train RMSE %.6g, validation RMSE %s", tr0, va0)
        for k in range(1, self.epochs + 1):
            eta = self.lr / (1.0 + (k - 1) / self.decay)
            grad = np.zeros_like(hmms.means_)
            counts = np.zeros(hmms.means_.shape[:2])
            for L, V in zip(Ls, Vs):
                _, g, c = generation_error(hmms, L, V)
                grad += g
                counts += c
            hmms.means_ -= eta * hmms.variances_ * grad / np.maximum(counts, 1.0)[..., None]
            tr, va = self._rmse(hmms, Ls, Vs), self._rmse(hmms, val_Ls, val_Vs)
            self.history_.append({"epoch": k, "step": eta, "train_rmse": tr, "valid_rmse": va})
            log.info("MGE epoch %d (step %.3g): train RMSE %.6g, validation RMSE %s", k, eta, tr, va)
            err = va if val_Ls else tr
            if err < best_err:
                best, best_err, bad, self.best_epoch_ = hmms.means_.copy(), err, 0, k
            else:
                bad += 1
                if bad >= self.patience:
                    break
        hmms.means_ = best
        self.before_ = {"train_rmse": tr0, "valid_rmse": va0}
        self.after_ = {"train_rmse": self._rmse(hmms, Ls, Vs), "valid_rmse": self._rmse(hmms, val_Ls, val_Vs)}
        return hmms
