"""Phone HMMs of the baseline (Section 5.3 of Fan et al. 2015, its reference [9]) and their file.

Each context-dependent unit is a five-state left-to-right HMM without skips; state ``j`` has a
self-loop probability ``a_jj`` (exit ``1 − a_jj`` to ``j+1``, or out of the phone for the last
state) and emits one diagonal Gaussian over ``o_t = [v_t | Δv_t | ΔΔv_t]``
(:mod:`talkinghead.hmm.features`).  Models are named like HTK: ``"aa"`` (monophone),
``"k-aa+t"`` (triphone), and ``"*"`` (the global model, trained on every segment).

**Back-off** (:meth:`PhoneHMMs.lookup`): a triphone seen fewer than ``min_count`` times in
training has no model of its own and uses its monophone; a phone never seen in training uses
``"*"``, with a :class:`HMMWarning` naming it.  Synthesis never fails on an unseen context.

**Synthesis** (:meth:`PhoneHMMs.predict`, the interface of
:func:`talkinghead.pipeline.predict`): the phone segments and their contexts come from the label
matrix L ``(T, 3K+3)`` (the timings of the alignment, as for the network); each phone's
``r·n`` HMM frames are split over its states by hts_engine's rule (:func:`state_durations`); the
state means and variances go through MLPG (:mod:`talkinghead.hmm.mlpg`) and the trajectory is
read at the video-frame centres.

File format ``talkinghead.hmm`` version 1 (``.npz`` read with ``allow_pickle=False``):

==================  =================================================================
array key           content
==================  =================================================================
``means``           ``(M, S, 3D)`` float64 state means, column blocks [static | Δ | ΔΔ]
``variances``       ``(M, S, 3D)`` float64 state variances (floored)
``stay``            ``(M, S)`` self-loop probabilities ``a_jj``
``dur_mean``        ``(M, S)`` mean state durations, HMM frames
``dur_var``         ``(M, S)`` their variances (floored)
``counts``          ``(M,)`` training segments per model
``__meta__``        JSON: ``format``, ``version``, ``names`` (M model names), ``phones``
                    (the K phones of L, in order), ``context``, ``n_states``, ``upsample``,
                    ``windows``, ``min_count``, ``var_floor``, ``n_out`` (D), ``meta`` (free)
==================  =================================================================
"""

from __future__ import annotations

import json
import warnings
import zipfile
from dataclasses import dataclass

import numpy as np

from talkinghead.errors import ModelFileError, NetworkError
from talkinghead.fileio import META_KEY, load_npz, save_npz
from talkinghead.hmm.features import DEFAULT_WINDOWS, readout_matrix

__all__ = ["GLOBAL", "HMM_FORMAT", "HMM_VERSION", "HMMWarning", "PhoneHMMs", "PhoneSegment", "is_hmm_file", "load_hmms",
           "phone_segments", "state_durations"]

HMM_FORMAT = "talkinghead.hmm"
HMM_VERSION = 1
#: Name of the global model every unseen phone backs off to.
GLOBAL = "*"
_N_LABEL_STATES = 3


class HMMWarning(UserWarning):
    """A context of the labels has no model and backs off to a broader one."""


@dataclass(frozen=True)
class PhoneSegment:
    """One phone of an utterance in video frames ``[start, end)``, with its context (phone indices)."""

    start: int
    end: int
    left: int
    current: int
    right: int


def phone_segments(L: np.ndarray, n_phones: int) -> list[PhoneSegment]:
    """The phone segments of a label matrix L ``(T, 3K+3)`` (layout ``[left K | current K |
    right K | state 3]``, :func:`talkinghead.labels.encode`): a new phone starts where the
    (left, current, right) context changes or the 3-way state falls back."""
    L = np.asarray(L)
    K = n_phones
    if L.ndim != 2 or L.shape[1] != 3 * K + _N_LABEL_STATES or len(L) == 0:
        raise NetworkError(f"labels have shape {L.shape}; the HMM needs the default layout "
                           f"(T, {3 * K + _N_LABEL_STATES}) = [left | current | right | state] for {K} phones")
    ctx = np.stack([L[:, :K].argmax(1), L[:, K:2 * K].argmax(1), L[:, 2 * K:3 * K].argmax(1)], axis=1)
    state = L[:, 3 * K:].argmax(1)
    new = np.ones(len(L), dtype=bool)
    new[1:] = np.any(ctx[1:] != ctx[:-1], axis=1) | (state[1:] < state[:-1])
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], len(L))
    return [PhoneSegment(int(a), int(b), *map(int, ctx[a])) for a, b in zip(starts, ends)]


def state_durations(n_frames: int, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Split a phone's ``n_frames`` over its S states the way hts_engine does for given phone
    timings (``HTS_set_specified_duration``, hts_engine API 1.10): ``ρ = (n − Σ m_j) / Σ σ²_j``,
    ``d_j = max(1, round(m_j + ρ σ²_j))``, then single frames are added to (or taken from) the
    state whose ``(d_j ± 1 − m_j)/σ²_j`` is closest to ρ until ``Σ d_j = n``.  Where ``n < S``
    (possible only with ``upsample < 5``) the frames go to the longest states, one each, in order.
    ``mean``, ``var``: ``(S,)``.  Returns ``(S,)`` int."""
    mean, var = np.asarray(mean, np.float64), np.asarray(var, np.float64)
    S = len(mean)
    if n_frames < S:
        keep = np.sort(np.argsort(-mean, kind="stable")[:n_frames])
        d = np.zeros(S, np.int64)
        d[keep] = 1
        return d
    rho = (n_frames - mean.sum()) / var.sum()
    d = np.maximum(1, np.floor(mean + rho * var + 0.5)).astype(np.int64)
    while d.sum() != n_frames:
        step = 1 if d.sum() < n_frames else -1
        cost = np.abs(rho - (d + step - mean) / var)
        if step < 0:
            cost[d <= 1] = np.inf
        d[int(np.argmin(cost))] += step
    return d


class PhoneHMMs:
    """A set of five-state left-to-right phone HMMs: the baseline system (Section 5.3).

    Scikit-learn style; :meth:`fit` is :func:`talkinghead.hmm.train.fit_hmms`.

    Parameters
    ----------
    context : {"mono", "tri"}
        Monophones (default) or triphones backing off to the monophone below ``min_count``.
    n_states : int
        States per phone (5).
    upsample : int
        HMM frames per video frame (5; see :mod:`talkinghead.hmm.features`).
    var_floor : float
        Variance floor as a fraction of the global variance of each feature (0.01).
    min_count : int
        Training segments a triphone needs for a model of its own (10).
    max_iter, tol : int, float
        Viterbi re-estimation stops after ``max_iter`` passes or when the log-likelihood per
        frame rises by less than ``tol``.
    windows : None or sequence of windows
        Default :data:`~talkinghead.hmm.features.DEFAULT_WINDOWS`.

    Notes
    -----
    Learned attributes: ``names_`` (M,), ``index_`` {name: row}, ``phones_`` (K phone names),
    ``means_`` / ``variances_`` ``(M, S, 3D)``, ``stay_`` ``(M, S)``, ``dur_mean_`` / ``dur_var_``
    ``(M, S)``, ``counts_`` ``(M,)``, ``history_`` (log-likelihood per iteration), ``meta`` (free
    JSON, e.g. the pipeline's AAM fingerprint and label settings).
    """

    def __init__(self, context: str = "mono", n_states: int = 5, upsample: int = 5, var_floor: float = 0.01,
                 min_count: int = 10, max_iter: int = 20, tol: float = 1e-4, windows=None):
        self.context = context
        self.n_states = n_states
        self.upsample = upsample
        self.var_floor = var_floor
        self.min_count = min_count
        self.max_iter = max_iter
        self.tol = tol
        self.windows = windows
        self.meta: dict = {}

    # ------------------------------------------------------------------ training
    def fit(self, Ls, Vs, phones) -> "PhoneHMMs":
        """ML training on label matrices ``[(T_k, 3K+3)]`` and targets ``[(T_k, D)]``
        (:func:`talkinghead.hmm.train.fit_hmms`); ``phones``: the K phone names of L."""
        from talkinghead.hmm.train import fit_hmms

        return fit_hmms(self, Ls, Vs, phones)

    def _check_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise NetworkError("PhoneHMMs is not trained: fit() or load_hmms() first")

    @property
    def n_out(self) -> int:
        """D, the size of the static vector (the AAM's n_appearance)."""
        self._check_fitted()
        return self.means_.shape[2] // len(self.windows or DEFAULT_WINDOWS)

    def get_params(self) -> dict:
        return {k: getattr(self, k) for k in ("context", "n_states", "upsample", "var_floor", "min_count",
                                              "max_iter", "tol", "windows")}

    # ------------------------------------------------------------------ synthesis
    def model_name(self, left: int, current: int, right: int) -> str:
        """The HTK-style name of a context: ``"c"`` or ``"l-c+r"``."""
        p = self.phones_
        return p[current] if self.context == "mono" else f"{p[left]}-{p[current]}+{p[right]}"

    def lookup(self, seg: PhoneSegment, unseen: set | None = None) -> int:
        """Row of the model for a segment: its triphone, else its monophone, else the global model
        (the phone is then added to ``unseen``)."""
        self._check_fitted()
        name = self.model_name(seg.left, seg.current, seg.right)
        if name in self.index_:
            return self.index_[name]
        mono = self.phones_[seg.current]
        if mono in self.index_:
            return self.index_[mono]
        if unseen is not None:
            unseen.add(mono)
        return self.index_[GLOBAL]

    def state_sequence(self, L: np.ndarray, unseen: set | None = None) -> np.ndarray:
        """Per HMM frame ``(r·T,)`` the flat state index ``m·S + j`` (model row m, state j):
        phone segments from L, each phone's frames split by :func:`state_durations`."""
        self._check_fitted()
        r, S = self.upsample, self.n_states
        out = []
        for seg in phone_segments(L, len(self.phones_)):
            m = self.lookup(seg, unseen)
            d = state_durations(r * (seg.end - seg.start), self.dur_mean_[m], self.dur_var_[m])
            out.append(np.repeat(m * S + np.arange(S), d))
        return np.concatenate(out)

    def frame_statistics(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means and variances ``(r·T, 3D)`` of a state sequence ``(r·T,)``."""
        return self.means_.reshape(-1, self.means_.shape[2])[states], \
            self.variances_.reshape(-1, self.means_.shape[2])[states]

    def predict(self, Ls) -> list[np.ndarray]:
        """V̂ for label matrices ``[(T_k, 3K+3)]`` -> ``[(T_k, D)]`` float64: states by duration
        splitting, MLPG at the HMM rate, read out at the video-frame centres.  Phones without a
        model back off (a :class:`HMMWarning` names them once per call)."""
        from talkinghead.hmm.mlpg import mlpg

        self._check_fitted()
        unseen: set = set()
        out = []
        for L in (Ls if isinstance(Ls, (list, tuple)) else [Ls]):
            states = self.state_sequence(L, unseen)
            mean, var = self.frame_statistics(states)
            c = mlpg(mean, var, self.windows)
            out.append(np.asarray(readout_matrix(len(L), self.upsample) @ c))
        if unseen:
            warnings.warn(HMMWarning(f"phone(s) never seen in training, synthesised with the global model "
                                     f"{GLOBAL!r}: {', '.join(sorted(unseen))}"), stacklevel=2)
        return out

    # ------------------------------------------------------------------ files
    def save(self, path) -> None:
        """Write the ``talkinghead.hmm`` v1 file (atomic, no pickle)."""
        self._check_fitted()
        arrays = {"means": self.means_, "variances": self.variances_, "stay": self.stay_,
                  "dur_mean": self.dur_mean_, "dur_var": self.dur_var_, "counts": self.counts_}
        params = self.get_params()
        params["windows"] = [list(map(float, w)) for w in (self.windows or DEFAULT_WINDOWS)]
        meta = {"format": HMM_FORMAT, "version": HMM_VERSION, "names": list(self.names_),
                "phones": list(self.phones_), "n_out": self.n_out, "params": params,
                "history": list(getattr(self, "history_", [])), "meta": self.meta}
        save_npz(path, arrays, meta)


def _check_file(arrays: dict, meta: dict, path) -> None:
    need = ("means", "variances", "stay", "dur_mean", "dur_var", "counts")
    missing = [k for k in need if k not in arrays]
    if missing:
        raise ModelFileError(f"corrupt {HMM_FORMAT} file: missing arrays {missing}", path)
    for k in ("names", "phones", "params", "n_out"):
        if k not in meta:
            raise ModelFileError(f"corrupt {HMM_FORMAT} file: no {k!r} in its metadata", path)
    M = len(meta["names"])
    S = int(meta["params"].get("n_states", 0))
    n_win = len(meta["params"].get("windows") or DEFAULT_WINDOWS)
    want = {"means": (M, S, n_win * meta["n_out"]), "variances": (M, S, n_win * meta["n_out"]),
            "stay": (M, S), "dur_mean": (M, S), "dur_var": (M, S), "counts": (M,)}
    for k, shape in want.items():
        if arrays[k].shape != shape:
            raise ModelFileError(f"corrupt {HMM_FORMAT} file: {k!r} has shape {arrays[k].shape}, "
                                 f"expected {shape} for {M} models of {S} states", path)
    if GLOBAL not in meta["names"]:
        raise ModelFileError(f"corrupt {HMM_FORMAT} file: no global model {GLOBAL!r}", path)
    if not (np.all(np.isfinite(arrays["means"])) and np.all(arrays["variances"] > 0)):
        raise ModelFileError(f"corrupt {HMM_FORMAT} file: non-finite means or non-positive variances", path)


def is_hmm_file(path) -> bool:
    """Whether ``path`` is a readable ``.npz`` whose metadata names the ``talkinghead.hmm`` format
    (False for anything else, so the caller's own reader reports the problem)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if META_KEY not in z.files:
                return False
            return json.loads(z[META_KEY].tobytes().decode("utf-8")).get("format") == HMM_FORMAT
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, UnicodeDecodeError):
        return False


def load_hmms(path) -> PhoneHMMs:
    """Read a ``talkinghead.hmm`` file; a wrong, old or corrupt file is a :class:`ModelFileError`
    naming it."""
    arrays, meta = load_npz(path, HMM_FORMAT, (HMM_VERSION,))
    _check_file(arrays, meta, path)
    p = dict(meta["params"])
    wins = p.pop("windows")
    h = PhoneHMMs(**p, windows=None if [tuple(w) for w in wins] == [tuple(w) for w in DEFAULT_WINDOWS]
                  else [tuple(w) for w in wins])
    h.names_ = list(meta["names"])
    h.index_ = {n: i for i, n in enumerate(h.names_)}
    h.phones_ = list(meta["phones"])
    h.means_, h.variances_ = arrays["means"].astype(np.float64), arrays["variances"].astype(np.float64)
    h.stay_, h.counts_ = arrays["stay"], arrays["counts"]
    h.dur_mean_, h.dur_var_ = arrays["dur_mean"], arrays["dur_var"]
    h.history_ = list(meta.get("history", []))
    h.meta = dict(meta.get("meta") or {})
    return h
