"""The network's input for speech-driven synthesis: labels L (Section 3.1 of the 2015 paper),
acoustic features A (MFCC or log-mel with deltas, one row per video frame,
:func:`talkinghead.audio.features.audio_features`), or both side by side ``[L | A]``.

A model trained on audio records its input kind and the feature settings in its metadata
(:func:`input_meta`: ``meta["pipeline"]["input"]``, ``["audio_features"]``), so synthesis and
evaluation compute the very same features.  Models without the entry read labels (every model
written before).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from talkinghead.audio.features import AudioFeatureSettings, audio_features
from talkinghead.errors import CorpusError, TrainingError

__all__ = ["INPUT_KINDS", "check_input_kind", "utterance_audio_features", "audio_inputs", "combine",
           "recording_features", "input_meta", "input_settings"]

#: What the network reads: text labels, acoustic features of the audio, or both concatenated.
INPUT_KINDS = ("labels", "audio", "both")


def check_input_kind(kind: str) -> str:
    if kind not in INPUT_KINDS:
        raise TrainingError(f"input must be one of {', '.join(INPUT_KINDS)}, got {kind!r}")
    return kind


def utterance_audio_features(u, fps: float, settings: AudioFeatureSettings | None = None) -> np.ndarray:
    """``(u.n_frames, d)`` acoustic features of a corpus utterance's recording, one row per video
    frame (the frame count comes from the video).  A missing recording is a CorpusError."""
    from talkinghead.video import read_audio

    if u.audio is None:
        raise CorpusError(f"utterance {u.id} has no audio: speech-driven input needs the corpus audio "
                          "(talkinghead corpus synth --festival, or ingest with recordings)")
    wave, sr = read_audio(u.audio)
    return audio_features(wave, sr, fps, n_frames=u.n_frames, settings=settings).astype(np.float32)


def audio_inputs(utterances, fps: float, settings: AudioFeatureSettings | None = None) -> list[np.ndarray]:
    """:func:`utterance_audio_features` of each utterance, in order."""
    return [utterance_audio_features(u, fps, settings) for u in utterances]


def combine(kind: str, L=None, A=None) -> np.ndarray:
    """The network input of one utterance: ``L (T, 3K+3)``, ``A (T, d)`` or ``[L | A] (T, 3K+3+d)``."""
    check_input_kind(kind)
    if kind == "labels":
        return L
    if kind == "audio":
        return A
    if len(L) != len(A):
        raise TrainingError(f"labels have {len(L)} frames but the audio features {len(A)}")
    return np.concatenate([np.asarray(L, np.float32), np.asarray(A, np.float32)], axis=1)


def recording_features(wave, sr: float, fps: float, meta: Mapping | None, n_frames: int | None = None) -> np.ndarray:
    """The acoustic input a model trained on audio expects, from a recording ``(wave, sr)``:
    ``(T, d)`` with T = ``n_frames`` or round(duration · fps)."""
    kind, st = input_settings(meta)
    if kind != "audio":
        raise TrainingError(f"this model reads {kind}, not audio alone: give it text or an alignment"
                            + (" and the audio" if kind == "both" else ""))
    return audio_features(wave, sr, fps, n_frames=n_frames, settings=st).astype(np.float32)


def input_meta(kind: str, settings: AudioFeatureSettings | None = None) -> dict:
    """The metadata entries that record a model's input (under ``meta["pipeline"]``)."""
    out = {"input": check_input_kind(kind)}
    if kind != "labels":
        out["audio_features"] = (settings or AudioFeatureSettings()).to_dict()
    return out


def input_settings(meta: Mapping | None) -> tuple[str, AudioFeatureSettings | None]:
    """``(input kind, audio feature settings or None)`` of a model from its metadata."""
    pipe = ((meta or {}).get("pipeline") or {}) if isinstance(meta, Mapping) else {}
    kind = check_input_kind(pipe.get("input", "labels"))
    return kind, (AudioFeatureSettings.from_dict(pipe.get("audio_features")) if kind != "labels" else None)
