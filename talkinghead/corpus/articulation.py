"""Articulation model of the synthetic speaker: phones -> articulatory parameters -> landmarks.

Three pure steps, each a function of arrays:

1. :func:`phone_targets` — every phone has a *visual target* (where the articulators
   would go if the phone were spoken alone) and a *dominance* (how strongly it
   holds them), per articulatory parameter (:data:`PARAMS`): jaw opening, lip
   aperture, lip spread (+) / rounding (-), protrusion, bilabial closure
   (p/b/m), lower-lip tuck under the upper teeth (f/v) and tongue-tip
   visibility (th/dh/l).
2. :func:`coarticulate` — Cohen & Massaro's dominance-function model
   ("Modeling coarticulation in synthetic visual speech", in *Models and
   Techniques in Computer Animation*, 1993): segment ``s`` with centre ``c_s``
   has, for parameter ``p``, the dominance
   ``D_sp(t) = α_sp exp(-θ_sp |t - c_s|^k)`` with a separate rate ``θ`` before
   (anticipation) and after (carry-over) the centre, and the trajectory is the
   dominance-weighted mean of the targets,
   ``F_p(t) = Σ_s D_sp(t) T_sp / Σ_s D_sp(t)``.  Every frame therefore depends on
   the phones on both sides; anticipatory lip rounding spreads over several
   consonants (small ``θ`` before rounded vowels), bilabial closure is sharp.
   Per-utterance speaking style (gain, spread bias, coarticulation rate) and
   smooth AR(1) noise are added by :func:`speaking_style` / :func:`articulate`.
3. :func:`landmarks_from_params` — a geometric mouth/jaw model moving the 68 iBUG
   points of a neutral face: the chin drops with the jaw, the lower lip follows
   the jaw, the inner lips part by the aperture and meet under closure, the
   corners move in and out with spread / rounding, protrusion thickens and
   rounds the lips, the tuck lifts the lower lip to the upper teeth.

Blinks and head motion (:func:`blink_track`, :func:`head_motion`,
:func:`apply_blinks`, :func:`apply_head_motion`) complete the ground-truth
landmark trajectory.  All randomness comes from a ``np.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from talkinghead.errors import PhoneSetError

#: Articulatory parameters, in column order of the ``(T, P)`` trajectories.
PARAMS = ("jaw", "aperture", "spread", "protrusion", "closure", "tuck", "tongue")
P = len(PARAMS)
_J, _A, _S, _R, _C, _U, _T = range(P)

# Visual targets (jaw, aperture, spread, protrusion, closure, tuck, tongue) of the
# Festival "radio" phone set (CMUdict + ax, pau, sil), one row per viseme class:
# phones of a class share one target.  Values follow the usual viseme classes
# (e.g. Fisher 1968; Cappelletta & Harte 2012): open / mid / close vowels,
# spread front vs. rounded back vowels, bilabials, labiodentals, dentals,
# alveolars, post-alveolars (rounded), velars, glides.
_VISEME_TARGETS: dict[tuple[str, ...], tuple[float, ...]] = {
    # vowels (each its own class)
    ("aa",): (0.90, 0.80, 0.05, 0.00, 0, 0, 0),
    ("ae",): (0.75, 0.70, 0.40, 0.00, 0, 0, 0),
    ("ah",): (0.60, 0.55, 0.10, 0.00, 0, 0, 0),
    ("ao",): (0.75, 0.60, -0.45, 0.40, 0, 0, 0),
    ("aw",): (0.80, 0.70, -0.25, 0.30, 0, 0, 0),
    ("ax",): (0.35, 0.35, 0.00, 0.00, 0, 0, 0),
    ("ay",): (0.75, 0.65, 0.25, 0.00, 0, 0, 0),
    ("eh",): (0.55, 0.50, 0.35, 0.00, 0, 0, 0),
    ("er",): (0.35, 0.30, -0.30, 0.40, 0, 0, 0),
    ("ey",): (0.45, 0.45, 0.50, 0.00, 0, 0, 0),
    ("ih",): (0.35, 0.35, 0.45, 0.00, 0, 0, 0),
    ("iy",): (0.20, 0.25, 0.70, 0.00, 0, 0, 0),
    ("ow",): (0.50, 0.40, -0.60, 0.60, 0, 0, 0),
    ("oy",): (0.55, 0.45, -0.40, 0.40, 0, 0, 0),
    ("uh",): (0.35, 0.30, -0.40, 0.40, 0, 0, 0),
    ("uw",): (0.25, 0.20, -0.80, 0.80, 0, 0, 0),
    # bilabials, labiodentals, dentals
    ("p", "b", "m"): (0.15, 0.00, 0.00, 0.00, 1, 0, 0),
    ("f", "v"): (0.20, 0.10, 0.10, 0.00, 0, 1, 0),
    ("th", "dh"): (0.25, 0.30, 0.10, 0.00, 0, 0, 1),
    # alveolars, post-alveolars, velars
    ("t", "d", "n"): (0.25, 0.25, 0.10, 0.00, 0, 0, 0),
    ("s", "z"): (0.15, 0.15, 0.30, 0.00, 0, 0, 0),
    ("l",): (0.35, 0.30, 0.05, 0.00, 0, 0, 0.5),
    ("sh", "zh", "ch", "jh"): (0.20, 0.25, -0.30, 0.60, 0, 0, 0),
    ("k", "g"): (0.35, 0.30, 0.00, 0.00, 0, 0, 0),
    ("ng",): (0.30, 0.25, 0.00, 0.00, 0, 0, 0),
    # glides and h
    ("r",): (0.25, 0.20, -0.40, 0.50, 0, 0, 0),
    ("w",): (0.15, 0.10, -0.90, 0.80, 0, 0, 0),
    ("y",): (0.20, 0.20, 0.50, 0.00, 0, 0, 0),
    ("hh",): (0.40, 0.40, 0.00, 0.00, 0, 0, 0),
    # silence: relaxed, lips lightly together
    ("pau", "sil"): (0.05, 0.00, 0.00, 0.00, 0, 0, 0),
}
_TARGETS: dict[str, tuple[float, ...]] = {ph: t for phones, t in _VISEME_TARGETS.items() for ph in phones}
_ALIASES = {"h#": "sil", "sp": "pau", "spn": "pau", "": "sil", "_": "pau", "hv": "hh", "axr": "er",
            "ix": "ih", "ux": "uw", "dx": "d", "nx": "n", "el": "l", "em": "m", "en": "n"}

_VOWELS = {"aa", "ae", "ah", "ao", "aw", "ax", "ay", "eh", "er", "ey", "ih", "iy", "ow", "oy", "uh", "uw"}
_ROUNDED = {"ao", "aw", "er", "ow", "oy", "uh", "uw", "w", "r", "sh", "zh", "ch", "jh"}

#: Phones the model knows (Festival radio set as used by the slt voice).
PHONES = tuple(sorted(_TARGETS))


def normalise_phone(phone: str) -> str:
    """Lower-case, strip ARPAbet stress digits and map common aliases (``h#``, ``sp``...)."""
    p = phone.strip().lower().rstrip("012")
    return _ALIASES.get(p, p)


@dataclass(frozen=True)
class Dominance:
    """Dominance-function parameters of one phone: ``alpha (P,)``, ``theta_before (P,)``,
    ``theta_after (P,)`` in 1/s, and the shared exponent ``k``."""

    alpha: np.ndarray
    theta_before: np.ndarray
    theta_after: np.ndarray
    k: float = 1.0


def _dominance(phone: str) -> Dominance:
    """Dominance of ``phone`` per parameter (Cohen & Massaro 1993, Section 4).

    Vowels dominate jaw and aperture; consonants other than bilabials and
    labiodentals dominate them weakly (so they take the jaw of their vowels);
    rounded phones anticipate their rounding early (small ``θ`` before);
    closure, tuck and tongue belong to their own phones with sharp fall-off;
    ``hh`` is almost transparent (takes the shape of the next vowel).
    """
    a = np.full(P, 0.5)
    tb = np.full(P, 22.0)
    ta = np.full(P, 22.0)
    if phone in _VOWELS:
        a[[_J, _A]] = 1.0
        a[[_S, _R]] = 0.9
        a[[_C, _U, _T]] = 0.15
    elif phone in ("p", "b", "m"):
        a[:] = 0.4
        a[[_C, _A]] = 2.0
        tb[[_C, _A]] = ta[[_C, _A]] = 40.0
    elif phone in ("f", "v"):
        a[:] = 0.4
        a[[_U, _A]] = 2.0
        tb[[_U, _A]] = ta[[_U, _A]] = 40.0
    elif phone in ("th", "dh", "l"):
        a[:] = 0.35
        a[_T] = 1.5
        tb[_T] = ta[_T] = 40.0
    elif phone in ("pau", "sil"):
        a[:] = 0.7
        tb[:] = ta[:] = 12.0
    elif phone == "hh":
        a[:] = 0.05
    else:  # other consonants: weak jaw, moderate lips
        a[[_J, _A]] = 0.35
        a[[_S, _R]] = 0.3
        a[[_C, _U, _T]] = 0.3
    if phone in _ROUNDED:
        a[[_S, _R]] = 1.0
        tb[[_S, _R]] = 8.0  # anticipatory rounding reaches far ahead
        ta[[_S, _R]] = 15.0
    return Dominance(a, tb, ta)


def phone_targets(phones: Sequence[str], path=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Targets and dominance parameters of a phone sequence.

    Returns ``targets (S, P)``, ``alpha (S, P)``, ``theta_before (S, P)``,
    ``theta_after (S, P)``.  Raises :class:`PhoneSetError` for a phone outside
    :data:`PHONES` (after :func:`normalise_phone`).
    """
    S = len(phones)
    targets = np.zeros((S, P))
    alpha = np.zeros((S, P))
    tb = np.zeros((S, P))
    ta = np.zeros((S, P))
    for i, ph in enumerate(phones):
        p = normalise_phone(ph)
        if p not in _TARGETS:
            where = f" in {path}" if path else ""
            raise PhoneSetError(f"phone {ph!r} (segment {i}){where} has no visual target; known: {' '.join(PHONES)}")
        targets[i] = _TARGETS[p]
        d = _dominance(p)
        alpha[i], tb[i], ta[i] = d.alpha, d.theta_before, d.theta_after
    return targets, alpha, tb, ta


def frame_times(n_frames: int, fps: float) -> np.ndarray:
    """Centres of the frames ``(T,)`` in seconds: frame t covers ``[t/fps, (t+1)/fps)``."""
    return (np.arange(n_frames) + 0.5) / float(fps)


def coarticulate(times: np.ndarray, centres: np.ndarray, targets: np.ndarray, alpha: np.ndarray,
                 theta_before: np.ndarray, theta_after: np.ndarray, k: float = 1.0) -> np.ndarray:
    """Cohen–Massaro blending: ``F_p(t) = Σ_s D_sp(t) T_sp / Σ_s D_sp(t)``.

    ``times (T,)`` s; ``centres (S,)`` s; ``targets, alpha, theta_* (S, P)``.
    ``D_sp(t) = α_sp exp(-θ_sp |t - c_s|^k)`` with ``θ = theta_before`` for
    ``t < c_s`` (anticipation) and ``theta_after`` otherwise.  Returns ``(T, P)``.
    """
    tau = times[:, None] - centres[None, :]  # (T, S)
    before = (tau < 0)[:, :, None]
    theta = np.where(before, theta_before[None], theta_after[None])  # (T, S, P)
    dist = np.abs(tau)[:, :, None] ** k
    # subtract the per-frame minimum exponent for numerical stability (cancels in the ratio)
    expo = -theta * dist + np.log(alpha[None])
    expo -= expo.max(axis=1, keepdims=True)
    dom = np.exp(expo)
    return (dom * targets[None]).sum(axis=1) / dom.sum(axis=1)


@dataclass(frozen=True)
class SpeakingStyle:
    """Per-utterance style: ``gain`` scales jaw/aperture, ``spread_bias`` shifts the lip
    width, ``rate`` scales every ``θ`` (faster, crisper speech > 1), ``noise`` is the
    std of the AR(1) perturbation, ``rho`` its frame-to-frame correlation."""

    gain: float = 1.0
    spread_bias: float = 0.0
    rate: float = 1.0
    noise: float = 0.03
    rho: float = 0.85


def speaking_style(rng: np.random.Generator) -> SpeakingStyle:
    """Draw a speaking style: gain ~ logN(0, 0.15), spread bias ~ N(0, 0.12),
    rate ~ logN(0, 0.2), noise std ~ U(0.02, 0.045)."""
    return SpeakingStyle(
        gain=float(np.exp(rng.normal(0, 0.15))),
        spread_bias=float(rng.normal(0, 0.12)),
        rate=float(np.exp(rng.normal(0, 0.2))),
        noise=float(rng.uniform(0.02, 0.045)),
    )


def ar1_noise(n: int, dims: int, std: float, rho: float, rng: np.random.Generator) -> np.ndarray:
    """Stationary AR(1) noise ``x_t = ρ x_{t-1} + sqrt(1-ρ²) σ ε_t`` of shape ``(n, dims)``."""
    eps = rng.standard_normal((n, dims)) * std
    out = np.empty((n, dims))
    if n == 0:
        return out
    out[0] = eps[0]
    s = np.sqrt(1.0 - rho * rho)
    for t in range(1, n):
        out[t] = rho * out[t - 1] + s * eps[t]
    return out


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def finish_params(traj: np.ndarray) -> np.ndarray:
    """Make closure, tuck and tongue decisive and clip to the parameter ranges (in place, returned):
    ``closure = smoothstep((c - 0.35) / 0.4)`` so a bilabial really seals the lips; jaw, aperture,
    protrusion, closure, tuck and tongue lie in [0, 1] (jaw, aperture up to 1.1), spread in [-1, 1]."""
    traj[:, _C] = _smoothstep((traj[:, _C] - 0.35) / 0.4)
    traj[:, _U] = _smoothstep((traj[:, _U] - 0.30) / 0.45)
    traj[:, _T] = _smoothstep((traj[:, _T] - 0.25) / 0.5)
    lo = np.array([0, 0, -1, 0, 0, 0, 0.0])
    hi = np.array([1.1, 1.1, 1, 1, 1, 1, 1.0])
    return np.clip(traj, lo, hi)


def articulate(starts: np.ndarray, ends: np.ndarray, phones: Sequence[str], n_frames: int, fps: float,
               style: SpeakingStyle | None = None, rng: np.random.Generator | None = None,
               path=None, segment_gain: np.ndarray | None = None) -> np.ndarray:
    """Articulatory trajectories ``(T, P)`` of a phone segmentation, Cohen–Massaro model.

    ``starts, ends (S,)`` seconds, ``phones`` S symbols.  Blends the targets with
    :func:`coarticulate` at the frame centres (every ``θ`` times ``style.rate``), applies the
    ``style`` (:func:`apply_style`: gain on jaw/aperture, spread bias, AR(1) noise from ``rng``,
    none when ``rng`` is None), then :func:`finish_params`.  Columns follow :data:`PARAMS`.
    (:func:`talkinghead.corpus.coarticulation.articulate` chooses the model.)

    ``segment_gain (S,)`` (prosody, :func:`prosodic_gain`) scales the jaw and aperture
    *targets* of each segment before the blending, so an emphasised syllable's wider
    opening is coarticulated into its neighbours in both directions like any target.
    """
    style = style or SpeakingStyle(noise=0.0)
    starts = np.asarray(starts, dtype=np.float64)
    ends = np.asarray(ends, dtype=np.float64)
    targets, alpha, tb, ta = phone_targets(phones, path)
    if segment_gain is not None:
        targets[:, [_J, _A]] *= np.asarray(segment_gain, dtype=np.float64)[:, None]
    traj = coarticulate(frame_times(n_frames, fps), 0.5 * (starts + ends), targets, alpha, tb * style.rate,
                        ta * style.rate)
    return finish_params(apply_style(traj, style, rng))


def apply_style(traj: np.ndarray, style: SpeakingStyle, rng: np.random.Generator | None) -> np.ndarray:
    """The per-utterance style on a raw trajectory ``(T, P)`` (in place, returned): jaw and aperture
    times ``style.gain``, spread plus ``style.spread_bias``, AR(1) noise of ``style.noise`` from
    ``rng`` (none when ``rng`` is None)."""
    traj[:, [_J, _A]] *= style.gain
    traj[:, _S] += style.spread_bias
    if rng is not None and style.noise > 0:
        traj += ar1_noise(len(traj), P, style.noise, style.rho, rng)
    return traj


# ----------------------------------------------------------------------------- geometry

@dataclass(frozen=True)
class MouthGeometry:
    """Reference measurements of the neutral face, in pixels.

    ``mouth_width`` = distance of the outer corners 48-54; ``centre`` = mean of the
    inner-lip corners 60, 64; ``upper_thickness`` / ``lower_thickness`` = vertical
    extent of the upper / lower lip at the centre; ``teeth_height`` = visible
    height of the upper teeth when open (a fraction of the mouth width).
    """

    mouth_width: float
    centre: np.ndarray
    upper_thickness: float
    lower_thickness: float
    teeth_height: float

    @classmethod
    def from_landmarks(cls, pts: np.ndarray) -> "MouthGeometry":
        pts = np.asarray(pts, dtype=np.float64)
        mw = float(np.linalg.norm(pts[54] - pts[48]))
        centre = 0.5 * (pts[60] + pts[64])
        up = float(max(pts[62, 1] - pts[51, 1], 0.06 * mw))
        low = float(max(pts[57, 1] - pts[66, 1], 0.10 * mw))
        return cls(mw, centre, up, low, 0.16 * mw)


def _lip_profile(x: np.ndarray, half_width: float) -> np.ndarray:
    """Opening profile along the mouth: 1 at the centre, 0 at the corners (cosine)."""
    u = np.clip(np.abs(x) / np.maximum(half_width, 1e-6), 0, 1)
    return np.cos(0.5 * np.pi * u) ** 0.8


def landmarks_from_params(params: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """Move the mouth and jaw of ``neutral (68, 2)`` by articulatory ``params (T, P)`` -> ``(T, 68, 2)``.

    A hand-built geometric model in units of the mouth width ``w`` (measured on
    the neutral face, :class:`MouthGeometry`), with image y pointing down:

    * jaw drop ``d = 0.32 w · jaw``: chin (8) moves down by ``d``, the jaw contour
      by ``d`` times a cosine weight that is 0 at the ears (0, 16);
    * lip width: every lip point's horizontal offset from the mouth centre is
      scaled by ``0.93 + 0.10 spread - 0.24 protrusion - 0.05 closure``;
    * inner gap ``g = (0.30 w · aperture + 0.45 d)(1 - closure)(1 - 0.75 tuck)``
      shaped by a cosine profile from centre to corners; the upper inner lip rises by
      ``0.15 g``, the lower inner lip sits at ``upper + g``;
    * lip thickness: upper / lower lips thicken by ``1 + 0.5 protrusion`` and, under
      closure, press (``-15 %``); the tuck pulls the lower lip up by its thickness
      so it rests against the upper teeth;
    * mouth corners drop by ``0.25 d`` with the jaw.

    Points outside mouth and jaw are unchanged.
    """
    params = np.atleast_2d(np.asarray(params, dtype=np.float64))
    neutral = np.asarray(neutral, dtype=np.float64)
    T = params.shape[0]
    g = MouthGeometry.from_landmarks(neutral)
    w = g.mouth_width
    cx, cy = g.centre
    jaw, ap, spread, prot, clo, tuck = (params[:, i][:, None] for i in range(6))
    out = np.repeat(neutral[None], T, axis=0)

    d = 0.32 * w * jaw  # (T, 1)
    # jaw contour: weight by angle along the jaw, 0 at the ears, 1 at the chin
    jw = np.sin(np.linspace(0, np.pi, 17)) ** 1.5
    out[:, 0:17, 1] += d * jw[None]
    # a slight inward pull of the lower jaw sides as it opens (rotation about the ears)
    out[:, 0:17, 0] += -0.04 * d * jw[None] * np.sign(neutral[0:17, 0] - cx)[None]

    # --- lips
    width_scale = 0.93 + 0.10 * spread - 0.24 * prot - 0.05 * clo  # (T, 1)
    lips = np.arange(48, 68)
    out[:, lips, 0] = cx + (neutral[lips, 0][None] - cx) * width_scale
    half = 0.5 * w * width_scale  # (T, 1)

    gap = (0.30 * w * ap + 0.45 * d) * (1 - clo) * (1 - 0.75 * tuck)  # (T, 1)
    corner_drop = 0.25 * d
    # inner lip midline: the neutral corners' height, lowered a little with the jaw
    mid = cy + corner_drop  # (T, 1)
    thick_up = g.upper_thickness * (1 + 0.5 * prot - 0.15 * clo)
    thick_low = g.lower_thickness * (1 + 0.5 * prot - 0.15 * clo) * (1 - 0.25 * tuck)

    upper_inner = [61, 62, 63]
    lower_inner = [67, 66, 65]
    upper_outer = [49, 50, 51, 52, 53]
    lower_outer = [59, 58, 57, 56, 55]
    xo_ui = out[:, upper_inner, 0] - cx
    xo_li = out[:, lower_inner, 0] - cx
    # rounded lips open as an 'o' (flatter profile), spread lips as a slit (peaked profile)
    power = np.clip(0.8 - 0.5 * prot, 0.3, 1.0)
    prof_ui = _lip_profile(xo_ui, half) ** (power / 0.8)
    prof_li = _lip_profile(xo_li, half) ** (power / 0.8)
    # the closed lips meet along the neutral upper inner lip's curve (60 % of it: keeps the
    # smile line); the gap opens below it
    curve_up = neutral[upper_inner, 1] - cy
    upper_y = mid + 0.6 * curve_up[None] - 0.15 * gap * prof_ui
    lower_y = mid + 0.6 * curve_up[None] + gap * prof_li
    lower_y = np.maximum(lower_y, upper_y)
    out[:, upper_inner, 1] = upper_y
    out[:, lower_inner, 1] = lower_y
    for c in (60, 64, 48, 54):
        out[:, c, 1] = mid[:, 0] + (neutral[c, 1] - cy)

    # outer contours follow the inner ones at the lip thickness, shaped like the neutral lip
    n_up = neutral[upper_outer, 1] - np.interp(neutral[upper_outer, 0], neutral[[60, 61, 62, 63, 64], 0],
                                                neutral[[60, 61, 62, 63, 64], 1])
    n_up = n_up / max(-n_up.min(), 1e-6)  # <= 0, -1 at the thickest
    xs_ui = out[:, [60, 61, 62, 63, 64], 0]
    ys_ui = out[:, [60, 61, 62, 63, 64], 1]
    xs_li = out[:, [64, 65, 66, 67, 60], 0][:, ::-1]
    ys_li = out[:, [64, 65, 66, 67, 60], 1][:, ::-1]
    n_low = neutral[lower_outer, 1] - np.interp(neutral[lower_outer, 0], neutral[[60, 67, 66, 65, 64], 0],
                                                 neutral[[60, 67, 66, 65, 64], 1])
    n_low = n_low / max(n_low.max(), 1e-6)  # >= 0, 1 at the thickest
    for t in range(T):
        base_u = np.interp(out[t, upper_outer, 0], xs_ui[t], ys_ui[t])
        out[t, upper_outer, 1] = base_u + n_up * thick_up[t, 0]
        base_l = np.interp(out[t, lower_outer, 0], xs_li[t], ys_li[t])
        out[t, lower_outer, 1] = base_l + n_low * thick_low[t, 0]
    # tuck: the lower lip rolls up and in under the upper teeth
    out[:, lower_outer, 1] -= (0.35 * g.lower_thickness * tuck) * n_low[None]
    return out


# ----------------------------------------------------------------------------- blinks, head motion

def blink_track(n_frames: int, fps: float, rng: np.random.Generator, rate_hz: float = 0.3,
                duration_s: float = 0.25) -> np.ndarray:
    """Eyelid closure ``(T,)`` in [0, 1]: blinks as a Poisson process of ``rate_hz``,
    each a fast close / slower open (asymmetric raised-cosine, ~``duration_s`` long)."""
    out = np.zeros(n_frames)
    t = rng.exponential(1.0 / rate_hz) * 0.6
    total = n_frames / fps
    while t < total:
        dur = duration_s * rng.uniform(0.8, 1.25)
        times = frame_times(n_frames, fps)
        u = (times - t) / dur
        close = np.where((u >= 0) & (u < 0.35), np.sin(0.5 * np.pi * u / 0.35), 0)
        opening = np.where((u >= 0.35) & (u < 1), np.cos(0.5 * np.pi * (u - 0.35) / 0.65), 0)
        out = np.maximum(out, close + opening)
        t += dur + rng.exponential(1.0 / rate_hz)
    return np.clip(out, 0, 1)


def apply_blinks(shapes: np.ndarray, closure: np.ndarray) -> np.ndarray:
    """Lower the upper eyelids (37, 38 / 43, 44) towards the lower lids (41, 40 / 47, 46)
    by ``0.92 · closure`` and lift the lower lids slightly.  ``shapes (T, 68, 2)``."""
    out = shapes.copy()
    c = closure[:, None]
    for up, low in (((37, 38), (41, 40)), ((43, 44), (47, 46))):
        yu = shapes[:, list(up), 1]
        yl = shapes[:, list(low), 1]
        out[:, list(up), 1] = yu + 0.92 * c * (yl - yu)
        out[:, list(low), 1] = yl - 0.05 * c * (yl - yu)
    return out


@dataclass(frozen=True)
class HeadMotion:
    """Per-frame similarity of the head: ``angle (T,)`` radians, ``scale (T,)``,
    ``shift (T, 2)`` pixels, about the fixed ``pivot (2,)``."""

    angle: np.ndarray
    scale: np.ndarray
    shift: np.ndarray
    pivot: np.ndarray

    def matrices(self) -> np.ndarray:
        """``(T, 2, 3)`` affine matrices ``x -> s R (x - pivot) + pivot + shift``."""
        c, s = np.cos(self.angle) * self.scale, np.sin(self.angle) * self.scale
        A = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], 1)  # (T, 2, 2)
        b = self.pivot[None] + self.shift - np.einsum("tij,j->ti", A, self.pivot)
        return np.concatenate([A, b[:, :, None]], axis=2)


def smooth_noise(n: int, dims: int, std: float, sigma_frames: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian-filtered white noise ``(n, dims)`` rescaled to standard deviation ``std``."""
    pad = int(4 * sigma_frames) + 1
    x = rng.standard_normal((n + 2 * pad, dims))
    k = np.exp(-0.5 * (np.arange(-pad, pad + 1) / sigma_frames) ** 2)
    k /= k.sum()
    y = np.stack([np.convolve(x[:, d], k, mode="same") for d in range(dims)], 1)[pad:pad + n]
    # the filtered noise has std sqrt(sum k^2); normalise analytically (not per draw, so short
    # utterances keep their natural variation)
    return y * (std / np.sqrt((k ** 2).sum()))


def head_motion(n_frames: int, pivot: np.ndarray, rng: np.random.Generator, angle_deg: float = 1.5,
                scale: float = 0.012, shift_px: float = 2.0, sigma_frames: float = 10.0) -> HeadMotion:
    """Small, slow head motion: rotation (std ``angle_deg``), scale (std ``scale``) and
    translation (std ``shift_px``), each smooth noise with a Gaussian time scale of
    ``sigma_frames`` plus an utterance-level offset."""
    z = smooth_noise(n_frames, 4, 1.0, sigma_frames, rng) + 0.5 * rng.standard_normal(4)[None]
    return HeadMotion(
        angle=np.deg2rad(angle_deg) * z[:, 0],
        scale=1.0 + scale * z[:, 1],
        shift=shift_px * z[:, 2:4],
        pivot=np.asarray(pivot, dtype=np.float64),
    )


def apply_head_motion(shapes: np.ndarray, motion: HeadMotion) -> np.ndarray:
    """Apply the per-frame similarities to ``shapes (T, N, 2)``."""
    M = motion.matrices()
    return np.einsum("tij,tnj->tni", M[:, :, :2], shapes) + M[:, None, :, 2]


def expression_track(n_frames: int, rng: np.random.Generator, smile_std: float = 0.35,
                     sigma_frames: float = 25.0) -> tuple[np.ndarray, float]:
    """Slow, speech-independent expression: a smile track ``(T,)`` (smooth noise around a
    per-utterance level, std ``smile_std``) and a per-utterance left/right asymmetry
    ``~ N(0, 0.5)``.  Real speakers' faces vary in ways the phones do not predict."""
    smile = smooth_noise(n_frames, 1, smile_std, sigma_frames, rng)[:, 0] + rng.normal(0, smile_std)
    return np.clip(smile, -1, 1), float(rng.normal(0, 0.5))


def apply_expression(shapes: np.ndarray, smile: np.ndarray, asymmetry: float, neutral: np.ndarray) -> np.ndarray:
    """Raise and widen the mouth corners with ``smile (T,)`` (``0.05 w`` up, ``0.03 w`` out at
    ``smile = 1``; ``w`` = mouth width), the outer lip points by half as much, and tilt the
    mouth by ``asymmetry`` (one corner up by ``0.02 w``, the other down).  ``shapes (T, 68, 2)``."""
    out = shapes.copy()
    w = float(np.linalg.norm(neutral[54] - neutral[48]))
    s = smile[:, None]
    for idx, weight in (((48, 60), 1.0), ((54, 64), 1.0), ((49, 59), 0.5), ((53, 55), 0.5)):
        side = -1.0 if idx[0] in (48, 49, 59, 60) else 1.0
        for i in idx:
            out[:, i, 1] -= weight * (0.05 * w * s[:, 0] + side * 0.02 * w * asymmetry)
            out[:, i, 0] += weight * side * 0.03 * w * s[:, 0]
    return out


# ----------------------------------------------------------------------------- prosody

def phrases(phones: Sequence[str]) -> np.ndarray:
    """Phrase index ``(S,)`` of each segment: phrases are the runs between silences
    (``pau``/``sil``); silences get -1."""
    out = np.full(len(phones), -1)
    k, inside = -1, False
    for i, ph in enumerate(phones):
        if normalise_phone(ph) in ("pau", "sil"):
            inside = False
            continue
        if not inside:
            k, inside = k + 1, True
        out[i] = k
    return out


def declination_gain(phones: Sequence[str], declination: float = 0.2) -> np.ndarray:
    """Jaw/aperture gain ``(S,)`` of declination: articulation is larger at the start of a phrase
    than at its end (the jaw follows the falling intonation and loudness), falling linearly by
    ``declination`` over each pause-delimited phrase, centred on 1 (pauses: 1)."""
    ph = [normalise_phone(p) for p in phones]
    phrase = phrases(ph)
    gain = np.ones(len(ph))
    for k in range(phrase.max() + 1 if len(ph) else 0):
        idx = np.nonzero(phrase == k)[0]
        u = np.linspace(0.0, 1.0, len(idx)) if len(idx) > 1 else np.zeros(1)
        gain[idx] = 1.0 + declination * (0.5 - u)
    return gain


def prosodic_gain(phones: Sequence[str], rng: np.random.Generator, accent_prob: float = 0.3,
                  accent_gain: float = 0.25, declination: float = 0.2, declining: bool = True
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Jaw/aperture gain ``(S,)`` per segment from prosody, and the accented vowels ``(S,)`` bool.

    Two regularities of read speech, in a form that needs no prosodic annotation:

    * *declination* (:func:`declination_gain`; left out with ``declining`` False, for a model
      that has its own) -- carried by the labels (the pauses);
    * *pitch accents* -- a random ``accent_prob`` of the vowels carry an accent and
      open wider by ``accent_gain`` times ``U(0.6, 1.4)`` (the position of the
      accent is what the phones do not say; the network sees its effect only in the
      images, as with a real speaker).
    """
    S = len(phones)
    ph = [normalise_phone(p) for p in phones]
    gain = declination_gain(ph, declination) if declining else np.ones(S)
    vowel = np.array([p in _VOWELS for p in ph], dtype=bool)
    accented = vowel & (rng.random(S) < accent_prob)
    gain[accented] *= 1.0 + accent_gain * rng.uniform(0.6, 1.4, int(accented.sum()))
    return gain, accented


def accent_track(times: np.ndarray, centres: np.ndarray, accented: np.ndarray, width_s: float = 0.12) -> np.ndarray:
    """Brow raise ``(T,)`` in [0, 1]: a Gaussian bump of ``width_s`` around each accented
    segment's centre (eyebrows rise with pitch accents; Cavé et al. 1996)."""
    c = np.asarray(centres)[np.asarray(accented, dtype=bool)]
    if len(c) == 0:
        return np.zeros(len(times))
    bumps = np.exp(-0.5 * ((times[:, None] - c[None]) / width_s) ** 2)
    return np.clip(bumps.max(axis=1), 0.0, 1.0)


def apply_brows(shapes: np.ndarray, raise_: np.ndarray, neutral: np.ndarray, amount: float = 0.05) -> np.ndarray:
    """Lift the eyebrows (17-26) by ``amount`` inter-ocular distances times ``raise_ (T,)``,
    the inner ends most.  ``shapes (T, 68, 2)``."""
    out = shapes.copy()
    iod = float(np.linalg.norm(neutral[45] - neutral[36]))
    weight = np.array([0.6, 0.8, 0.9, 1.0, 1.0, 1.0, 1.0, 0.9, 0.8, 0.6])
    out[:, 17:27, 1] -= amount * iod * raise_[:, None] * weight[None]
    return out


def expression_drift(n_frames: int, rng: np.random.Generator, std: float = 0.25,
                     sigma_frames: float = 100.0) -> np.ndarray:
    """A slow drift ``(T,)`` of the smile level (time scale ``sigma_frames``, ~4 s): mood
    changes across a sentence, slower than the 1 s smile track of :func:`expression_track`."""
    return smooth_noise(n_frames, 1, std, sigma_frames, rng)[:, 0]


def phone_visual_targets() -> Mapping[str, tuple[float, ...]]:
    """The table of per-phone targets (read-only view, for documentation and tests)."""
    return dict(_TARGETS)
