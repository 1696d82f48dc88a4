"""Landmark noise as a real face tracker gives it, fitted from tracked video.

A tracker's landmarks jitter around the true face: each frame is detected
afresh, so the error is a random process with a size and a frame-to-frame
correlation, and points of one contour tend to move together.  The model here
describes, for each landmark group ``g`` (jaw, brows, nose, eyes, outer lip,
inner lip), the error of every point coordinate as the sum of

* a *common* component shared by all points of the group (the contour shifts), and
* an independent *per-point* component,

each a stationary AR(1) process ``e_t = ρ e_{t-1} + sqrt(1 - ρ²) σ ε_t``, so the
model has four numbers per group: ``σ_common, ρ_common, σ_point, ρ_point``.  Sizes
are in units of the inter-ocular distance (outer eye corners 36-45), so the model
carries over to a face of another size.

**Fitting** (:meth:`TrackerNoiseModel.fit`) from tracked sequences ``(T, 68, 2)``:

1. the *smoothed track* is a Savitzky–Golay filter along time (window 7 frames,
   quadratic; Savitzky & Golay 1964), which follows speech movements of a few
   frames but not frame-to-frame jitter; the residual ``r = x - S x`` is the tracker
   error seen through the high-pass filter ``h = δ - S``;
2. per group, the common residual is the group mean of ``r`` and the per-point
   residual what is left; from each, the variance ``v`` and lag-1
   autocorrelation ``c`` over all interior frames of all sequences;
3. the filter is undone exactly: an AR(1) process ``(σ, ρ)`` seen through ``h`` has
   variance ``σ² Σ_ij h_i h_j ρ^|i-j|`` and lag-1 autocorrelation
   ``Σ_ij h_i h_j ρ^|i-j+1| / Σ_ij h_i h_j ρ^|i-j|`` (:func:`filtered_ar1_moments`),
   a function of ``ρ`` only, so ``ρ`` solves ``c`` (Brent's method) and ``σ`` then
   follows from ``v``;
4. the split into common and per-point parts is corrected for the mean of ``n``
   independent per-point errors, which adds ``σ_point² / n`` to the common variance
   and removes it from each point's residual.

What the residual holds besides tracker error -- real motion faster than the
smoother follows, the integer rounding of the detector output -- is counted as
noise, so the fitted sizes are an upper bound for the tracker alone.

The shipped fit (``talkinghead/data/speaker/tracker_noise.json``) comes from
the dlib landmarks of the eleven GRID clips (``tests/data/faces/grid_landmarks.npz``
holds them; ``talkinghead corpus tracker-noise`` refits it).  Pure NumPy/SciPy, no I/O
besides :func:`load_model` / :meth:`TrackerNoiseModel.to_json`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from talkinghead.errors import TalkingHeadError

#: iBUG 68 landmark groups.
GROUPS: dict[str, tuple[int, int]] = {
    "jaw": (0, 17), "brows": (17, 27), "nose": (27, 36), "eyes": (36, 48),
    "outer_lip": (48, 60), "inner_lip": (60, 68),
}
MODEL_FORMAT = "talkinghead-tracker-noise"
MODEL_VERSION = 1
BUILTIN = Path(__file__).resolve().parent.parent / "data" / "speaker" / "tracker_noise.json"


def inter_ocular(landmarks: np.ndarray) -> float:
    """Median distance of the outer eye corners 36 and 45 over ``landmarks (T, 68, 2)`` or ``(68, 2)``."""
    lm = np.asarray(landmarks, dtype=np.float64).reshape(-1, 68, 2)
    return float(np.median(np.linalg.norm(lm[:, 45] - lm[:, 36], axis=1)))


def savgol_kernel(window: int = 7, order: int = 2) -> np.ndarray:
    """The Savitzky–Golay smoothing kernel ``(window,)`` (value at the centre)."""
    from scipy.signal import savgol_coeffs

    return savgol_coeffs(window, order)


def highpass_kernel(window: int = 7, order: int = 2) -> np.ndarray:
    """``h = δ - S``: the residual ``x - S x`` as one FIR filter ``(window,)``."""
    h = -savgol_kernel(window, order)
    h[window // 2] += 1.0
    return h


def residuals(track: np.ndarray, window: int = 7, order: int = 2) -> np.ndarray:
    """``x - S x`` along axis 0 of ``track (T, ...)``, interior frames only ``(T - window + 1, ...)``
    (the filter needs ``window // 2`` frames on each side)."""
    h = highpass_kernel(window, order)
    x = np.asarray(track, dtype=np.float64)
    T = x.shape[0]
    if T < window:
        raise ValueError(f"a track of {T} frames is shorter than the smoother's window {window}")
    # correlation with h (symmetric, so convolution gives the same)
    out = np.zeros((T - window + 1,) + x.shape[1:])
    for k, hk in enumerate(h):
        out += hk * x[k:T - window + 1 + k]
    return out


def filtered_ar1_moments(rho: float, h: np.ndarray) -> tuple[float, float]:
    """Variance (for ``σ = 1``) and lag-1 autocorrelation of a unit AR(1) process with
    coefficient ``rho`` after the FIR filter ``h``."""
    n = len(h)
    i = np.arange(n)
    d = i[:, None] - i[None, :]
    hh = h[:, None] * h[None, :]
    var = float((hh * rho ** np.abs(d)).sum())
    lag1 = float((hh * rho ** np.abs(d + 1)).sum())
    return var, lag1 / var


RHO_MAX = 0.9


def solve_ar1(variance: float, lag1: float, h: np.ndarray, rho_max: float = RHO_MAX) -> tuple[float, float, bool]:
    """``(σ, ρ, at_bound)`` of the AR(1) process whose filtered version has ``variance``
    and lag-1 autocorrelation ``lag1``.

    The filtered lag-1 autocorrelation rises with ``ρ`` from ``-0.49`` (white noise,
    window 7) towards ``-0.36`` (``ρ -> 1``) and flattens there, where the high-pass
    hides almost all of a slow error; so ``ρ`` is searched in ``[0, rho_max]`` (Brent's
    method) and an observed value outside the reachable range takes the nearer end
    (``at_bound`` True).
    """
    from scipy.optimize import brentq

    def f(r):
        return filtered_ar1_moments(r, h)[1] - lag1

    lo, hi = 0.0, float(rho_max)
    if f(lo) >= 0:
        rho, at_bound = lo, f(lo) > 0
    elif f(hi) <= 0:
        rho, at_bound = hi, f(hi) < 0
    else:
        rho, at_bound = float(brentq(f, lo, hi, xtol=1e-10)), False
    v1, _ = filtered_ar1_moments(rho, h)
    return float(np.sqrt(max(variance, 0.0) / v1)), rho, bool(at_bound)


def _lag1(x: np.ndarray) -> tuple[float, float]:
    """Variance and lag-1 autocorrelation of zero-mean residual sequences ``x (n, T)``."""
    v = float((x ** 2).mean())
    c = float((x[:, 1:] * x[:, :-1]).mean()) / v if v > 0 else 0.0
    return v, c


@dataclass
class TrackerNoiseModel:
    """Per-group AR(1) model of a tracker's landmark error (see the module text).

    Parameters
    ----------
    window, order : int
        Savitzky–Golay smoother of the fit.

    Learned attributes
    ------------------
    groups_ : dict name -> {"sigma_common", "rho_common", "sigma_point", "rho_point"}
        sizes in inter-ocular units.
    observed_ : dict name -> {"residual_sd_px", "residual_lag1", ...} the raw statistics.
    bounded_ : dict name -> the ``rho_*`` that took the end of the search range (:func:`solve_ar1`).
    n_sequences_, n_frames_ : int
    """

    window: int = 7
    order: int = 2

    def fit(self, sequences: Sequence[np.ndarray], source: str = "") -> "TrackerNoiseModel":
        """Fit from tracked landmark sequences, each ``(T_k, 68, 2)`` pixels."""
        h = highpass_kernel(self.window, self.order)
        per_group: dict[str, dict[str, list]] = {g: {"common": [], "point": [], "px": []} for g in GROUPS}
        n_frames = 0
        for seq in sequences:
            seq = np.asarray(seq, dtype=np.float64)
            if seq.ndim != 3 or seq.shape[1:] != (68, 2):
                raise TalkingHeadError(f"tracked landmarks must be (T, 68, 2), got {seq.shape}")
            iod = inter_ocular(seq)
            r = residuals(seq / iod, self.window, self.order)  # (T', 68, 2)
            n_frames += len(seq)
            for g, (a, b) in GROUPS.items():
                rg = r[:, a:b]  # (T', n, 2)
                common = rg.mean(axis=1)  # (T', 2)
                point = rg - common[:, None]
                per_group[g]["common"].append(common.T)  # (2, T')
                per_group[g]["point"].append(point.reshape(len(point), -1).T)  # (2n, T')
                per_group[g]["px"].append((rg * iod).reshape(len(rg), -1).T)
        self.groups_, self.observed_, self.bounded_ = {}, {}, {}
        for g, (a, b) in GROUPS.items():
            n = b - a
            vc, cc = _lag1(np.concatenate(per_group[g]["common"], axis=1))
            vp, cp = _lag1(np.concatenate(per_group[g]["point"], axis=1))
            vx, cx = _lag1(np.concatenate(per_group[g]["px"], axis=1))
            # the point residual lost 1/n of each point's variance to the group mean ...
            vp_true = vp / (1.0 - 1.0 / n)
            sp, rp, bp = solve_ar1(vp_true, cp, h)
            # ... which went into the common residual
            var_point_filtered = vp_true / n
            sc, rc, bc = solve_ar1(max(vc - var_point_filtered, 0.0), cc, h)
            self.groups_[g] = {"sigma_common": sc, "rho_common": rc, "sigma_point": sp, "rho_point": rp}
            self.bounded_[g] = [name for name, b in (("rho_common", bc), ("rho_point", bp)) if b]
            self.observed_[g] = {"residual_sd_px": float(np.sqrt(vx)), "residual_lag1": cx,
                                 "common_residual_sd": float(np.sqrt(vc)), "common_residual_lag1": cc,
                                 "point_residual_sd": float(np.sqrt(vp)), "point_residual_lag1": cp}
        self.n_sequences_ = len(sequences)
        self.n_frames_ = n_frames
        self.source_ = source
        return self

    # -- sampling
    def sample(self, n_frames: int, inter_ocular_px: float, rng: np.random.Generator) -> np.ndarray:
        """Tracker error ``(T, 68, 2)`` in pixels for a face of ``inter_ocular_px``."""
        from talkinghead.corpus.articulation import ar1_noise

        out = np.zeros((n_frames, 68, 2))
        for g, (a, b) in GROUPS.items():
            p = self.groups_[g]
            n = b - a
            common = ar1_noise(n_frames, 2, p["sigma_common"], p["rho_common"], rng)
            point = ar1_noise(n_frames, 2 * n, p["sigma_point"], p["rho_point"], rng).reshape(n_frames, n, 2)
            out[:, a:b] = (common[:, None] + point) * inter_ocular_px
        return out

    # -- serialisation (small JSON shipped in the package)
    def to_json(self) -> dict:
        return {"format": MODEL_FORMAT, "version": MODEL_VERSION, "window": self.window, "order": self.order,
                "units": "inter-ocular distance (points 36-45)", "source": self.source_,
                "n_sequences": self.n_sequences_, "n_frames": self.n_frames_,
                "groups": {g: {k: round(v, 6) for k, v in p.items()} for g, p in self.groups_.items()},
                "rho_max": RHO_MAX, "at_bound": self.bounded_,
                "observed": {g: {k: round(v, 6) for k, v in p.items()} for g, p in self.observed_.items()}}

    @classmethod
    def from_json(cls, obj: Mapping, path=None) -> "TrackerNoiseModel":
        if obj.get("format") != MODEL_FORMAT or obj.get("version") != MODEL_VERSION:
            raise TalkingHeadError(f"{path or 'tracker noise model'}: not a {MODEL_FORMAT} v{MODEL_VERSION} file")
        m = cls(window=int(obj["window"]), order=int(obj["order"]))
        missing = set(GROUPS) - set(obj["groups"])
        if missing:
            raise TalkingHeadError(f"{path or 'tracker noise model'}: groups missing: {sorted(missing)}")
        m.groups_ = {g: {k: float(v) for k, v in obj["groups"][g].items()} for g in GROUPS}
        m.observed_ = {g: dict(v) for g, v in obj.get("observed", {}).items()}
        m.bounded_ = {g: list(v) for g, v in obj.get("at_bound", {}).items()}
        m.n_sequences_, m.n_frames_ = int(obj.get("n_sequences", 0)), int(obj.get("n_frames", 0))
        m.source_ = str(obj.get("source", ""))
        return m


def load_model(path=None) -> TrackerNoiseModel:
    """The shipped GRID/dlib fit, or a model JSON written by :meth:`TrackerNoiseModel.to_json`."""
    p = Path(path) if path is not None else BUILTIN
    try:
        obj = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise TalkingHeadError(f"{p}: cannot read the tracker noise model ({exc})") from exc
    return TrackerNoiseModel.from_json(obj, p)


def iid_noise(n_frames: int, sd_px: float, rng: np.random.Generator) -> np.ndarray:
    """Independent Gaussian jitter ``(T, 68, 2)`` of ``sd_px`` pixels per coordinate."""
    return rng.normal(0.0, sd_px, (n_frames, 68, 2))


def read_tracked_clips(paths: Sequence) -> tuple[list[str], list[np.ndarray]]:
    """Tracked landmark sequences from ``.npz`` files (each array ``(T, 68, 2)``), ``.npy``
    files or directories of per-frame ``.pts`` -> ``(names, sequences)``."""
    from talkinghead.aam.landmarks import read_landmark_sequence

    names, seqs = [], []
    for p in map(Path, paths):
        if p.suffix == ".npz":
            with np.load(p, allow_pickle=False) as z:
                for k in sorted(z.files):
                    names.append(k)
                    seqs.append(np.asarray(z[k], dtype=np.float64))
        else:
            names.append(p.stem)
            seqs.append(read_landmark_sequence(p, n_points=68))
    return names, seqs
