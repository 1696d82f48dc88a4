"""Speech-driven synthesis: a recording -> acoustic features -> V̂ -> a talking-head video with
that recording as its sound track.  No text and no aligner (Fan et al., MTAP 2016)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from talkinghead.speech.inputs import recording_features

__all__ = ["SpeechSynthesisResult", "synthesize_from_audio"]


@dataclass
class SpeechSynthesisResult:
    """What :func:`synthesize_from_audio` wrote: the video, its frame count, V̂ ``(T, n_a)``."""

    path: Path
    n_frames: int
    V: np.ndarray


def synthesize_from_audio(model, aam, audio, background, out, fps: float | None = None, blend: str = "feather",
                          crf: int = 18, preset: str | None = None, progress: bool = False) -> SpeechSynthesisResult:
    """``audio`` (a WAV / any file with an audio track, or ``(wave, sr)``) -> ``out``.

    ``model`` must read audio (``train --input audio``); the features are those its metadata
    records.  The frame count is round(duration · fps); the recording is muxed into ``out``.
    ``background`` as in :func:`talkinghead.system.synthesize`."""
    from talkinghead.render import Compositor, Renderer
    from talkinghead.system.rundir import check_model_aam, load_aam, load_model
    from talkinghead.system.synthesis import as_background, predict, preset_kw
    from talkinghead.video import output_kind, read_audio, write_output

    output_kind(out)
    model, aam = load_model(model), load_aam(aam)
    check_model_aam(model, aam)
    pipe = (model.meta or {}).get("pipeline") or {}
    fps = float(fps or pipe.get("fps") or 25.0)
    wave, sr = read_audio(audio) if isinstance(audio, (str, os.PathLike)) else audio
    A = recording_features(wave, sr, fps, model.meta)
    V = predict(model, [A])[0]
    bg = as_background(background, aam, fps)
    frames = Renderer(aam, bg, Compositor(blend)).render(V, progress=progress)
    n = write_output(out, frames, fps=fps, audio=(wave, sr), crf=crf, **preset_kw(preset))
    return SpeechSynthesisResult(Path(out), n, V)
