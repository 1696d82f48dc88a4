"""The long-range articulation model of the synthetic speaker (``--coarticulation lookahead``).

:func:`talkinghead.corpus.articulation.coarticulate` (Cohen & Massaro 1993) blends per-phone
targets with dominance functions that decay in *seconds*: its reach is about two phones, the
same family as a context-dependent HMM with MLPG.  This model builds the trajectory from the
effects that speech science describes as reaching further, each read from the labels alone
(phones and their durations), so that a sequence model could learn it:

* **look-ahead lip rounding** (Henke 1966, *Dynamic articulatory model of speech production
  using computer simulation*, MIT; Benguerel & Cowan 1974, *Phonetica* 30, 41-55, measured
  the anticipation over up to six consonants): a consonant that is not specified for the lips
  takes the lip setting (spread, protrusion) of the next segment that is, so rounding begins
  at the *first consonant after the last unrounded vowel* however many consonants follow.
  The reach is counted in segments, not seconds (:func:`lip_specification`);
* **vowel-to-vowel coarticulation** (Öhman 1966, *JASA* 39, 151-168): jaw and aperture follow
  a vowel *carrier* that moves smoothly from vowel to vowel through the consonants
  (:func:`vowel_carrier`), and each consonant's gesture is laid on top of it
  (:func:`consonant_gestures`), so a consonant's jaw depends on the vowels on both sides;
* **speaking rate**: a vowel shorter than usual undershoots its target (Lindblom 1963, *JASA*
  35, 1773-1781: undershoot grows exponentially as the duration falls), and consonant gestures
  overlap more when the local segments are short (Gay 1981, *Phonetica* 38, 148-158); both read
  the durations of the labels (:func:`undershoot`, :func:`local_duration`);
* **phrase position**: the jaw opens less as a phrase goes on (declination of supralaryngeal
  articulation, Vayra & Fowler 1992, *Phonetica* 49, 48-60) and the phrase-final syllable,
  lengthened in the labels (Festival's duration model; Edwards, Beckman & Fletcher 1991,
  *JASA* 89, 369-382, found larger, slower jaw movements there), opens wider
  (:func:`phrase_gain`).

Everything here is a pure function of the segmentation; the label-independent variation
(style, AR(1) noise, accents, smile, blinks, head motion) is added by the caller.  Array
conventions: ``S`` segments, ``T`` frames, ``P`` = 7 articulatory parameters
(:data:`talkinghead.corpus.articulation.PARAMS`).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from talkinghead.corpus import articulation as art

_J, _A, _S, _R, _C, _U, _T = range(art.P)
_LIPS = [_S, _R]
_OPEN = [_J, _A]

#: Consonants that set the lips themselves (rounded: w, r and the post-alveolars).
_LIP_SPECIFIED_CONSONANTS = {"w", "r", "sh", "zh", "ch", "jh", "y"}
#: Weight of a consonant's own jaw / aperture target over the vowel carrier.
_OPEN_WEIGHT = {"bilabial": (0.6, 1.0), "labiodental": (0.5, 0.9), "velar": (0.3, 0.4), "hh": (0.0, 0.0),
                "other": (0.4, 0.6)}
#: Lindblom's undershoot time constant (s): a vowel of duration d reaches 1 - exp(-d / tau) of
#: its excursion from the rest position.
UNDERSHOOT_TAU = 0.05
#: Declination: the jaw/aperture gain falls by this much from phrase start to phrase end.
DECLINATION = 0.35
#: Extra opening of the last vowel of a phrase (final lengthening, Edwards et al. 1991).
FINAL_GAIN = 0.2
#: Fraction of the next segment over which a lip transition ramps in (from its start).
LIP_RAMP = 0.6
#: Consonant gestures reach this many local mean durations beyond their own half duration.
OVERLAP = 0.5
_REST = np.array(art._TARGETS["pau"], dtype=np.float64)
_SCHWA = np.array(art._TARGETS["ax"], dtype=np.float64)


def _kind(phone: str) -> str:
    if phone in ("p", "b", "m"):
        return "bilabial"
    if phone in ("f", "v"):
        return "labiodental"
    if phone in ("k", "g", "ng"):
        return "velar"
    if phone == "hh":
        return "hh"
    return "other"


def is_pause(phone: str) -> bool:
    return phone in ("pau", "sil")


def local_duration(durations: np.ndarray, pauses: np.ndarray, reach: int = 2) -> np.ndarray:
    """Local mean segment duration ``(S,)`` in seconds: the mean over the speech segments
    within ``±reach`` of each segment (itself included; pauses left out).  The local
    speaking rate is its inverse."""
    S = len(durations)
    out = np.empty(S)
    for i in range(S):
        lo, hi = max(0, i - reach), min(S, i + reach + 1)
        d = durations[lo:hi][~pauses[lo:hi]]
        out[i] = d.mean() if len(d) else durations[i]
    return out


def undershoot(durations: np.ndarray, tau: float = UNDERSHOOT_TAU) -> np.ndarray:
    """Lindblom (1963): the fraction ``1 - exp(-d / tau)`` ``(S,)`` of its excursion from rest
    that a vowel of duration ``d`` reaches."""
    return 1.0 - np.exp(-np.asarray(durations, dtype=np.float64) / tau)


def phrase_gain(phones: Sequence[str], centres: np.ndarray, declination: float = DECLINATION,
                final_gain: float = FINAL_GAIN) -> np.ndarray:
    """Jaw/aperture gain ``(S,)`` from the position in the phrase (runs between pauses).

    ``1 + declination (0.5 - u)`` with ``u`` in [0, 1] the segment centre's relative position
    between the phrase's first and last segment centres (Vayra & Fowler 1992), times
    ``1 + final_gain`` for the last vowel of each phrase (Edwards et al. 1991).  Pauses get 1.
    """
    phrase = art.phrases(phones)
    gain = np.ones(len(phones))
    for k in range(phrase.max() + 1 if len(phones) else 0):
        idx = np.nonzero(phrase == k)[0]
        c = centres[idx]
        span = c[-1] - c[0]
        u = (c - c[0]) / span if span > 0 else np.zeros(len(idx))
        gain[idx] = 1.0 + declination * (0.5 - u)
        vowels = [i for i in idx if phones[i] in art._VOWELS]
        if vowels:
            gain[vowels[-1]] *= 1.0 + final_gain
    return gain


def lip_specification(phones: Sequence[str], targets: np.ndarray) -> np.ndarray:
    """Lip setting (spread, protrusion) ``(S, 2)`` of each segment by Henke's look-ahead rule.

    Vowels, pauses (neutral) and the lip consonants (:data:`_LIP_SPECIFIED_CONSONANTS`) are
    specified; every other consonant takes the setting of the *next* specified segment, however
    many consonants away it is.  Unspecified segments with no specified one after them keep the
    last specified setting before them (schwa's when there is none).
    """
    S = len(phones)
    spec = np.array([p in art._VOWELS or is_pause(p) or p in _LIP_SPECIFIED_CONSONANTS for p in phones])
    out = np.empty((S, 2))
    nxt = None
    for i in range(S - 1, -1, -1):
        if spec[i]:
            nxt = targets[i, _LIPS]
        out[i] = nxt if nxt is not None else np.nan
    prev = _SCHWA[_LIPS]
    for i in range(S):
        if spec[i]:
            prev = targets[i, _LIPS]
        elif np.isnan(out[i, 0]):
            out[i] = prev
    return out


def lip_trajectory(starts: np.ndarray, ends: np.ndarray, lips: np.ndarray, times: np.ndarray,
                   ramp: float = LIP_RAMP) -> np.ndarray:
    """Frame lip settings ``(T, 2)``: each segment holds its setting ``lips (S, 2)``; at each
    boundary the setting moves to the next one over the first ``ramp`` of the next segment
    (smoothstep), so a change never starts before the segment that carries it."""
    seg = np.clip(np.searchsorted(ends, times, side="right"), 0, len(starts) - 1)
    out = lips[seg].copy()
    prev = lips[np.maximum(seg - 1, 0)]
    dur = np.maximum(ends[seg] - starts[seg], 1e-6)
    u = np.where(seg > 0, (times - starts[seg]) / (ramp * dur), 1.0)
    w = art._smoothstep(u)[:, None]
    return prev + w * (out - prev)


def vowel_carrier(phones: Sequence[str], starts: np.ndarray, ends: np.ndarray, open_targets: np.ndarray,
                  times: np.ndarray) -> np.ndarray:
    """Öhman's vowel carrier ``(T, 2)`` of jaw and aperture: anchored at every vowel's centre
    (its target ``open_targets (S, 2)``) and at the inside of every pause (rest, 80 ms in from
    each end), smoothstep-interpolated between consecutive anchors and held beyond the first and
    the last.  A window without a vowel or pause carries schwa's opening."""
    at, val = [], []
    for i, p in enumerate(phones):
        if p in art._VOWELS:
            at.append(0.5 * (starts[i] + ends[i]))
            val.append(open_targets[i])
        elif is_pause(p):
            d = min(0.08, 0.5 * (ends[i] - starts[i]))
            at += [starts[i] + d, ends[i] - d]
            val += [open_targets[i], open_targets[i]]
    if not at:
        return np.tile(_SCHWA[_OPEN], (len(times), 1))
    at, val = np.asarray(at), np.asarray(val)
    order = np.argsort(at, kind="stable")
    at, val = at[order], val[order]
    k = np.clip(np.searchsorted(at, times, side="right"), 1, max(len(at) - 1, 1))
    if len(at) == 1:
        return np.tile(val[0], (len(times), 1))
    a0, a1 = at[k - 1], at[k]
    w = art._smoothstep((times - a0) / np.maximum(a1 - a0, 1e-9))[:, None]
    return val[k - 1] + w * (val[k] - val[k - 1])


def consonant_gestures(phones: Sequence[str], centres: np.ndarray, durations: np.ndarray, local: np.ndarray,
                       targets: np.ndarray, carrier: np.ndarray, times: np.ndarray, rate: float = 1.0
                       ) -> np.ndarray:
    """Jaw, aperture, closure, tuck and tongue ``(T, 5)`` with every consonant's gesture on the carrier.

    Consonant ``s`` acts through a raised-cosine bump ``g_s(t)`` (1 at its centre) of half-width
    ``0.5 d_s + OVERLAP d̄_s`` (``d̄`` = :func:`local_duration`; divided by ``rate``): jaw and
    aperture move from the carrier towards its target by ``g_s`` times its weight
    (:data:`_OPEN_WEIGHT`), closure / tuck / tongue are ``max_s g_s T_s``.
    """
    T = len(times)
    opening = carrier.copy()
    oral = np.zeros((T, 3))
    for s, p in enumerate(phones):
        if p in art._VOWELS or is_pause(p):
            continue
        half = (0.5 * durations[s] + OVERLAP * local[s]) / rate
        u = np.clip((times - centres[s]) / max(half, 1e-6), -1.0, 1.0)
        g = (0.5 * (1.0 + np.cos(np.pi * u)))[:, None]
        w = np.array(_OPEN_WEIGHT[_kind(p)])
        opening += g * w * (targets[s, _OPEN] - opening)
        oral = np.maximum(oral, g * targets[s, [_C, _U, _T]])
    return np.concatenate([opening, oral], axis=1)


def lookahead_trajectory(starts: np.ndarray, ends: np.ndarray, phones: Sequence[str], times: np.ndarray,
                         rate: float = 1.0, phrase_position: bool = True, segment_gain: np.ndarray | None = None,
                         path=None) -> np.ndarray:
    """Raw articulatory trajectory ``(T, P)`` of a segmentation (before the closure / tuck /
    tongue thresholds of :func:`talkinghead.corpus.articulation.finish_params`).

    ``starts, ends (S,)`` seconds, ``phones`` S symbols, ``times (T,)`` frame centres.
    ``rate`` (> 1 crisper) narrows the consonant gestures; ``phrase_position`` False leaves out
    :func:`phrase_gain` (a window of a few phones does not know where the phrase is).
    ``segment_gain (S,)`` (pitch accents, label-independent) scales the vowels' openings.
    """
    ph = [art.normalise_phone(p) for p in phones]
    starts = np.asarray(starts, dtype=np.float64)
    ends = np.asarray(ends, dtype=np.float64)
    targets, *_ = art.phone_targets(phones, path)
    durations = ends - starts
    centres = 0.5 * (starts + ends)
    pauses = np.array([is_pause(p) for p in ph])
    vowel = np.array([p in art._VOWELS for p in ph])
    local = local_duration(durations, pauses)
    open_t = targets[:, _OPEN].copy()
    reach = undershoot(durations)
    open_t[vowel] = _REST[_OPEN] + reach[vowel, None] * (open_t[vowel] - _REST[_OPEN])
    if phrase_position:
        open_t[vowel] *= phrase_gain(ph, centres)[vowel, None]
    if segment_gain is not None:
        open_t[vowel] *= np.asarray(segment_gain, dtype=np.float64)[vowel, None]
    carrier = vowel_carrier(ph, starts, ends, open_t, times)
    rest = consonant_gestures(ph, centres, durations, local, targets, carrier, times, rate)
    lips = lip_trajectory(starts, ends, lip_specification(ph, targets), times)
    out = np.empty((len(times), art.P))
    out[:, _OPEN] = rest[:, :2]
    out[:, _LIPS] = lips
    out[:, [_C, _U, _T]] = rest[:, 2:]
    return out
