"""Objective metrics of Section 5 (Eqs. 16–19) and a frame-wise baseline to compare against.

Table 3 of Fan et al. (2015) scores a system by four numbers on the test set: the RMSE of
the *shape*, of the *texture*, of the *appearance* vectors, and the *correlation* between
predicted and true trajectories (FBB-128: 1.122 / 6.286 / 156.502 / 0.647).  The paper's
equations are not reproduced here verbatim; each function below states precisely the
quantity it computes, which is **our reading** of Eqs. 16–19:

=====================  =========================================================================
metric                 definition (sums over every frame t of every test utterance, N frames)
=====================  =========================================================================
``shape_rmse``         ``sqrt( Σ_t ‖ŝ_t − s_t‖² / (N · 2n) )`` — ``s_t = s̄ + P_s W_s⁻¹ Q_s v_t``
                       (Eq. 7): the ``n`` lower-face landmarks reconstructed from the appearance
                       vector, in pixels of the AAM's pose-normalised frame, per coordinate
                       (x and y count separately).
``texture_rmse``       ``sqrt( Σ_t ‖t̂_t − t_t‖² / (N · 3P) )`` — ``t_t = t̄ + P_t Q_t v_t``
                       (Eq. 8): the shape-free RGB texture on the ``P`` reference pixels, in
                       8-bit intensity units, per pixel and channel.
``appearance_rmse``    ``sqrt( Σ_t ‖v̂_t − v_t‖² / (N · n_a) )`` — the appearance vectors
                       themselves (the network's targets), per element.
``correlation``        ``(1/n_a) Σ_d r_d`` with ``r_d`` the Pearson correlation of dimension ``d``
                       of ``v̂`` and ``v`` over all N test frames pooled; a dimension that is
                       constant in either is left out of the mean.
=====================  =========================================================================

"True" trajectories are the AAM projections of the recorded frames (the targets V the network
was trained on), so the metrics measure the regression, not the AAM's own truncation error;
the shape and texture errors are the appearance error mapped through the AAM's linear maps.

:class:`PhoneMeanBaseline` is the frame-wise lookup the network has to beat: the training
mean of V for each (current phone, phone state), backing off to the phone mean and then to
the global mean for contexts never seen in training.  All functions here are pure NumPy on
arrays; nothing reads or writes files.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from talkinghead.errors import AAMError, NetworkError

__all__ = [
    "PAPER_TABLE3",
    "METRICS",
    "PhoneMeanBaseline",
    "appearance_rmse",
    "correlation",
    "evaluate_predictions",
    "format_table",
    "rmse",
    "shape_rmse",
    "texture_rmse",
]

#: The four metrics, in the order of Table 3.
METRICS = ("shape_rmse", "texture_rmse", "appearance_rmse", "correlation")

#: Table 3 of the paper (its data: 593 ARCTIC utterances of one speaker, 720×576 video).
PAPER_TABLE3 = {
    "HMM (paper)": {"shape_rmse": 1.223, "texture_rmse": 6.602, "appearance_rmse": 167.540, "correlation": 0.582},
    "FBB-128 (paper)": {"shape_rmse": 1.122, "texture_rmse": 6.286, "appearance_rmse": 156.502, "correlation": 0.647},
}


# ----------------------------------------------------------------------------- helpers

def _as_list(seqs) -> list[np.ndarray]:
    """A ``(T, D)`` array or a list of them -> list of float64 ``(T_k, D)`` arrays."""
    if isinstance(seqs, np.ndarray):
        seqs = [seqs]
    out = [np.asarray(s, dtype=np.float64) for s in seqs]
    for k, s in enumerate(out):
        if s.ndim != 2:
            raise NetworkError(f"sequence {k} has shape {s.shape}; expected (T, D)")
    return out


def _paired_frames(pred, true) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate matching lists of sequences into two ``(N, D)`` arrays, checking shapes agree."""
    p, t = _as_list(pred), _as_list(true)
    if len(p) != len(t):
        raise NetworkError(f"{len(p)} predicted sequences but {len(t)} true sequences")
    if not p:
        raise NetworkError("no sequences to evaluate")
    for k, (a, b) in enumerate(zip(p, t)):
        if a.shape != b.shape:
            raise NetworkError(f"sequence {k}: prediction has shape {a.shape} but the truth has {b.shape}")
    P, T = np.concatenate(p, axis=0), np.concatenate(t, axis=0)
    if P.shape[0] == 0:
        raise NetworkError("no frames to evaluate")
    if not (np.isfinite(P).all() and np.isfinite(T).all()):
        raise NetworkError("predictions or truth contain NaN or Inf")
    return P, T


def _check_aam(aam, n_a: int) -> None:
    if not hasattr(aam, "appearance_components_"):
        raise AAMError("the AAM is not built (fit() / AAM.load() first)")
    if aam.n_appearance_ != n_a:
        raise AAMError(f"appearance vectors have {n_a} entries but the AAM has {aam.n_appearance_}")


# ----------------------------------------------------------------------------- metrics

def rmse(pred, true) -> float:
    """Root mean square error per element: ``sqrt( Σ ‖ŷ − y‖² / (N · D) )`` over all frames.

    ``pred``, ``true``: a ``(T, D)`` array or lists of ``(T_k, D)`` arrays of equal shapes.
    """
    P, T = _paired_frames(pred, true)
    d = P - T
    return math.sqrt(float(np.einsum("ij,ij->", d, d)) / d.size)


def appearance_rmse(V_hat, V) -> float:
    """Eq. 18 (our reading): RMSE of the appearance vectors, per element, in AAM units.

    ``V_hat``, ``V``: ``(T, n_a)`` or lists of them."""
    return rmse(V_hat, V)


def shape_rmse(aam, V_hat, V) -> float:
    """Eq. 16 (our reading): RMSE of the lower-face landmarks reconstructed by Eq. 7.

    ``Δs_t = P_s W_s⁻¹ Q_s (v̂_t − v_t)`` (the mean shape cancels), root mean square over
    all ``2n`` coordinates of all frames, in pixels of the AAM's normalised frame.
    ``V_hat``, ``V``: ``(T, n_a)`` or lists of them; ``aam``: a built AAM.
    """
    P, T = _paired_frames(V_hat, V)
    _check_aam(aam, P.shape[1])
    db_s, _ = aam.params_from_appearance(P - T)  # linear: params of the difference
    ds = db_s @ np.asarray(aam.shape_components_, np.float64).T  # (N, 2n)
    return math.sqrt(float(np.einsum("ij,ij->", ds, ds)) / ds.size)


def texture_rmse(aam, V_hat, V, chunk: int = 256) -> float:
    """Eq. 17 (our reading): RMSE of the shape-free texture reconstructed by Eq. 8.

    ``Δt_t = P_t Q_t (v̂_t − v_t)`` (the mean texture cancels), root mean square over the
    ``3P`` RGB values of the reference pixels of all frames, in 8-bit intensity units.
    Computed ``chunk`` frames at a time (memory ``chunk × 3P``).
    """
    P, T = _paired_frames(V_hat, V)
    _check_aam(aam, P.shape[1])
    _, db_t = aam.params_from_appearance(P - T)
    comps = np.asarray(aam.texture_components_, np.float64)  # (3P, n_t)
    total = 0.0
    for a in range(0, len(db_t), chunk):
        dt = db_t[a:a + chunk] @ comps.T
        total += float(np.einsum("ij,ij->", dt, dt))
    return math.sqrt(total / (len(db_t) * comps.shape[0]))


def correlation(V_hat, V) -> float:
    """Eq. 19 (our reading): mean over dimensions of the Pearson correlation of predicted
    and true trajectories, ``(1/n_a) Σ_d r_d``, each ``r_d`` over all frames pooled.

    Dimensions that are constant (all values equal) in the prediction or the truth (``r``
    undefined) are left out of the mean; if every dimension is constant the result is NaN
    (a constant predictor, such as the global mean, has no correlation).
    """
    P, T = _paired_frames(V_hat, V)
    ok = (np.ptp(P, axis=0) > 0) & (np.ptp(T, axis=0) > 0)
    if not ok.any():
        return float("nan")
    p = P[:, ok] - P[:, ok].mean(axis=0)
    t = T[:, ok] - T[:, ok].mean(axis=0)
    num = (p * t).sum(axis=0)
    den = np.sqrt((p * p).sum(axis=0) * (t * t).sum(axis=0))
    return float(np.mean(num / den))


def evaluate_predictions(aam, V_hat, V) -> dict:
    """All four metrics of Table 3 for predictions ``V_hat`` against ``V`` (lists of ``(T_k, n_a)``).

    Returns ``{"shape_rmse", "texture_rmse", "appearance_rmse", "correlation", "n_frames",
    "n_utterances"}`` (floats / ints, JSON-ready: an undefined correlation is None)."""
    V_hat, V = _as_list(V_hat), _as_list(V)
    r = correlation(V_hat, V)
    return {
        "shape_rmse": shape_rmse(aam, V_hat, V),
        "texture_rmse": texture_rmse(aam, V_hat, V),
        "appearance_rmse": appearance_rmse(V_hat, V),
        "correlation": None if math.isnan(r) else r,
        "n_frames": int(sum(len(v) for v in V)),
        "n_utterances": len(V),
    }


def format_table(rows: Mapping[str, Mapping[str, float]], metrics: Sequence[str] = METRICS) -> str:
    """A plain-text table, one row per system: ``name | shape | texture | appearance | corr``."""
    heads = {"shape_rmse": "shape RMSE", "texture_rmse": "texture RMSE", "appearance_rmse": "appear. RMSE",
             "correlation": "correlation"}
    width = max([len("system")] + [len(n) for n in rows])
    cols = [max(len(heads.get(m, m)), 10) for m in metrics]
    line = "system".ljust(width) + "  " + "  ".join(heads.get(m, m).rjust(c) for m, c in zip(metrics, cols))
    out = [line, "-" * len(line)]
    for name, r in rows.items():
        cells = []
        for m, c in zip(metrics, cols):
            v = r.get(m)
            cells.append(("-" if v is None or not math.isfinite(v) else f"{v:.3f}").rjust(c))
        out.append(name.ljust(width) + "  " + "  ".join(cells))
    return "\n".join(out)


# ----------------------------------------------------------------------------- baseline

def _label_blocks(L: np.ndarray, n_phones: int, n_states: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Current-phone and state indices ``(T,)`` of the default label layout
    ``[left K | current K | right K | state 3]`` (:func:`talkinghead.labels.encode`)."""
    K = n_phones
    if L.ndim != 2 or L.shape[1] < 3 * K + n_states:
        raise NetworkError(f"labels have shape {L.shape}; expected (T, {3 * K + n_states}) for K = {K} phones")
    cur = L[:, K:2 * K].argmax(axis=1)
    state = L[:, 3 * K:3 * K + n_states].argmax(axis=1)
    return cur, state


class PhoneMeanBaseline:
    """Frame-wise lookup: predict ``v_t`` as the training mean of V over the frames that share
    frame ``t``'s (current phone, phone state); unseen pairs back off to the current phone's
    mean, unseen phones to the global mean.  No context, no dynamics — what a network that
    ignored everything but the current label could at best do (in the least-squares sense).

    Parameters
    ----------
    n_phones : int or None
        K of the label layout ``[left K | current K | right K | state 3]``; None infers it
        from the label width ``D = 3K + 3``.
    use_state : bool
        Key on (phone, state) (default) or on the phone alone.

    Notes
    -----
    Learned attributes: ``n_phones_``, ``global_mean_ (n_a,)``, ``phone_means_ (K, n_a)``,
    ``phone_counts_ (K,)``, ``state_means_ (K, 3, n_a)``, ``state_counts_ (K, 3)``.
    """

    N_STATES = 3

    def __init__(self, n_phones: int | None = None, use_state: bool = True):
        self.n_phones = n_phones
        self.use_state = use_state

    def fit(self, Ls, Vs) -> "PhoneMeanBaseline":
        """Learn the means from lists of labels ``(T_k, 3K+3)`` and targets ``(T_k, n_a)``."""
        Ls, Vs = _as_list(Ls), _as_list(Vs)
        if len(Ls) != len(Vs) or not Ls:
            raise NetworkError(f"{len(Ls)} label sequences and {len(Vs)} target sequences")
        L, V = np.concatenate(Ls), np.concatenate(Vs)
        if len(L) != len(V):
            raise NetworkError(f"{len(L)} label frames but {len(V)} target frames")
        K = self.n_phones
        if K is None:
            if (L.shape[1] - self.N_STATES) % 3:
                raise NetworkError(f"cannot infer K from label width {L.shape[1]} (expected 3K+3)")
            K = (L.shape[1] - self.N_STATES) // 3
        cur, state = _label_blocks(L, K, self.N_STATES)
        n_a = V.shape[1]
        sums = np.zeros((K * self.N_STATES, n_a))
        np.add.at(sums, cur * self.N_STATES + state, V)
        counts = np.bincount(cur * self.N_STATES + state, minlength=K * self.N_STATES).astype(np.float64)
        self.n_phones_ = K
        self.global_mean_ = V.mean(axis=0)
        self.state_counts_ = counts.reshape(K, self.N_STATES)
        ssum = sums.reshape(K, self.N_STATES, n_a)
        self.phone_counts_ = self.state_counts_.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.phone_means_ = np.where(self.phone_counts_[:, None] > 0,
                                         ssum.sum(axis=1) / self.phone_counts_[:, None], self.global_mean_)
            self.state_means_ = np.where(self.state_counts_[..., None] > 0,
                                         ssum / self.state_counts_[..., None], self.phone_means_[:, None, :])
        return self

    def predict(self, Ls) -> list[np.ndarray]:
        """Per frame lookup: list of ``(T_k, 3K+3)`` labels -> list of ``(T_k, n_a)`` predictions."""
        if not hasattr(self, "global_mean_"):
            raise NetworkError("PhoneMeanBaseline is not fitted: call fit() first")
        out = []
        for L in _as_list(Ls):
            cur, state = _label_blocks(L, self.n_phones_, self.N_STATES)
            out.append(self.state_means_[cur, state] if self.use_state else self.phone_means_[cur])
        return out
