"""A lip-sync measure without downloaded weights: the audio-visual offset of a talking-head
video and a SyncNet-style confidence, from a linear audio-mouth model.

The visual signal is the **mouth opening** per frame: the mean distance between the three
upper and the three lower inner-lip points (iBUG 62-64 against 68-66, 1-based), taken from the
landmarks or, for a synthesised trajectory, from the shape that Eq. 7 of Fan et al. (2015)
reconstructs from each appearance vector v (:func:`mouth_opening_from_appearance`).  The audio
signal is the log energy of each video frame's samples (:func:`audio_envelope`), or any acoustic
features per frame such as MFCCs (:func:`talkinghead.audio.features.audio_features`).

For every lag k = −K ... K frames (the video delayed by k frames against the audio) the two
are compared over the frames they share:

* a 1-D audio signal: the Pearson correlation r(k) of m(t + k) and e(t);
* features ``(T, d)``: the canonical correlation of the 1-D mouth signal with the d features
  (FaceSync's CCA with one visual variable: the multiple correlation of the least-squares fit
  of m(t + k) from the features, ridge-regularised).

The distance is d(k) = 1 − r(k).  As in SyncNet (Chung & Zisserman 2016) the **offset** is the
lag of the smallest distance, and the **confidence** is median(d) − min(d): large when one lag
stands out, near 0 when no lag is better than the others (silence, a frozen face).  Positive
offsets mean the video lags the audio (ITU-R BT.1359 puts detectability at audio 45 ms early
and 125 ms late).  A natural recording need not sit at offset 0 (the mouth moves before the
voice starts, Chandrasekaran et al. 2009): compare systems with the recorded video's offset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from talkinghead.errors import AudioError

__all__ = ["INNER_LIP_PAIRS", "mouth_opening", "mouth_opening_from_appearance", "audio_envelope",
           "SyncResult", "sync_curve", "measure_sync"]

#: 0-based iBUG-68 indices of the inner lips: (upper, lower) pairs 62/68, 63/67, 64/66 (1-based)
INNER_LIP_PAIRS = ((61, 67), (62, 66), (63, 65))


def mouth_opening(shapes, indices=None) -> np.ndarray:
    """Mouth opening per frame: ``shapes (T, N, 2)`` -> ``(T,)``, the mean inner-lip gap.

    ``indices``: the iBUG-68 index of each of the N points (an AAM built on a subset of the
    landmarks, ``aam.model_indices_``); None when N = 68."""
    S = np.asarray(shapes, dtype=np.float64)
    if S.ndim != 3 or S.shape[2] != 2:
        raise AudioError(f"shapes must be (T, N, 2) points, got shape {S.shape}")
    where = {int(k): j for j, k in enumerate(range(S.shape[1]) if indices is None else indices)}
    try:
        pairs = [(where[u], where[l]) for u, l in INNER_LIP_PAIRS]
    except KeyError as e:
        raise AudioError(f"the shapes lack inner-lip point {e.args[0]} (iBUG-68, 0-based)") from None
    return np.mean([np.linalg.norm(S[:, u] - S[:, l], axis=1) for u, l in pairs], axis=0)


def mouth_opening_from_appearance(aam, V) -> np.ndarray:
    """The mouth opening of the shapes that Eq. 7 reconstructs from appearance vectors
    ``V (T, n_a)`` (``aam``: a fitted :class:`talkinghead.aam.AAM`; normalised frame) -> ``(T,)``."""
    b_s, _ = aam.params_from_appearance(np.asarray(V, dtype=np.float64))
    return mouth_opening(aam.reconstruct_shape(b_s), getattr(aam, "model_indices_", None))


def audio_envelope(wave, sr: float, fps: float, n_frames: int, floor: float = 1e-10) -> np.ndarray:
    """Log energy ln(mean s²) of the samples of each video frame [tΔ, (t+1)Δ): ``(n_frames,)``
    (frames past the end of the audio get the floor)."""
    w = np.asarray(wave, dtype=np.float64)
    if w.ndim == 2:
        w = w.mean(axis=1)
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)):
        raise AudioError(f"audio must be a finite non-empty mono wave, got shape {np.shape(wave)}")
    edges = np.round(np.arange(n_frames + 1) * sr / fps).astype(np.int64)
    sq = np.concatenate([[0.0], np.cumsum(w * w)])
    e = np.clip(edges, 0, len(w))
    n = np.maximum(edges[1:] - edges[:-1], 1)
    return np.log(np.maximum((sq[e[1:]] - sq[e[:-1]]) / n, floor))


@dataclass
class SyncResult:
    """The measure of one video: ``offset_frames`` / ``offset_ms`` (positive: the video lags),
    ``confidence`` (median − min distance), the curve ``lags (2K+1,)`` frames and
    ``distances (2K+1,)`` = 1 − r(k), and ``fps``."""

    offset_frames: int
    offset_ms: float
    confidence: float
    lags: np.ndarray
    distances: np.ndarray
    fps: float

    def to_dict(self) -> dict:
        return {"offset_ms": self.offset_ms, "offset_frames": self.offset_frames, "confidence": self.confidence,
                "lags": [int(v) for v in self.lags], "distances": [float(v) for v in self.distances]}


def _correlation(m: np.ndarray, A: np.ndarray, ridge: float) -> float:
    """Pearson r of m with A (1-D), or the canonical correlation of m with the columns of A."""
    m = m - m.mean()
    if A.ndim == 1:
        a = A - A.mean()
        den = np.sqrt((m @ m) * (a @ a))
        return float(m @ a / den) if den > 0 else 0.0
    A = A - A.mean(axis=0)
    G = A.T @ A
    w = np.linalg.solve(G + ridge * np.trace(G) / len(G) * np.eye(len(G)), A.T @ m)   # least squares, ridge
    return _correlation(m, A @ w, 0.0)


def sync_curve(mouth, audio, max_shift: int = 8, ridge: float = 1e-2, min_overlap: int = 10):
    """Distances d(k) = 1 − r(k) for lags k = −K ... K (K = ``max_shift`` frames): r(k) compares
    ``mouth[t + k]`` with ``audio[t]`` over the frames both have.

    ``mouth (T,)``; ``audio (T,)`` (an envelope) or ``(T, d)`` features (canonical correlation,
    ``ridge`` as a fraction of the mean eigenvalue).  Returns ``(lags (2K+1,), d (2K+1,))``."""
    m = np.asarray(mouth, dtype=np.float64)
    a = np.asarray(audio, dtype=np.float64)
    T = min(len(m), len(a))
    if T - max_shift < min_overlap:
        raise AudioError(f"{T} frames are too few for lags of ±{max_shift} (need {max_shift + min_overlap})")
    lags = np.arange(-max_shift, max_shift + 1)
    d = np.empty(len(lags))
    for j, k in enumerate(lags):
        t = np.arange(max(0, -k), min(T, T - k))               # t and t + k both inside
        d[j] = 1.0 - _correlation(m[t + k], a[t], ridge)
    return lags, d


def measure_sync(mouth, audio, fps: float = 25.0, max_shift: int = 8, **kw) -> SyncResult:
    """The SyncNet statistic on :func:`sync_curve`: offset = the lag of the smallest distance
    (in frames and ms), confidence = median(d) − min(d)."""
    lags, d = sync_curve(mouth, audio, max_shift, **kw)
    j = int(np.argmin(d))
    return SyncResult(int(lags[j]), float(lags[j] * 1000.0 / fps), float(np.median(d) - d[j]), lags, d, float(fps))
