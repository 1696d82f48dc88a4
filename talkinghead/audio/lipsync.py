"""The lip-sync measure of :mod:`talkinghead.audio.sync` on the utterances of a corpus split:
for each system (the recorded video's AAM projection, each network, each baseline), the
audio-visual offset and confidence of every utterance against its recording's MFCCs, and their
medians.  Used by ``evaluate`` and ``report``."""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from talkinghead.audio.features import AudioFeatureSettings, audio_features
from talkinghead.audio.sync import measure_sync, mouth_opening_from_appearance

__all__ = ["RECORDED", "utterance_mfccs", "lip_sync_rows"]

#: The name of the recorded video's row (V of the recorded frames): the offset a perfect system has.
RECORDED = "recorded (AAM projection)"


def utterance_mfccs(utterances, fps: float, n_frames: Sequence[int] | None = None) -> list:
    """MFCC + Δ + ΔΔ ``(T, 39)`` of each utterance's recording (None where it has none)."""
    from talkinghead.video import read_audio

    out = []
    for k, u in enumerate(utterances):
        if getattr(u, "audio", None) is None:
            out.append(None)
            continue
        wave, sr = read_audio(u.audio)
        T = u.n_frames if n_frames is None else n_frames[k]
        out.append(audio_features(wave, sr, fps, n_frames=T, settings=AudioFeatureSettings()))
    return out


def lip_sync_rows(aam, systems: Mapping[str, Sequence[np.ndarray]], utterances, fps: float,
                  max_shift: int = 8, mfccs: Sequence | None = None) -> dict:
    """``{system: {"sync_offset_ms", "sync_confidence", "sync_per_utterance": {id: [ms, conf]},
    "sync_curve": [mean distance per lag], "sync_lags_ms": [...]}}`` for ``systems`` mapping a
    name to one ``V (T_k, n_a)`` per utterance.  The medians are over the utterances with audio;
    a system is left out when none has audio."""
    utterances = list(utterances)
    mfccs = utterance_mfccs(utterances, fps) if mfccs is None else list(mfccs)
    rows = {}
    for name, Vs in systems.items():
        per, curves = {}, []
        for u, V, A in zip(utterances, Vs, mfccs):
            if A is None or len(V) < max_shift + 10:
                continue
            r = measure_sync(mouth_opening_from_appearance(aam, V), A[:len(V)], fps, max_shift)
            per[u.id] = [r.offset_ms, r.confidence]
            curves.append(r.distances)
        if not per:
            continue
        vals = np.array(list(per.values()))
        rows[name] = {"sync_offset_ms": float(np.median(vals[:, 0])), "sync_confidence": float(np.median(vals[:, 1])),
                      "sync_per_utterance": per, "sync_curve": [float(v) for v in np.mean(curves, axis=0)],
                      "sync_lags_ms": [float(k * 1000.0 / fps) for k in range(-max_shift, max_shift + 1)]}
    return rows
