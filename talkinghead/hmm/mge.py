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

:class:`MGE` runs full-batch gradient descent on the training utterances.  The direction is the
gradient preconditioned by the state variances and divided by the state's frame count,
``p = Σ ⊙ ∂D/∂μ / n`` (plain gradients diverge or crawl: the dynamic means move the trajectory far
more per unit than the static ones).  ``D`` is exactly quadratic in the means, so the best step
along ``p`` is known in closed form, ``η* = Σ a·b / Σ b·b`` with ``a = R c̄ − v`` and
``b = R P⁻¹ Wᵀ U⁻¹ p`` (one more MLPG pass over the utterances), and the training error after the
step is ``Σ a·a − 2η Σ a·b + η² Σ b·b`` without another pass; the step taken is that, shrunk by a
decaying factor ``ρ_k = ρ₀ / (1 + (k − 1)/τ)`` (``lr`` = ρ₀; ρ < 2 never raises the training
error).  The means of the best validation generation error are kept, and training stops when it
has not improved for ``patience`` epochs.

With ``variances=True`` (the paper's reference trains both) each epoch then takes a step on the
log variances: ``∂D/∂ log σ²_r = 2 λ_r (W g)_r (μ_r − (W c̄)_r)`` per row of ``W c`` (the
generated trajectory moves with the precisions through ``P⁻¹ w_r (μ_r − w_rᵀ c̄)``), summed per
state and divided by its frames, scaled so the largest change is ``var_step`` in log units and
halved until the training error falls (D is not quadratic in the variances, so this step is
searched, one MLPG pass per trial).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from talkinghead.errors import NetworkError
from talkinghead.hmm.features import readout_matrix, split_blocks
from talkinghead.hmm.mlpg import Generation, generate

log = logging.getLogger(__name__)

__all__ = ["MGE", "generation_error", "total_generation_error"]


def _fmt(value) -> str:
    """A validation figure for the log: 6 significant digits, or "n/a" without a validation split."""
    return "n/a" if value is None else f"{value:.6g}"


@dataclass
class _Utterance:
    """One utterance's generation: the state per HMM frame ``(r·T,)``, the MLPG solve (with its
    factors), the read-out R ``(T, r·T)`` and the residual ``a = R c̄ − v`` ``(T, D)``."""

    states: np.ndarray
    gen: Generation
    R: sp.csr_matrix
    resid: np.ndarray


def _generate(hmms, L: np.ndarray, V: np.ndarray) -> _Utterance:
    states = hmms.state_sequence(L)
    mean, var = hmms.frame_statistics(states)
    gen = generate(mean, var, hmms.windows)
    R = readout_matrix(len(L), hmms.upsample)
    return _Utterance(states, gen, R, np.asarray(R @ gen.c) - V)


def _per_state(hmms, u: _Utterance, rows: np.ndarray) -> np.ndarray:
    """Per-row values ``(n_win·rT, D)`` (the layout of ``W c``) summed over the frames of each
    state -> the shape of ``means_``."""
    E = hmms.means_.shape[-1]
    P = hmms.means_.size // E
    G = np.concatenate(np.split(rows, rows.shape[0] // len(u.states), axis=0), axis=1)  # (rT, 3D) blocks
    A = sp.csr_matrix((np.ones(len(u.states)), (u.states, np.arange(len(u.states)))), shape=(P, len(u.states)))
    return np.asarray(A @ G).reshape(hmms.means_.shape)


def _gradient(hmms, u: _Utterance, variances: bool = False):
    """``∂D/∂μ`` (the shape of ``means_``): solve ``P g = Rᵀ (v − R c̄)`` with the MLPG factor,
    then ``−2 U⁻¹ W g`` per row of ``W c``, summed over the frames of each state.  With
    ``variances`` also ``∂D/∂ log σ²``: since ``∂c̄/∂λ_r = P⁻¹ w_r (μ_r − w_rᵀ c̄)`` for the
    precision ``λ_r = 1/σ²_r`` of row r, ``∂D/∂ log σ²_r = 2 λ_r (W g)_r (μ_r − (W c̄)_r)``."""
    g = u.gen.solve(np.asarray(u.R.T @ (-u.resid)))
    Wg = np.asarray(u.gen.W @ g)                                        # (n_win·rT, D)
    G_mu = _per_state(hmms, u, -2.0 * u.gen.precision_rows * Wg)
    if not variances:
        return G_mu
    E = hmms.means_.shape[-1]
    n_win = E // u.resid.shape[1]
    mu_rows = split_blocks(hmms.means_.reshape(-1, E)[u.states], n_win)
    G_s = _per_state(hmms, u, 2.0 * u.gen.precision_rows * Wg * (mu_rows - np.asarray(u.gen.W @ u.gen.c)))
    return G_mu, G_s


def generation_error(hmms, L: np.ndarray, V: np.ndarray, gradient: bool = True, variances: bool = False
                     ) -> tuple[float, np.ndarray | None, np.ndarray]:
    """``D = Σ_t ‖(R c̄)_t − v_t‖²`` of one utterance, its gradient with respect to every state
    mean (the shape of ``means_``; None unless ``gradient``; with ``variances`` the pair
    ``(∂D/∂μ, ∂D/∂ log σ²)``), and the frames per state.  ``L`` ``(T, 3K+3)``, ``V`` ``(T, D)``."""
    u = _generate(hmms, L, V)
    counts = np.bincount(u.states, minlength=hmms.means_.size // hmms.means_.shape[-1])
    counts = counts.reshape(hmms.means_.shape[:-1]).astype(np.float64)
    err = float(np.einsum("ij,ij->", u.resid, u.resid))
    return err, (_gradient(hmms, u, variances) if gradient else None), counts


def _line_search_terms(hmms, u: _Utterance, p: np.ndarray) -> tuple[float, float]:
    """``(a·b, b·b)`` of one utterance for the exact step along direction ``p`` ``(M, S, 3D)``:
    ``a = R c̄ − v``, ``b = R P⁻¹ Wᵀ U⁻¹ p_frames`` (the change of the read-out per unit step,
    solved with the utterance's MLPG factor)."""
    n_win = hmms.means_.shape[-1] // u.resid.shape[1]
    p_rows = split_blocks(p.reshape(-1, p.shape[-1])[u.states], n_win)
    b = np.asarray(u.R @ u.gen.solve(np.asarray(u.gen.W.T @ (u.gen.precision_rows * p_rows))))
    return float(np.einsum("ij,ij->", u.resid, b)), float(np.einsum("ij,ij->", b, b))


def total_generation_error(hmms, Ls, Vs) -> tuple[float, int]:
    """``(Σ_utterances D, number of values)`` over a list of utterances (RMSE = sqrt(D / n))."""
    total, n = 0.0, 0
    for L, V in zip(Ls, Vs):
        total += generation_error(hmms, L, V, gradient=False)[0]
        n += V.size
    return total, n


class MGE:
    """Minimum-generation-error training of the state means (module text).

    Parameters: ``epochs`` (maximum), ``lr`` (ρ₀, the first step as a fraction of the exact
    line-search step), ``decay`` (τ: the factor halves after τ epochs), ``patience`` (epochs without a better validation error before stopping).
    Learned: ``history_`` (per epoch: factor ρ, step η, train and validation RMSE), ``before_`` / ``after_``
    (train and validation generation RMSE), ``best_epoch_``.
    """

    def __init__(self, epochs: int = 10, lr: float = 1.0, decay: float = 5.0, patience: int = 2,
                 variances: bool = False, var_step: float = 0.1):
        self.variances = variances
        self.var_step = var_step
        self.epochs = epochs
        self.lr = lr
        self.decay = decay
        self.patience = patience

    def get_params(self) -> dict:
        return {"epochs": self.epochs, "lr": self.lr, "decay": self.decay, "patience": self.patience,
                "variances": self.variances, "var_step": self.var_step}

    def _variance_step(self, hmms, Ls, Vs, grad_s, counts, tr: float) -> float:
        """One descent step on the log variances along ``−∂D/∂ log σ² / n_state``, scaled so
        that the largest change is ``var_step`` (a factor e^0.1 ≈ 1.1 by default) and halved up
        to three times until the training error falls below ``tr``; no step if it never does.
        Returns the training RMSE after it."""
        p = grad_s / np.maximum(counts.reshape(hmms.means_.shape[:-1]), 1.0)[..., None]
        top = float(np.abs(p).max())
        if top == 0:
            return tr
        old = hmms.variances_
        step = self.var_step / top
        for _ in range(4):
            hmms.variances_ = old * np.exp(-step * p)
            new = self._rmse(hmms, Ls, Vs)
            if new < tr:
                return new
            step /= 2
        hmms.variances_ = old
        return tr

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
        best, best_err, bad = (hmms.means_.copy(), hmms.variances_.copy()), self._rmse(hmms, *watch), 0
        self.history_ = [{"epoch": 0, "rho": 0.0, "step": 0.0, "train_rmse": tr0, "valid_rmse": va0}]
        self.best_epoch_ = 0
        log.info("MGE before: train RMSE %.6g, validation RMSE %s", tr0, _fmt(va0))
        for k in range(1, self.epochs + 1):
            rho = self.lr / (1.0 + (k - 1) / self.decay)
            P = hmms.means_.size // hmms.means_.shape[-1]
            grad, grad_s, counts, aa = np.zeros_like(hmms.means_), np.zeros_like(hmms.means_), np.zeros(P), 0.0
            for L, V in zip(Ls, Vs):  # pass 1: the gradient (utterances are not kept: memory O(one))
                u = _generate(hmms, L, V)
                if self.variances:
                    g_mu, g_s = _gradient(hmms, u, True)
                    grad += g_mu
                    grad_s += g_s
                else:
                    grad += _gradient(hmms, u)
                counts += np.bincount(u.states, minlength=P)
                aa += float(np.einsum("ij,ij->", u.resid, u.resid))
            p = hmms.variances_ * grad / np.maximum(counts.reshape(hmms.means_.shape[:-1]), 1.0)[..., None]
            # pass 2: the exact step along p (one more MLPG per utterance)
            ab, bb = map(sum, zip(*(_line_search_terms(hmms, _generate(hmms, L, V), p) for L, V in zip(Ls, Vs))))
            if bb <= 0:
                break
            eta = rho * ab / bb
            hmms.means_ = hmms.means_ - eta * p
            # D is quadratic in the means: the training error after the step, exactly, without a pass
            tr = math.sqrt(max(aa - 2 * eta * ab + eta * eta * bb, 0.0) / sum(V.size for V in Vs))
            if self.variances:
                tr = self._variance_step(hmms, Ls, Vs, grad_s, counts, tr)
            va = self._rmse(hmms, val_Ls, val_Vs)
            self.history_.append({"epoch": k, "rho": rho, "step": eta, "train_rmse": tr, "valid_rmse": va})
            log.info("MGE epoch %d (factor %.3g, step %.3g): train RMSE %.6g, validation RMSE %s", k, rho, eta, tr,
                     _fmt(va))
            err = va if val_Ls else tr
            if err < best_err:
                best, best_err, bad, self.best_epoch_ = (hmms.means_.copy(), hmms.variances_.copy()), err, 0, k
            else:
                bad += 1
                if bad >= self.patience:
                    break
        hmms.means_, hmms.variances_ = best
        self.before_ = {"train_rmse": tr0, "valid_rmse": va0}
        self.after_ = {"train_rmse": self._rmse(hmms, Ls, Vs), "valid_rmse": self._rmse(hmms, val_Ls, val_Vs)}
        return hmms
