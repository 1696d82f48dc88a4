"""Objective metrics of Section 5 (Eqs. 16–19) and a frame-wise baseline to compare against.

Table 3 of Fan et al. (2015) scores a system by four numbers on the test set: the RMSE of
the *shape*, of the *texture*, of the *appearance* vectors, and the *correlation* between
predicted and true trajectories (FBB-128: 1.122 / 6.286 / 156.502 / 0.647).  The four
functions named after them compute Eqs. 16–19 **as printed**: a root taken *per frame*,
then averaged over every frame ``t`` of every test utterance ``k`` (``N = Σ_k T_k`` frames):

=====================  =========================================================================
metric                 definition (Eqs. 16–19; the sums run over all N test frames)
=====================  =========================================================================
``shape_rmse``         Eq. 16: ``(1/N) Σ_t sqrt( ‖ŝ_t − s_t‖² / 2n )`` — ``s_t = s̄ + P_s W_s⁻¹ Q_s v_t``
                       (Eq. 7): the ``n`` lower-face landmarks reconstructed from the appearance
                       vector, in **pixels of the AAM's pose-normalised frame**, x and y counted
                       separately (divisor ``2n``).
``texture_rmse``       Eq. 17: ``(1/N) Σ_t sqrt( ‖t̂_t − t_t‖² / 3P )`` — ``t_t = t̄ + P_t Q_t v_t``
                       (Eq. 8): the shape-free RGB texture on the ``P`` reference pixels, in
                       **8-bit intensity units** (0–255), per pixel and channel (divisor ``3P``).
``appearance_rmse``    Eq. 18: ``(1/N) Σ_t sqrt( ‖v̂_t − v_t‖² / n_a )`` — the appearance vectors
                       themselves (the network's targets), per element (divisor ``n_a``).
``correlation``        Eq. 19: ``(1/N) Σ_t corr(v̂_t, v_t)``, the Pearson correlation of the two
                       ``n_a``-vectors of frame ``t`` taken **across the appearance dimensions**;
                       a frame where either vector is constant contributes 0.
=====================  =========================================================================

Why these units (the paper states none): its numbers fix them.  A texture RMSE of 6.3 is a
plausible error of a few grey levels out of 255 per pixel and channel; on textures scaled to
[0, 1] it would be impossible, and per *texture parameter* (PCA coordinates of the whole
~10⁴-element texture vector, the same kind of number as an appearance element) it would sit
beside the appearance RMSE of 156.5 instead of 25 times below it.  The appearance vector is a rotation of ``[r b_s, b_t]``, so its squared norm is about the
squared texture error summed over the ``3P`` values: ``156.5 ≈ 6.29 · sqrt(3P / 87)`` gives
``P ≈ 18,000`` reference pixels, the lower face of a 720×576 frame (about 150 × 120 pixels)
— texture and appearance agree only with the divisors ``3P`` and ``n_a`` in 8-bit units.
A shape RMSE of 1.1 is a landmark error of about one pixel per coordinate, again of the size a
lip contour tracked in a 720×576 video has; per point (divisor ``n``) it would be √2 larger,
which the sizes cannot rule out, so we take the same per-element convention as for the texture.

Each result also carries other readings, as extra keys of :func:`evaluate_predictions`:

* ``pooled_shape_rmse``, ``pooled_texture_rmse``, ``pooled_appearance_rmse``: the root of the
  mean over all frames pooled, ``sqrt( Σ_t ‖d_t‖² / (N · dim) )`` (the library's figures
  before it followed Eqs. 16–18; higher than the per-frame mean by Jensen's inequality);
* ``correlation_per_dim``: ``(1/n_a) Σ_d r_d``, the Pearson correlation of each dimension over
  all frames pooled, averaged over dimensions (None when every dimension is constant, as for a
  constant predictor);
* ``shape_param_rmse`` and ``texture_param_rmse``: Eqs. 16–17 on the AAM *parameters*,
  ``(1/N) Σ_t sqrt( ‖b̂_s − b_s‖² / N_shape )`` and ``(1/N) Σ_t sqrt( ‖b̂_t − b_t‖² / N_texture )``
  (``b_s = W_s⁻¹ Q_s v``, ``b_t = Q_t v``), the reading where the metrics would be in PCA units.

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
    "correlation_per_dim",
    "evaluate_predictions",
    "format_table",
    "frame_correlations",
    "paired_bootstrap",
    "rmse",
    "shape_param_rmse",
    "shape_rmse",
    "texture_param_rmse",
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


def _frame_root_mean(sq: np.ndarray, dim: int) -> float:
    """Eqs. 16–18's average of per-frame roots: ``(1/N) Σ_t sqrt(sq_t / dim)`` for ``sq (N,)``."""
    return float(np.mean(np.sqrt(sq / dim)))


def _pooled_root(sq: np.ndarray, dim: int) -> float:
    """The root of the pooled mean: ``sqrt( Σ_t sq_t / (N · dim) )`` for ``sq (N,)``."""
    return math.sqrt(float(sq.sum()) / (len(sq) * dim))


def _rowsq(d: np.ndarray) -> np.ndarray:
    """Squared Euclidean norm of each row: ``(N, D) -> (N,)``."""
    return np.einsum("ij,ij->i", d, d)


def _shape_errors(aam, D: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Per-frame ``‖Δs_t‖²`` and ``‖Δb_s,t‖²`` ``(N,)`` of appearance differences ``D (N, n_a)``,
    and ``2n``.  ``Δb_s = W_s⁻¹ Q_s Δv``, ``Δs = P_s Δb_s`` (Eq. 7; the mean shape cancels)."""
    db_s, _ = aam.params_from_appearance(D)
    comps = np.asarray(aam.shape_components_, np.float64)            # (2n, n_s)
    return _rowsq(db_s @ comps.T), _rowsq(db_s), comps.shape[0]


def _texture_errors(aam, D: np.ndarray, chunk: int = 256) -> tuple[np.ndarray, np.ndarray, int]:
    """Per-frame ``‖Δt_t‖²`` and ``‖Δb_t,t‖²`` ``(N,)`` of ``D (N, n_a)``, and ``3P``.
    ``Δb_t = Q_t Δv``, ``Δt = P_t Δb_t`` (Eq. 8); ``chunk`` frames at a time (memory ``chunk × 3P``)."""
    _, db_t = aam.params_from_appearance(D)
    comps = np.asarray(aam.texture_components_, np.float64)          # (3P, n_t)
    sq = np.empty(len(db_t))
    for a in range(0, len(db_t), chunk):
        sq[a:a + chunk] = _rowsq(db_t[a:a + chunk] @ comps.T)
    return sq, _rowsq(db_t), comps.shape[0]


# ----------------------------------------------------------------------------- metrics

def rmse(pred, true, pooled: bool = True) -> float:
    """RMSE per element of ``(T, D)`` arrays or lists of ``(T_k, D)`` arrays of equal shapes.

    ``pooled=True``: ``sqrt( Σ_t ‖ŷ_t − y_t‖² / (N · D) )`` over all frames pooled;
    ``pooled=False``: the per-frame form of Eqs. 16–18, ``(1/N) Σ_t sqrt( ‖ŷ_t − y_t‖² / D )``.
    """
    P, T = _paired_frames(pred, true)
    sq = _rowsq(P - T)
    return _pooled_root(sq, P.shape[1]) if pooled else _frame_root_mean(sq, P.shape[1])


def appearance_rmse(V_hat, V, pooled: bool = False) -> float:
    """Eq. 18: ``(1/N) Σ_t sqrt( ‖v̂_t − v_t‖² / n_a )``, the appearance vectors per element, in
    AAM appearance units (whose scale is the texture's: 8-bit values, see the module docstring).

    ``V_hat``, ``V``: ``(T, n_a)`` or lists of them.  ``pooled=True``: root of the pooled mean."""
    return rmse(V_hat, V, pooled=pooled)


def shape_rmse(aam, V_hat, V, pooled: bool = False) -> float:
    """Eq. 16: ``(1/N) Σ_t sqrt( ‖ŝ_t − s_t‖² / 2n )`` of the lower-face landmarks of Eq. 7.

    ``Δs_t = P_s W_s⁻¹ Q_s (v̂_t − v_t)`` (the mean shape cancels): pixels of the AAM's
    pose-normalised frame, per coordinate (x and y separately, divisor ``2n``; the paper's
    1.122 is about a pixel per coordinate, see the module docstring).
    ``V_hat``, ``V``: ``(T, n_a)`` or lists of them; ``aam``: a built AAM.
    ``pooled=True``: ``sqrt( Σ_t ‖Δs_t‖² / (N · 2n) )`` instead.
    """
    P, T = _paired_frames(V_hat, V)
    _check_aam(aam, P.shape[1])
    sq, _, dim = _shape_errors(aam, P - T)
    return _pooled_root(sq, dim) if pooled else _frame_root_mean(sq, dim)


def texture_rmse(aam, V_hat, V, chunk: int = 256, pooled: bool = False) -> float:
    """Eq. 17: ``(1/N) Σ_t sqrt( ‖t̂_t − t_t‖² / 3P )`` of the shape-free texture of Eq. 8.

    ``Δt_t = P_t Q_t (v̂_t − v_t)`` (the mean texture cancels) on the ``3P`` RGB values of the
    reference pixels, in 8-bit intensity units (0–255; the paper's 6.286 is a few grey levels,
    see the module docstring).  Computed ``chunk`` frames at a time (memory ``chunk × 3P``).
    ``pooled=True``: ``sqrt( Σ_t ‖Δt_t‖² / (N · 3P) )`` instead.
    """
    P, T = _paired_frames(V_hat, V)
    _check_aam(aam, P.shape[1])
    sq, _, dim = _texture_errors(aam, P - T, chunk)
    return _pooled_root(sq, dim) if pooled else _frame_root_mean(sq, dim)


def shape_param_rmse(aam, V_hat, V) -> float:
    """Eq. 16 read on the shape *parameters*: ``(1/N) Σ_t sqrt( ‖b̂_s,t − b_s,t‖² / N_shape )``
    with ``b_s = W_s⁻¹ Q_s v`` (unweighted shape PCA coordinates, pixels of the normalised frame)."""
    P, T = _paired_frames(V_hat, V)
    _check_aam(aam, P.shape[1])
    _, sq, _ = _shape_errors(aam, P - T)
    return _frame_root_mean(sq, aam.n_shape_)


def texture_param_rmse(aam, V_hat, V) -> float:
    """Eq. 17 read on the texture *parameters*: ``(1/N) Σ_t sqrt( ‖b̂_t,t − b_t,t‖² / N_texture )``
    with ``b_t = Q_t v`` (texture PCA coordinates, 8-bit units)."""
    P, T = _paired_frames(V_hat, V)
    _check_aam(aam, P.shape[1])
    _, db_t = aam.params_from_appearance(P - T)
    return _frame_root_mean(_rowsq(db_t), aam.n_texture_)


def frame_correlations(V_hat, V) -> np.ndarray:
    """Per-frame Pearson correlation across the appearance dimensions, ``(N,)``:
    ``r_t = Σ_d (v̂_td − mean_d v̂_t)(v_td − mean_d v_t) / sqrt(Σ_d (v̂_td − ·)² · Σ_d (v_td − ·)²)``.
    A frame where either vector is constant (zero spread across dimensions) gets 0."""
    P, T = _paired_frames(V_hat, V)
    p = P - P.mean(axis=1, keepdims=True)
    t = T - T.mean(axis=1, keepdims=True)
    den = np.sqrt(_rowsq(p) * _rowsq(t))
    num = np.einsum("ij,ij->i", p, t)
    ok = den > 0
    r = np.zeros(len(P))
    r[ok] = num[ok] / den[ok]
    return r


def correlation(V_hat, V) -> float:
    """Eq. 19: ``(1/N) Σ_t corr(v̂_t, v_t)``, the mean over all frames of the Pearson correlation
    of the predicted and true appearance vectors of each frame, taken across the ``n_a``
    dimensions (:func:`frame_correlations`); a frame where either is constant counts 0, so a
    constant predictor (e.g. the global mean) scores near 0, like Table 1's collapsed networks."""
    return float(np.mean(frame_correlations(V_hat, V)))


def correlation_per_dim(V_hat, V) -> float:
    """Mean over dimensions of the Pearson correlation of predicted and true trajectories,
    ``(1/n_a) Σ_d r_d``, each ``r_d`` over all frames pooled (the library's reading of Eq. 19
    before it followed the paper's per-frame form).

    Dimensions that are constant (all values equal) in the prediction or the truth (``r``
    undefined) are left out of the mean; if every dimension is constant the result is NaN
    (a constant predictor, such as the global mean, has no correlation in this reading).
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


def _utterance_sums(per_frame: np.ndarray, lengths: Sequence[int]) -> list[float]:
    """Sums ``(K,)`` of a per-frame quantity ``(N,)`` over consecutive utterances of ``lengths``."""
    edges = np.concatenate([[0], np.cumsum(lengths)])
    return [float(per_frame[a:b].sum()) for a, b in zip(edges[:-1], edges[1:])]


def evaluate_predictions(aam, V_hat, V, chunk: int = 256, per_utterance: bool = False) -> dict:
    """All four metrics of Table 3 (Eqs. 16–19, per-frame) for predictions ``V_hat`` against ``V``
    (lists of ``(T_k, n_a)``), and the other readings (see the module docstring).

    Returns ``{"shape_rmse", "texture_rmse", "appearance_rmse", "correlation",
    "pooled_shape_rmse", "pooled_texture_rmse", "pooled_appearance_rmse", "correlation_per_dim",
    "shape_param_rmse", "texture_param_rmse", "n_frames", "n_utterances"}`` (floats / ints,
    JSON-ready: an undefined ``correlation_per_dim`` is None).

    With ``per_utterance`` also ``"per_utterance": {"n_frames": [T_k], metric: [S_k]}`` for the four
    metrics of Table 3, ``S_k`` the sum over utterance ``k``'s frames of the per-frame quantity whose
    mean is the metric (so any set of utterances scores ``Σ S_k / Σ T_k``: the input of
    :func:`paired_bootstrap`)."""
    V_hat, V = _as_list(V_hat), _as_list(V)
    P, T = _paired_frames(V_hat, V)
    _check_aam(aam, P.shape[1])
    D = P - T
    s_sq, bs_sq, n2 = _shape_errors(aam, D)
    t_sq, bt_sq, n3p = _texture_errors(aam, D, chunk)
    v_sq = _rowsq(D)
    r_dim = correlation_per_dim(P, T)
    out = {
        "shape_rmse": _frame_root_mean(s_sq, n2),
        "texture_rmse": _frame_root_mean(t_sq, n3p),
        "appearance_rmse": _frame_root_mean(v_sq, D.shape[1]),
        "correlation": correlation(P, T),
        "pooled_shape_rmse": _pooled_root(s_sq, n2),
        "pooled_texture_rmse": _pooled_root(t_sq, n3p),
        "pooled_appearance_rmse": _pooled_root(v_sq, D.shape[1]),
        "correlation_per_dim": None if math.isnan(r_dim) else r_dim,
        "shape_param_rmse": _frame_root_mean(bs_sq, aam.n_shape_),
        "texture_param_rmse": _frame_root_mean(bt_sq, aam.n_texture_),
        "n_frames": int(len(D)),
        "n_utterances": len(V),
    }
    if per_utterance:
        lengths = [len(v) for v in V]
        frame = {"shape_rmse": np.sqrt(s_sq / n2), "texture_rmse": np.sqrt(t_sq / n3p),
                 "appearance_rmse": np.sqrt(v_sq / D.shape[1]), "correlation": frame_correlations(P, T)}
        out["per_utterance"] = {"n_frames": lengths, **{m: _utterance_sums(x, lengths) for m, x in frame.items()}}
    return out


def paired_bootstrap(sums_a, sums_b, n_frames, n_boot: int = 2000, seed: int = 0, level: float = 0.95
                     ) -> tuple[float, float, float]:
    """Paired bootstrap interval of the difference ``A − B`` of a frame-mean metric over utterances.

    ``sums_a, sums_b (K,)``: per-utterance sums of the per-frame quantity of systems A and B on the
    same ``K`` utterances of ``n_frames (K,)`` frames (:func:`evaluate_predictions` with
    ``per_utterance``).  The statistic of a set of utterances is ``Σ S_k / Σ T_k``; ``n_boot`` sets
    of ``K`` utterances are drawn with replacement (``np.random.default_rng(seed)``), the same set
    for both systems (paired: what varies between utterances varies for both), and the interval is
    the ``(1 − level)/2`` and ``(1 + level)/2`` percentiles of the differences (Efron & Tibshirani
    1993, ch. 13).  Returns ``(difference on all utterances, low, high)``.
    """
    a, b = np.asarray(sums_a, dtype=np.float64), np.asarray(sums_b, dtype=np.float64)
    n = np.asarray(n_frames, dtype=np.float64)
    if not (a.shape == b.shape == n.shape) or a.ndim != 1 or len(a) == 0:
        raise NetworkError(f"paired bootstrap needs equal-length per-utterance sums, got {a.shape}, {b.shape}, "
                           f"{n.shape}")
    d = a - b
    idx = np.random.default_rng(seed).integers(0, len(d), size=(int(n_boot), len(d)))
    boot = d[idx].sum(axis=1) / n[idx].sum(axis=1)
    lo, hi = np.percentile(boot, [50 * (1 - level), 50 * (1 + level)])
    return float(d.sum() / n.sum()), float(lo), float(hi)


def format_table(rows: Mapping[str, Mapping[str, float]], metrics: Sequence[str] = METRICS) -> str:
    """A plain-text table, one row per system: ``name | shape | texture | appearance | corr``
    (the per-frame metrics of Eqs. 16–19; pass ``metrics`` for other keys, e.g. the pooled ones)."""
    heads = {"shape_rmse": "shape RMSE", "texture_rmse": "texture RMSE", "appearance_rmse": "appear. RMSE",
             "correlation": "correlation", "pooled_shape_rmse": "pooled shape", "pooled_texture_rmse":
             "pooled tex.", "pooled_appearance_rmse": "pooled app.", "correlation_per_dim": "corr./dim",
             "shape_param_rmse": "shape param", "texture_param_rmse": "tex. param"}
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
