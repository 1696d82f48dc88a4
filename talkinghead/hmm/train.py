"""Maximum-likelihood training of the phone HMMs: HInit, then HRest and HERest (the HTK Book,
Sects. 8.2, 8.4, 8.5).

The phone boundaries come from the alignments (through the label matrix L, as the network sees
them), so each training *segment* — the ``r·n`` HMM frames of one phone — is known to start in
state 0 and end in state S−1 of its model.  For each model (``"*"``, every monophone, and with
``context="tri"`` every triphone seen at least ``min_count`` times) and its segments:

1. **uniform segmentation**: frame ``i`` of an ``n``-frame segment starts in state ``⌊i·S/n⌋``;
2. **M-step**: each state's Gaussian is the mean and variance of its frames (the variance floored
   at ``var_floor`` × the global variance of that feature: the constrained ML estimate), the
   self-loop ``a_jj = 1 − (segments) / (frames in j)`` (clipped to ``[1e-3, 1 − 1e-3]``);
3. **E-step**: the best state path of every segment under the current model (Viterbi in log
   space, vectorised over segments), the segmental k-means of HInit (Young et al., *The HTK
   Book*, Sect. 8.2);
4. repeat 2–3 until the log-likelihood per frame rises by less than ``tol``.

Each step maximises the same total best-path log-likelihood (over the parameters, then over the
paths), so it never falls (``history_`` records it; a test checks it).  Every model is trained
on its own segments — a monophone on all its phone's segments, so it is ready for triphones that
back off to it — and the objective is the sum over models.

With ``training="baum-welch"`` (the default) two Baum–Welch stages follow
(:mod:`talkinghead.hmm.baum_welch`, forward–backward in log space):

5. **HRest**: ``bw_iter`` passes within the segments, over the same (segment, model) instances;
6. **HERest**: ``embedded_iter`` passes over whole utterances, each phone through its own model
   (:meth:`~talkinghead.hmm.model.PhoneHMMs.lookup`), the phone models concatenated and the
   boundaries inside the utterance free.  Models no phone looks up (the global model, and with
   triphones the monophones of covered contexts) keep their HRest estimates.

Each stage maximises its own likelihood, which never falls from pass to pass (``history_``
records every pass with its ``stage``; a test checks it).

State durations (``dur_mean_``, ``dur_var_``) are the statistics over the segments of the frames
per state in the last pass: the Viterbi paths, or the expected occupancies of the last
Baum–Welch pass (for HERest, with the boundaries it found).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from talkinghead.errors import NetworkError
from talkinghead.hmm.baum_welch import Chains, accumulate, update
from talkinghead.hmm.features import delta_features, upsample
from talkinghead.hmm.forward_backward import viterbi_segments  # noqa: F401  (re-exported: part of this module's API)
from talkinghead.hmm.segments import GLOBAL, TRAINING, PhoneSegment, phone_segments

if TYPE_CHECKING:  # annotations only: the estimator imports its trainer, never the reverse
    from talkinghead.hmm.model import PhoneHMMs

log = logging.getLogger(__name__)

__all__ = ["TrainingSet", "fit_hmms", "gaussian_loglik", "prepare", "uniform_paths", "viterbi_segments"]

_STAY_CLIP = 1e-3
_CHUNK_FRAMES = 200_000
#: Rows of ``O`` gathered at a time by the M and E steps.  Every segment also trains the global
#: model (and a triphone its monophone), so the instance frames are 2–3× the frames of ``O``:
#: gathering them at once copied ``O`` two or three times over (5 GB at the paper's scale).
_GATHER_ROWS = 65_536


@dataclass
class TrainingSet:
    """Observations and segments of the training utterances at the HMM frame rate.

    ``O`` ``(F, 3D)`` every utterance's ``delta_features(upsample(V, r))`` concatenated;
    ``start``, ``length`` ``(N,)`` each phone segment's first row in ``O`` and its frame count;
    ``context`` ``(N, 3)`` its (left, current, right) phone indices; ``utt`` ``(N,)`` its
    utterance; ``utt_start``, ``utt_length`` ``(U,)`` each utterance's first row and frame count
    (its segments are consecutive, in order)."""

    O: np.ndarray
    start: np.ndarray
    length: np.ndarray
    context: np.ndarray
    utt: np.ndarray
    utt_start: np.ndarray
    utt_length: np.ndarray


def prepare(Ls, Vs, n_phones: int, r: int, windows=None) -> TrainingSet:
    """A :class:`TrainingSet` from label matrices ``[(T_k, 3K+3)]`` and targets ``[(T_k, D)]``."""
    if len(Ls) != len(Vs) or not Ls:
        raise NetworkError(f"{len(Ls)} label sequences and {len(Vs)} target sequences")
    Os, start, length, ctx, utt = [], [], [], [], []
    offset = 0
    for k, (L, V) in enumerate(zip(Ls, Vs)):
        if len(L) != len(V):
            raise NetworkError(f"utterance {k}: {len(L)} label frames but {len(V)} target frames")
        O = delta_features(upsample(V, r), windows)
        for s in phone_segments(L, n_phones):
            start.append(offset + r * s.start)
            length.append(r * (s.end - s.start))
            ctx.append((s.left, s.current, s.right))
            utt.append(k)
        Os.append(O)
        offset += len(O)
    utt_length = np.array([len(O) for O in Os], np.int64)
    return TrainingSet(np.concatenate(Os), np.asarray(start, np.int64), np.asarray(length, np.int64),
                       np.asarray(ctx, np.int64).reshape(-1, 3), np.asarray(utt, np.int64),
                       np.concatenate([[0], np.cumsum(utt_length)[:-1]]).astype(np.int64), utt_length)


def gaussian_loglik(O: np.ndarray, means: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """Diagonal-Gaussian log densities ``log N(o_t; μ_j, diag σ²_j)``: ``O`` ``(n, E)``,
    ``means``/``variances`` ``(S, E)`` -> ``(n, S)``."""
    iv = 1.0 / variances
    quad = (O * O) @ iv.T - 2.0 * O @ (means * iv).T + np.sum(means * means * iv, axis=1)
    return -0.5 * (quad + np.sum(np.log(2 * np.pi * variances), axis=1))


def uniform_paths(lengths: np.ndarray, S: int) -> list[np.ndarray]:
    """Uniform segmentation: frame ``i`` of an ``n``-frame segment in state ``⌊i·S/n⌋``."""
    return [(np.arange(n) * S) // n for n in lengths]


@dataclass
class _Instances:
    """(segment, model) pairs: each segment trains its monophone, ``"*"`` and maybe its triphone."""

    seg: np.ndarray     # (I,) segment index
    model: np.ndarray   # (I,) model row
    frames: np.ndarray  # (ΣI frames,) row of O of each instance frame, instance after instance
    offsets: np.ndarray  # (I + 1,) start of each instance in ``frames``


def _model_set(est: PhoneHMMs, data: TrainingSet, phones) -> tuple[list[str], _Instances]:
    S = est.n_states
    ok = data.length >= S
    if not ok.all():
        log.info("%d of %d segments are shorter than %d HMM frames and are left out of training "
                 "(upsample=%d)", int((~ok).sum()), len(ok), S, est.upsample)
    segs = np.flatnonzero(ok)
    if not len(segs):
        raise NetworkError(f"no phone segment spans {S} HMM frames: raise upsample (now {est.upsample})")
    names = [GLOBAL]
    index = {GLOBAL: 0}
    pairs = []

    def row(name):
        if name not in index:
            index[name] = len(names)
            names.append(name)
        return index[name]

    tri_counts: dict[str, int] = {}
    if est.context == "tri":
        for n in segs:
            l, c, r = data.context[n]
            key = f"{phones[l]}-{phones[c]}+{phones[r]}"
            tri_counts[key] = tri_counts.get(key, 0) + 1
    for n in segs:
        l, c, r = data.context[n]
        pairs.append((n, 0))
        pairs.append((n, row(phones[c])))
        if est.context == "tri":
            key = f"{phones[l]}-{phones[c]}+{phones[r]}"
            if tri_counts[key] >= est.min_count:
                pairs.append((n, row(key)))
    seg = np.array([p[0] for p in pairs], np.int64)
    model = np.array([p[1] for p in pairs], np.int64)
    lens = data.length[seg]
    offsets = np.concatenate([[0], np.cumsum(lens)])
    frames = np.repeat(data.start[seg] - offsets[:-1], lens) + np.arange(offsets[-1])
    return names, _Instances(seg, model, frames, offsets)


def _m_step(est: PhoneHMMs, data: TrainingSet, inst: _Instances, state: np.ndarray, M: int, floor: np.ndarray):
    """ML Gaussians and self-loops from a state per instance frame ``state`` ``(ΣI frames,)``."""
    S = est.n_states
    frame_model = np.repeat(inst.model, np.diff(inst.offsets))
    key = frame_model * S + state
    n = np.bincount(key, minlength=M * S).astype(np.float64)
    if np.any(n == 0):
        raise NetworkError("a state got no frames (segments shorter than the number of states?)")
    E = data.O.shape[1]
    s1, s2 = np.zeros((M * S, E)), np.zeros((M * S, E))   # Σ o and Σ o² per state
    for a in range(0, len(key), _GATHER_ROWS):
        k = key[a:a + _GATHER_ROWS]
        O = data.O[inst.frames[a:a + _GATHER_ROWS]]
        A = sp.csr_matrix((np.ones(len(k)), (k, np.arange(len(k)))), shape=(M * S, len(k)))
        s1 += A @ O
        s2 += A @ (O * O)
    mean = s1 / n[:, None]
    var = s2 / n[:, None] - mean * mean
    var = np.maximum(var, floor)
    segs_per_model = np.bincount(inst.model, minlength=M).astype(np.float64)
    stay = 1.0 - np.repeat(segs_per_model, S) / n
    stay = np.clip(stay, _STAY_CLIP, 1 - _STAY_CLIP)
    est.means_ = mean.reshape(M, S, E)
    est.variances_ = var.reshape(M, S, E)
    est.stay_ = stay.reshape(M, S)


def _e_step(est: PhoneHMMs, data: TrainingSet, inst: _Instances) -> tuple[np.ndarray, float]:
    """Viterbi paths of every instance (chunks of similar length) -> (state per frame, total score)."""
    S = est.n_states
    lens = np.diff(inst.offsets)
    logb = np.empty((len(inst.frames), S))
    frame_model = np.repeat(inst.model, lens)
    for m in np.unique(inst.model):
        rows = np.flatnonzero(frame_model == m)
        for a in range(0, len(rows), _GATHER_ROWS):
            r = rows[a:a + _GATHER_ROWS]
            logb[r] = gaussian_loglik(data.O[inst.frames[r]], est.means_[m], est.variances_[m])
    state = np.empty(len(inst.frames), np.int64)
    total = 0.0
    order = np.argsort(lens, kind="stable")
    a = 0
    while a < len(order):
        b = a + 1
        while b < len(order) and (b + 1 - a) * lens[order[b]] <= _CHUNK_FRAMES:
            b += 1
        idx = order[a:b]
        T = int(lens[idx].max())
        pos = inst.offsets[idx][:, None] + np.minimum(np.arange(T)[None, :], lens[idx][:, None] - 1)
        stay = est.stay_[inst.model[idx]]
        paths, scores = viterbi_segments(logb[pos], lens[idx], np.log(stay), np.log1p(-stay))
        valid = np.arange(T)[None, :] < lens[idx][:, None]
        state[pos[valid]] = paths[valid]
        total += float(scores.sum())
        a = b
    return state, total


def _pool(est: PhoneHMMs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model set as a pool of states: ``(means (M·S, E), variances (M·S, E), stay (M·S,))``."""
    E = est.means_.shape[-1]
    return est.means_.reshape(-1, E), est.variances_.reshape(-1, E), est.stay_.reshape(-1)


def _set_pool(est: PhoneHMMs, means, variances, stay) -> None:
    est.means_, est.variances_ = means.reshape(est.means_.shape), variances.reshape(est.variances_.shape)
    est.stay_ = stay.reshape(est.stay_.shape)


def _segment_chains(data: TrainingSet, seg: np.ndarray, states: np.ndarray) -> Chains:
    """HRest chains: segment ``seg[i]`` through the pool states ``states[i]`` ``(I, S)``."""
    return Chains(data.start[seg], data.length[seg], states, np.full(len(seg), states.shape[1], np.int64))


def _utterance_chains(data: TrainingSet, seg_states: np.ndarray, slack: int | None = None
                      ) -> tuple[Chains, np.ndarray]:
    """HERest chains: each utterance through its phones' pool states concatenated (``seg_states``
    ``(N, S)`` per segment), and the utterances kept (those with at least one frame per state).
    ``slack`` (HMM frames): each phone's states may only occupy its labelled frames widened by
    ``slack`` on both sides (a pruning band; None: anywhere)."""
    S = seg_states.shape[1]
    n_seg = np.bincount(data.utt, minlength=len(data.utt_start))
    keep = np.flatnonzero((n_seg > 0) & (data.utt_length >= n_seg * S))
    if len(keep) < len(data.utt_start):
        log.info("%d utterance(s) have fewer HMM frames than states and are left out of embedded re-estimation",
                 len(data.utt_start) - len(keep))
    first = np.concatenate([[0], np.cumsum(n_seg)[:-1]])
    lists = [seg_states[first[u]:first[u] + n_seg[u]].ravel() for u in keep]
    chains = Chains.from_lists(data.utt_start[keep], data.utt_length[keep], lists)
    if slack is not None:
        win = np.zeros(chains.states.shape + (2,), np.int64)
        for k, u in enumerate(keep):
            segs = slice(first[u], first[u] + n_seg[u])
            lo = np.maximum(data.start[segs] - data.utt_start[u] - slack, 0)
            hi = np.minimum(data.start[segs] + data.length[segs] - data.utt_start[u] + slack, data.utt_length[u])
            win[k, :n_seg[u] * S] = np.repeat(np.stack([lo, hi], 1), S, axis=0)
        chains.windows = win
    return chains, keep


def _segment_positions(data: TrainingSet, keep: np.ndarray, positions: np.ndarray, S: int) -> np.ndarray:
    """Per segment ``(N, S)`` the occupancy of each of its states from HERest chain positions
    ``(U_kept, Q)``; segments of utterances left out get NaN."""
    out = np.full((len(data.utt), S), np.nan)
    n_seg = np.bincount(data.utt, minlength=len(data.utt_start))
    first = np.concatenate([[0], np.cumsum(n_seg)[:-1]])
    for k, u in enumerate(keep):
        out[first[u]:first[u] + n_seg[u]] = positions[k, :n_seg[u] * S].reshape(-1, S)
    return out


def _em_passes(est, history: list, stage: str, O, chains: Chains, floor, passes: int, method: str,
               n_frames: int, pool=None, set_pool=None) -> np.ndarray:
    """``passes`` E + M steps over ``chains`` (Baum–Welch or Viterbi, :mod:`talkinghead.hmm.baum_welch`),
    stopping when the log-likelihood per frame rises by less than ``est.tol``; the history gets
    the log-likelihood of each E-step.  Returns the chain-position occupancies of the last E-step."""
    pool = pool or (lambda: _pool(est))
    set_pool = set_pool or (lambda *a: _set_pool(est, *a))
    positions = None
    for it in range(passes):
        mu, var, stay = pool()
        stats = accumulate(O, chains, mu, var, stay, method)
        set_pool(*update(stats, mu, var, stay, floor))
        positions = stats.positions
        history.append({"stage": stage, "iteration": it, "loglik": stats.loglik,
                        "loglik_per_frame": stats.loglik / n_frames})
        log.info("HMM %s pass %d: log-likelihood %.6g (%.4f per frame)", stage, it, stats.loglik,
                 stats.loglik / n_frames)
        same = [h for h in history if h["stage"] == stage]
        if len(same) > 1 and same[-1]["loglik_per_frame"] - same[-2]["loglik_per_frame"] < est.tol:
            break
    return positions


def _durations(est: PhoneHMMs, model: np.ndarray, d: np.ndarray, M: int) -> None:
    """Per model the mean and variance ``(M, S)`` of its instances' state durations ``d`` ``(I, S)``
    (``model`` ``(I,)``), variances floored at ``var_floor`` × their global variance (≥ 1e-3)."""
    S = d.shape[1]
    counts = np.bincount(model, minlength=M)
    dur_mean, dur_sq = np.zeros((M, S)), np.zeros((M, S))
    np.add.at(dur_mean, model, d)
    np.add.at(dur_sq, model, d * d)
    dur_mean /= counts[:, None]
    dur_var = dur_sq / counts[:, None] - dur_mean ** 2
    global_dur_var = float(d.var()) if d.size > 1 else 1.0
    est.dur_mean_ = dur_mean
    est.dur_var_ = np.maximum(dur_var, max(est.var_floor * global_dur_var, 1e-3))
    est.counts_ = counts.astype(np.int64)


def _baum_welch(est: PhoneHMMs, data: TrainingSet, inst: _Instances, names: list, phones, floor, history: list,
                d: np.ndarray) -> np.ndarray:
    """HRest passes within the segments (every instance: global, monophone, triphone models), then
    HERest passes over whole utterances through each phone's own model (:meth:`PhoneHMMs.lookup`).
    Returns per instance the expected state durations ``(I, S)`` of the last pass (``d``, the
    Viterbi durations, where no pass ran)."""
    S = est.n_states
    states = inst.model[:, None] * S + np.arange(S)
    pos = _em_passes(est, history, "hrest", data.O, _segment_chains(data, inst.seg, states), floor, est.bw_iter,
                     "baum-welch", len(inst.frames))
    d = pos if pos is not None else d
    if est.embedded_iter > 0:
        index = {n: i for i, n in enumerate(names)}
        probe = type(est)(context=est.context)
        probe.phones_, probe.index_, probe.means_ = list(phones), index, est.means_
        rows = np.array([probe.lookup(PhoneSegment(0, 1, *map(int, c))) for c in data.context], np.int64)
        chains, keep = _utterance_chains(data, rows[:, None] * S + np.arange(S), est.slack_frames)
        pos = _em_passes(est, history, "herest", data.O, chains, floor, est.embedded_iter, "baum-welch",
                         int(chains.length.sum()))
        seg_d = _segment_positions(data, keep, pos, S)[inst.seg]
        d = np.where(np.isnan(seg_d), d, seg_d)
    return d


def fit_hmms(est: PhoneHMMs, Ls, Vs, phones) -> PhoneHMMs:
    """Train ``est`` (a :class:`PhoneHMMs`) on ``Ls`` ``[(T_k, 3K+3)]`` / ``Vs`` ``[(T_k, D)]``
    by the procedure in the module text; ``phones``: the K phone names of L.  Returns ``est``."""
    if est.context == "tree":
        raise ValueError("context 'tree' is trained by talkinghead.hmm.tree_train.fit_tree_hmms "
                         "(PhoneHMMs.fit chooses the trainer)")
    if est.context not in ("mono", "tri"):
        raise ValueError(f"context must be 'mono', 'tri' or 'tree', got {est.context!r}")
    if est.training not in TRAINING:
        raise ValueError(f"training must be one of {TRAINING}, got {est.training!r}")
    if est.n_states < 1 or est.upsample < 1:
        raise ValueError("n_states and upsample must be >= 1")
    phones = list(phones)
    S = est.n_states
    data = prepare(Ls, Vs, len(phones), est.upsample, est.windows)
    names, inst = _model_set(est, data, phones)
    M = len(names)
    floor = est.var_floor * data.O.var(axis=0)
    floor = np.maximum(floor, 1e-12)
    state = np.concatenate(uniform_paths(np.diff(inst.offsets), S))
    history = []
    n_frames = len(inst.frames)
    for it in range(est.max_iter + 1):
        _m_step(est, data, inst, state, M, floor)
        state, ll = _e_step(est, data, inst)
        history.append({"stage": "viterbi", "iteration": it, "loglik": ll, "loglik_per_frame": ll / n_frames})
        log.info("HMM iteration %d: log-likelihood %.6g (%.4f per frame)", it, ll, ll / n_frames)
        if it and history[-1]["loglik_per_frame"] - history[-2]["loglik_per_frame"] < est.tol:
            break
    _m_step(est, data, inst, state, M, floor)  # parameters of the final paths
    lens = np.diff(inst.offsets)
    d = np.zeros((len(lens), S))
    np.add.at(d, (np.repeat(np.arange(len(lens)), lens), state), 1.0)
    if est.training == "baum-welch":
        d = _baum_welch(est, data, inst, names, phones, floor, history, d)
    _durations(est, inst.model, d, M)
    est.names_ = names
    est.index_ = {n: i for i, n in enumerate(names)}
    est.phones_ = phones
    est.history_ = history
    unseen = sorted(set(phones) - set(names))
    if unseen:
        log.info("%d phone(s) have no training segment and back off to %r: %s", len(unseen), GLOBAL,
                 ", ".join(unseen))
    log.info("trained %d HMMs (%s, %s) of %d states on %d segments", M, est.context, est.training, S,
             len(data.length))
    return est
