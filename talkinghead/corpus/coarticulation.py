"""The articulation model of the synthetic speaker, chosen by name (``corpus synth --coarticulation``).

Two models turn a phone segmentation into articulatory trajectories ``(T, P)``
(:data:`talkinghead.corpus.articulation.PARAMS`):

* ``cohen-massaro`` — the dominance-function blending of
  :func:`talkinghead.corpus.articulation.coarticulate` (Cohen & Massaro 1993): its reach decays in
  seconds, about two phones;
* ``lookahead`` — the long-range model of :mod:`talkinghead.corpus.lookahead` (Henke's look-ahead
  rounding, Öhman's vowel carrier, rate and phrase position).

:func:`articulate` adds the label-independent style and noise; :func:`oracle_params` is what the
labels alone determine — the whole utterance, or seen through ``±context`` phones
(:func:`windowed_trajectory`) — stored with every synthetic utterance as its oracles.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from talkinghead.corpus.articulation import (P, SpeakingStyle, apply_style, coarticulate, declination_gain,
                                             finish_params, frame_times, phone_targets)
from talkinghead.corpus.lookahead import lookahead_trajectory

_J, _A = 0, 1


#: The articulation models (``corpus synth --coarticulation``): Cohen & Massaro's dominance
#: blending (:func:`~talkinghead.corpus.articulation.coarticulate`, the default, reach about two phones) and the long-range
#: model of :mod:`talkinghead.corpus.lookahead`.
COARTICULATION = ("cohen-massaro", "lookahead")


def check_coarticulation(model: str) -> str:
    """``model`` if it names an articulation model (:data:`COARTICULATION`), else ValueError."""
    if model not in COARTICULATION:
        raise ValueError(f"unknown coarticulation model {model!r}; known: {', '.join(COARTICULATION)}")
    return model


def raw_trajectory(starts: np.ndarray, ends: np.ndarray, phones: Sequence[str], times: np.ndarray,
                   model: str = "cohen-massaro", rate: float = 1.0, segment_gain: np.ndarray | None = None,
                   phrase_position: bool = True, path=None) -> np.ndarray:
    """The label-driven trajectory ``(T, P)`` at ``times (T,)`` before :func:`~talkinghead.corpus.articulation.finish_params`.

    ``cohen-massaro``: :func:`~talkinghead.corpus.articulation.coarticulate` with every ``θ`` times ``rate`` and the jaw /
    aperture targets times ``segment_gain (S,)``; ``lookahead``:
    :func:`talkinghead.corpus.lookahead.lookahead_trajectory` (``phrase_position`` there).
    """
    starts = np.asarray(starts, dtype=np.float64)
    ends = np.asarray(ends, dtype=np.float64)
    if check_coarticulation(model) == "lookahead":
        return lookahead_trajectory(starts, ends, phones, times, rate=rate, phrase_position=phrase_position,
                                    segment_gain=segment_gain, path=path)
    targets, alpha, tb, ta = phone_targets(phones, path)
    if segment_gain is not None:
        targets[:, [_J, _A]] *= np.asarray(segment_gain, dtype=np.float64)[:, None]
    return coarticulate(times, 0.5 * (starts + ends), targets, alpha, tb * rate, ta * rate)


def articulate(starts: np.ndarray, ends: np.ndarray, phones: Sequence[str], n_frames: int, fps: float,
               style: SpeakingStyle | None = None, rng: np.random.Generator | None = None,
               path=None, segment_gain: np.ndarray | None = None, model: str = "cohen-massaro") -> np.ndarray:
    """Articulatory trajectories ``(T, P)`` of a phone segmentation.

    ``starts, ends (S,)`` seconds, ``phones`` S symbols.  Builds the label-driven trajectory at
    the frame centres with the articulation ``model`` (:func:`raw_trajectory`: Cohen–Massaro
    :func:`~talkinghead.corpus.articulation.coarticulate` or the long-range :mod:`~talkinghead.corpus.lookahead` model), applies
    the ``style`` (gain on jaw/aperture, spread bias, coarticulation ``rate``) and AR(1) noise
    from ``rng`` (none when ``rng`` is None), then :func:`~talkinghead.corpus.articulation.finish_params`.  Columns follow
    :data:`~talkinghead.corpus.articulation.PARAMS`.

    ``segment_gain (S,)`` (prosody, :func:`~talkinghead.corpus.articulation.prosodic_gain`) scales the jaw and aperture
    *targets* of each segment before the blending, so an emphasised syllable's wider
    opening is coarticulated into its neighbours in both directions like any target.
    """
    style = style or SpeakingStyle(noise=0.0)
    traj = raw_trajectory(starts, ends, phones, frame_times(n_frames, fps), model, style.rate, segment_gain,
                          path=path)
    return finish_params(apply_style(traj, style, rng))


def windowed_trajectory(starts: np.ndarray, ends: np.ndarray, phones: Sequence[str], times: np.ndarray,
                        model: str = "cohen-massaro", context: int = 1, path=None) -> np.ndarray:
    """The label-driven trajectory ``(T, P)`` seen through a window of ``±context`` phones.

    Frame ``t`` belongs to the segment ``i`` its centre falls in (the last one after the end);
    its value is :func:`raw_trajectory` of the segments ``i - context … i + context`` alone,
    without phrase position (:func:`~talkinghead.corpus.articulation.declination_gain` / the look-ahead model's phrase gain): what a
    model that sees only ``±context`` phones of the labels, with their durations, can know.
    """
    starts = np.asarray(starts, dtype=np.float64)
    ends = np.asarray(ends, dtype=np.float64)
    S = len(phones)
    seg = np.clip(np.searchsorted(ends, times, side="right"), 0, S - 1)
    out = np.empty((len(times), P))
    for i in np.unique(seg):
        lo, hi = max(0, i - context), min(S, i + context + 1)
        at = seg == i
        out[at] = raw_trajectory(starts[lo:hi], ends[lo:hi], list(phones[lo:hi]), times[at], model,
                                 phrase_position=False, path=path)
    return out


def oracle_params(starts: np.ndarray, ends: np.ndarray, phones: Sequence[str], n_frames: int, fps: float,
                  model: str = "cohen-massaro", prosody: bool = False, context: int | None = None,
                  path=None) -> np.ndarray:
    """The trajectory ``(T, P)`` the generator draws from the labels alone (the *oracle*).

    Neutral style, no noise, no accents: with ``context`` None the whole utterance (phrase
    position included when the speaker has ``prosody`` — for Cohen–Massaro the declination of
    :func:`~talkinghead.corpus.articulation.declination_gain`; the look-ahead model always has it), else the ``±context``-phone
    window of :func:`windowed_trajectory`.  A corpus made with the label-independent variation
    switched off stores exactly the full oracle as its truth.
    """
    times = frame_times(n_frames, fps)
    if context is None:
        gain = declination_gain(phones) if prosody and model == "cohen-massaro" else None
        traj = raw_trajectory(starts, ends, phones, times, model, 1.0, gain, path=path)
    else:
        traj = windowed_trajectory(starts, ends, phones, times, model, int(context), path=path)
    return finish_params(traj)
