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
:func:`talkinghead.system.predict`): the phone segments and their contexts come from the label
matrix L ``(T, 3K+3)`` (the timings of the alignment, as for the network); each phone's
``r·n`` HMM frames are split over its states by hts_engine's rule (:func:`state_durations`); the
state means and variances go through MLPG (:mod:`talkinghead.hmm.mlpg`) and the trajectory is
read at the video-frame centres.

**Tree-clustered states** (``context="tree"``, :mod:`talkinghead.hmm.tree_train`): the state
parameters are a pool of tied states; state position ``j`` of a context ``(l, c, r)`` takes the
leaf its tree gives (one tree per state position), and the state durations the leaf of a separate
duration tree.  Every context reaches a leaf: there is no back-off.

File format ``talkinghead.hmm`` version 2 (``.npz`` read with ``allow_pickle=False``; version 1
files, which have no trees and no ``training`` setting, still load):

==================  =================================================================
array key           content
==================  =================================================================
``means``           ``(M, S, 3D)`` float64 state means, column blocks [static | Δ | ΔΔ]
                    (tree: ``(P, 3D)``, one row per tied state)
``variances``       the same shape, state variances (floored)
``stay``            ``(M, S)`` self-loop probabilities ``a_jj`` (tree: ``(P,)``)
``dur_mean``        ``(M, S)`` mean state durations, HMM frames (tree: ``(P_dur, S)``)
``dur_var``         their variances (floored), the same shape
``counts``          ``(M,)`` training segments per model (tree: ``(P,)`` contexts per tied state)
``tree_question``,  tree only: the S state trees and the duration tree, node arrays
``tree_yes``,       concatenated (:class:`talkinghead.hmm.tree.Tree`), tree ``k`` at nodes
``tree_no``,        ``tree_offsets[k] : tree_offsets[k + 1]``
``tree_leaf``,
``tree_offsets``
``__meta__``        JSON: ``format``, ``version``, ``names`` (M model or P tied-state names),
                    ``phones`` (the K phones of L, in order), ``params`` (the constructor's),
                    ``n_out`` (D), ``history``, ``meta`` (free), and for trees ``questions``
                    (``[name, position, [phone indices]]`` in the order the trees use)
==================  =================================================================
"""

from __future__ import annotations

import json
import warnings
import zipfile

import numpy as np

from talkinghead.errors import ModelFileError, NetworkError
from talkinghead.fileio import META_KEY, load_npz, save_npz
from talkinghead.hmm.features import DEFAULT_WINDOWS, readout_matrix
from talkinghead.hmm.segments import CONTEXTS, GLOBAL, TRAINING, PhoneSegment, phone_segments
from talkinghead.system.rundir import register_model_reader

__all__ = ["CONTEXTS", "GLOBAL", "HMM_FORMAT", "TRAINING", "HMM_VERSION", "HMMWarning", "PhoneHMMs", "PhoneSegment", "is_hmm_file", "load_hmms",
           "phone_segments", "state_durations"]

HMM_FORMAT = "talkinghead.hmm"
HMM_VERSION = 2
#: Versions the reader accepts (1: before trees and Baum–Welch).
HMM_READ_VERSIONS = (1, 2)


class HMMWarning(UserWarning):
    """A context of the labels has no model and backs off to a broader one."""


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
    context : {"mono", "tri", "tree"}
        Monophones (default), triphones backing off to the monophone below ``min_count``, or
        triphone states clustered by decision trees (MDL).
    training : {"baum-welch", "viterbi"}
        ``"viterbi"``: uniform segmentation then Viterbi re-estimation within the phone
        boundaries (HInit).  ``"baum-welch"`` (default): that, then ``bw_iter`` Baum–Welch passes
        within the segments (HRest) and ``embedded_iter`` over whole utterances with the phone
        boundaries free (HERest).
    bw_iter, embedded_iter : int
        HRest and HERest passes (5 and 5).
    mdl_factor : float
        Scale α of the MDL penalty of the trees (1.0: Shinoda & Watanabe's criterion).
    min_occupancy : float
        Least occupancy (HMM frames; for the duration tree, phone instances) of a tree leaf (10).
    boundary_slack : int or None
        HERest pruning band: a phone's states may occupy its labelled video frames widened by this
        many video frames on each side (4, i.e. 160 ms at 25 fps); None: anywhere in the utterance.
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
                 min_count: int = 10, max_iter: int = 20, tol: float = 1e-4, windows=None,
                 training: str = "baum-welch", bw_iter: int = 5, embedded_iter: int = 5, mdl_factor: float = 1.0,
                 min_occupancy: float = 10.0, boundary_slack: int | None = 4):
        self.context = context
        self.boundary_slack = boundary_slack
        self.training = training
        self.bw_iter = bw_iter
        self.embedded_iter = embedded_iter
        self.mdl_factor = mdl_factor
        self.min_occupancy = min_occupancy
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
        (:func:`talkinghead.hmm.train.fit_hmms`; for ``context="tree"``
        :func:`talkinghead.hmm.tree_train.fit_tree_hmms`); ``phones``: the K phone names of L."""
        # the estimator calls its trainer, never the reverse (tests/test_layering.py: no circles)
        if self.context == "tree":
            from talkinghead.hmm.tree_train import fit_tree_hmms

            return fit_tree_hmms(self, Ls, Vs, phones)
        from talkinghead.hmm.train import fit_hmms

        return fit_hmms(self, Ls, Vs, phones)

    def _check_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise NetworkError("PhoneHMMs is not trained: fit() or load_hmms() first")

    @property
    def n_out(self) -> int:
        """D, the size of the static vector (the AAM's n_appearance)."""
        self._check_fitted()
        return self.means_.shape[-1] // len(self.windows or DEFAULT_WINDOWS)

    def get_params(self) -> dict:
        return {k: getattr(self, k) for k in ("context", "n_states", "upsample", "var_floor", "min_count",
                                              "max_iter", "tol", "windows", "training", "bw_iter",
                                              "embedded_iter", "mdl_factor", "min_occupancy", "boundary_slack")}

    @property
    def slack_frames(self) -> int | None:
        """The HERest pruning band in HMM frames (``upsample × boundary_slack``; None: no band)."""
        return None if self.boundary_slack is None else self.upsample * self.boundary_slack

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

    def segment_states(self, segs, unseen: set | None = None) -> tuple[np.ndarray, np.ndarray]:
        """For phone segments ``segs`` (n) the flat state indices ``(n, S)`` (rows of
        ``means_.reshape(-1, 3D)``) and the duration-model rows ``(n,)``: the trees' leaves
        (``context="tree"``), else the :meth:`lookup` model ``m`` with states ``m·S + j``."""
        self._check_fitted()
        S = self.n_states
        if self.context == "tree":
            ctx = np.array([(s.left, s.current, s.right) for s in segs], np.int64).reshape(-1, 3)
            states = np.stack([self.trees_[j].leaves(ctx, self.questions_) for j in range(S)], axis=1)
            return states, self.trees_[S].leaves(ctx, self.questions_)
        m = np.array([self.lookup(s, unseen) for s in segs], np.int64)
        return m[:, None] * S + np.arange(S), m

    def state_sequence(self, L: np.ndarray, unseen: set | None = None) -> np.ndarray:
        """Per HMM frame ``(r·T,)`` the flat state index (a row of ``means_.reshape(-1, 3D)``):
        phone segments from L, each phone's frames split by :func:`state_durations`."""
        self._check_fitted()
        r = self.upsample
        segs = phone_segments(L, len(self.phones_))
        states, dur = self.segment_states(segs, unseen)
        out = []
        for seg, st, k in zip(segs, states, dur):
            d = state_durations(r * (seg.end - seg.start), self.dur_mean_[k], self.dur_var_[k])
            out.append(np.repeat(st, d))
        return np.concatenate(out)

    def frame_statistics(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means and variances ``(r·T, 3D)`` of a state sequence ``(r·T,)``."""
        E = self.means_.shape[-1]
        return self.means_.reshape(-1, E)[states], self.variances_.reshape(-1, E)[states]

    def describe(self, n_questions: int = 3) -> dict:
        """A summary for ``baseline info``: context, training, models or tied states, and for
        trees the leaves per state position and of the duration tree with their first questions."""
        self._check_fitted()
        out = {"context": self.context, "training": getattr(self, "training", "viterbi"),
               "states_per_phone": self.n_states, "n_models": len(self.names_)}
        if self.context == "tree":
            S = self.n_states
            out["trees"] = [{"tree": f"state {j + 1}" if j < S else "duration", "leaves": t.n_leaves,
                             "first_questions": t.first_questions(self.questions_)[:n_questions]}
                            for j, t in enumerate(self.trees_)]
        return out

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
        if self.context == "tree":
            arrays.update(_pack_trees(self.trees_))
            meta["questions"] = [[q.name, q.position, sorted(int(i) for i in q.phones)] for q in self.questions_]
        save_npz(path, arrays, meta)


_TREE_KEYS = ("question", "yes", "no", "leaf")


def _pack_trees(trees) -> dict:
    """The node arrays of several trees concatenated, with ``tree_offsets`` ``(n_trees + 1,)``."""
    out = {f"tree_{k}": np.concatenate([getattr(t, k) for t in trees]) for k in _TREE_KEYS}
    out["tree_offsets"] = np.concatenate([[0], np.cumsum([len(t.question) for t in trees])]).astype(np.int64)
    return out


def _unpack_trees(arrays: dict, n_trees: int, n_questions: int, n_leaves: list, path) -> list:
    from talkinghead.hmm.tree import Tree

    missing = [k for k in (*(f"tree_{k}" for k in _TREE_KEYS), "tree_offsets") if k not in arrays]
    if missing:
        raise ModelFileError(f"corrupt {HMM_FORMAT} file: a tree model without {missing}", path)
    off = arrays["tree_offsets"]
    if len(off) != n_trees + 1 or off[0] != 0 or np.any(np.diff(off) < 1) or off[-1] != len(arrays["tree_question"]):
        raise ModelFileError(f"corrupt {HMM_FORMAT} file: tree_offsets {off.tolist()[:8]} do not fit "
                             f"{n_trees} trees", path)
    trees = []
    for k in range(n_trees):
        t = Tree(*(arrays[f"tree_{key}"][off[k]:off[k + 1]].astype(np.int64) for key in _TREE_KEYS))
        n = len(t.question)
        inner = t.question >= 0
        ok = (np.all(t.question < n_questions) and np.all((t.yes[inner] > 0) & (t.yes[inner] < n))
              and np.all((t.no[inner] > 0) & (t.no[inner] < n))
              and np.all((t.leaf[~inner] >= 0) & (t.leaf[~inner] < n_leaves[k])))
        if not ok:
            raise ModelFileError(f"corrupt {HMM_FORMAT} file: tree {k} has a node pointing outside it", path)
        trees.append(t)
    return trees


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
    tree = meta["params"].get("context") == "tree"
    if tree:
        want = {"means": (M, n_win * meta["n_out"]), "variances": (M, n_win * meta["n_out"]), "stay": (M,),
                "dur_mean": (len(arrays["dur_mean"]), S), "dur_var": (len(arrays["dur_mean"]), S), "counts": (M,)}
    else:
        want = {"means": (M, S, n_win * meta["n_out"]), "variances": (M, S, n_win * meta["n_out"]),
                "stay": (M, S), "dur_mean": (M, S), "dur_var": (M, S), "counts": (M,)}
    for k, shape in want.items():
        if arrays[k].shape != shape:
            raise ModelFileError(f"corrupt {HMM_FORMAT} file: {k!r} has shape {arrays[k].shape}, "
                                 f"expected {shape} for {M} models of {S} states", path)
    if not tree and GLOBAL not in meta["names"]:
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
    arrays, meta = load_npz(path, HMM_FORMAT, HMM_READ_VERSIONS)
    _check_file(arrays, meta, path)
    p = dict(meta["params"])
    if meta.get("version") == 1:
        p.setdefault("training", "viterbi")  # version 1 had segmental k-means only
    if p.get("context") not in CONTEXTS or p.get("training") not in TRAINING:
        raise ModelFileError(f"corrupt {HMM_FORMAT} file: context {p.get('context')!r} / training "
                             f"{p.get('training')!r} unknown", path)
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
    if h.context == "tree":
        from talkinghead.hmm.tree import Question

        if "questions" not in meta:
            raise ModelFileError(f"corrupt {HMM_FORMAT} file: a tree model without its questions", path)
        h.questions_ = [Question(str(n), int(pos), frozenset(int(i) for i in ph)) for n, pos, ph in meta["questions"]]
        S = h.n_states
        h.trees_ = _unpack_trees(arrays, S + 1, len(h.questions_), [len(h.means_)] * S + [len(h.dur_mean_)], path)
    return h


register_model_reader(HMM_FORMAT, load_hmms, "talkinghead.hmm")  # load_run reads hmm.npz runs
