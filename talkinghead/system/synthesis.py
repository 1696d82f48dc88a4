"""Synthesis (Section 2): L -> V̂ -> a photo-real video, from text, an alignment or a corpus utterance.

==================================  ==============================================================
:func:`predict`                     V̂ of label matrices, through a network or an HMM system
:func:`text_to_alignment`           text -> Festival TTS (speech + phone timings) or mean durations
:func:`synthesize`                  text or an alignment -> L -> V̂ -> rendered video with the audio
:func:`synthesize_from_audio`       a recording alone -> acoustic features -> V̂ -> video (speech-driven)
:func:`render_comparison`           several systems' V̂ of one corpus utterance, side by side
:func:`background_from_utterance`   a render background from a corpus utterance
:func:`as_background`               a background as given, from an utterance, or from a file
==================================  ==============================================================
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from talkinghead.errors import AAMError
from talkinghead.system.features import labels_to_log
from talkinghead.system.rundir import check_model_aam, label_settings_from_meta, load_aam, load_model

log = logging.getLogger(__name__)

__all__ = ["SynthesisResult", "as_background", "background_from_utterance", "predict", "preset_kw",
           "render_comparison", "synthesize", "synthesize_from_audio", "text_to_alignment"]


def predict(model, Ls) -> list[np.ndarray]:
    """V̂: list of label matrices ``(T_k, 3K+3)`` -> list of appearance trajectories ``(T_k, n_a)``
    float64, through the model's normaliser and network (Section 4, Eqs. 10–15 forward pass), or
    for an HMM system by MLPG from its state sequence (:meth:`talkinghead.hmm.PhoneHMMs.predict`)."""
    return [np.asarray(v, dtype=np.float64) for v in load_model(model).predict(list(Ls))]


def text_to_alignment(text: str, tts: str = "auto"):
    """Text -> ``(alignment, audio or None)``: Festival (slt voice: speech + phone timings) when
    ``tts`` is ``"festival"``, or ``"auto"`` and Festival is installed; otherwise mean phone
    durations (:func:`talkinghead.labels.durations.text_alignment`, no audio, ARCTIC words only)."""
    from talkinghead.labels import durations, festival, festival_available
    from talkinghead.labels.tts import speakable_text

    if tts not in ("auto", "festival", "durations"):
        raise ValueError(f"tts must be 'auto', 'festival' or 'durations', got {tts!r}")
    text = speakable_text(text)  # typographic punctuation -> ASCII; other letters transliterated, with a warning
    if tts == "festival" or (tts == "auto" and festival_available()):
        wave, sr, alignment = festival(text)
        return alignment, (wave, sr)
    if tts == "auto":
        log.warning("Festival is not installed: phone timings from mean durations, and no audio")
    return durations.text_alignment(text), None


def background_from_utterance(utterance, fps: float = 25.0, scheme: str = "ibug68", max_frames: int | None = None):
    """A :class:`talkinghead.render.Background` from a corpus utterance's video and landmarks."""
    from talkinghead.render import Background
    from talkinghead.video import read_frames

    frames = read_frames(utterance.video, max_frames=max_frames)
    lm = utterance.load_landmarks()[: len(frames)]
    pose = utterance.load_pose3d()  # the 3D head pose of each frame, when ingested with --pose 3d
    if pose is not None:
        pose = {k: np.asarray(v)[: len(frames)] for k, v in pose.items()}
    return Background(frames, lm, fps=fps, scheme=scheme, source=str(utterance.video), pose3d=pose)


def as_background(background, aam, fps: float = 25.0):
    """A :class:`talkinghead.render.Background` as is, from a corpus
    :class:`~talkinghead.corpus.format.Utterance` (:func:`background_from_utterance`), or loaded
    from a video / image path with its landmarks beside it, in the AAM's landmark scheme."""
    from talkinghead.corpus.format import Utterance
    from talkinghead.render import Background

    if isinstance(background, Background):
        return background
    if isinstance(background, Utterance):
        return background_from_utterance(background, fps, aam.scheme_.name)
    return Background.load(background, scheme=aam.scheme_.name)


@dataclass
class SynthesisResult:
    """What :func:`synthesize` wrote: the video, its frame count, V̂ ``(T, n_a)``, the alignment."""

    path: Path
    n_frames: int
    V: np.ndarray
    alignment: object
    audio: bool


def synthesize(model, aam, source, background, out, audio=None, fps: float | None = None, labels=None,
               tts: str = "auto", truth=None, captions: Sequence[str] | None = None, blend: str = "feather",
               crf: int = 18, preset: str | None = None, progress: bool = False, time_scale: float = 1.0,
               word_alignments: bool = False, max_seconds: float | None = None) -> SynthesisResult:
    """Photo-real synthesis (Section 2): ``source`` -> alignment -> L -> V̂ -> frames -> ``out``.

    ``source`` is text (a ``str``, always spoken, never taken for a file name: Festival, whose
    audio is muxed in; see :func:`text_to_alignment`), an :class:`~talkinghead.labels.Alignment`,
    or a :class:`~pathlib.Path` of an alignment file (natural speech: give its recording as
    ``audio``; ``time_scale`` converts the file's time unit to 100 ns, ``word_alignments``
    spreads a word-level file's phones over its words, :func:`talkinghead.labels.words.spread_words`).
    An alignment too fast to be speech, or much shorter or longer than ``audio``, is an
    :class:`~talkinghead.errors.AlignmentError` (never a video of a frame or two); one longer than
    ``max_seconds`` (default one hour) a :class:`~talkinghead.errors.DurationError`
    (:func:`talkinghead.labels.encode.check_duration`), before any per-frame array exists.
    ``background`` is a :class:`~talkinghead.render.Background`, a corpus
    :class:`~talkinghead.corpus.format.Utterance`, or a video/image path with landmarks beside
    it (one outside the model's training corpus is logged as a warning: another speaker?).  ``truth`` (frames or a video path) adds a left panel for side-by-side viewing.
    ``model`` / ``aam``: objects or files; the AAM must be the model's own.  ``out`` is a
    ``.mp4`` / ``.mkv`` / ``.mov`` (audio muxed), a ``.gif`` or a directory of PNG frames
    (:func:`talkinghead.video.output_kind`); ``crf`` / ``preset`` (None: the default
    :data:`talkinghead.video.DEFAULT_PRESET`) set the x264 encoder of video files.
    A model trained on ``audio`` or ``both`` (``train --input``) also reads the acoustic features
    of the audio (the TTS audio for text, else ``audio``, which it then needs).
    """
    from talkinghead.audio.inputs import combine, input_settings
    from talkinghead.corpus.features import LabelSettings
    from talkinghead.labels import Alignment, encode, frame_count, read_alignment
    from talkinghead.labels.encode import MAX_SECONDS, check_duration
    from talkinghead.labels.alignment import scale_alignment
    from talkinghead.labels.words import spread_words
    from talkinghead.render import Compositor, Renderer, side_by_side
    from talkinghead.render.background import warn_if_other_speaker
    from talkinghead.video import iter_frames, output_kind, write_output

    output_kind(out)  # a bad output name fails before any work
    model, aam = load_model(model), load_aam(aam)
    check_model_aam(model, aam)
    pipe = (model.meta or {}).get("pipeline") or {}
    fps = float(fps or pipe.get("fps") or 25.0)
    labels = labels or label_settings_from_meta(model.meta)
    if not isinstance(labels, LabelSettings):
        raise TypeError("labels must be a talkinghead.corpus.features.LabelSettings")
    if isinstance(source, Alignment):
        alignment = source
    elif isinstance(source, os.PathLike):
        alignment = read_alignment(source)
        if time_scale != 1:
            alignment = scale_alignment(alignment, time_scale)
        if word_alignments:
            alignment = spread_words(alignment, labels.phone_set)
    else:
        alignment, tts_audio = text_to_alignment(str(source), tts)
        audio = audio if audio is not None else tts_audio
    check_duration(alignment, 0, fps, MAX_SECONDS if max_seconds is None else max_seconds)
    _check_alignment_length(alignment, audio)
    n = frame_count(alignment, fps)
    with labels_to_log():
        L = encode(alignment, n, fps, **labels.encode_kwargs())
    kind, audio_st = input_settings(model.meta)
    if kind != "labels":
        from talkinghead.audio.features import audio_features
        from talkinghead.errors import TrainingError
        from talkinghead.video import read_audio

        if audio is None:
            raise TrainingError(f"this model reads {kind}: give the audio (or text spoken by Festival)")
        wave, sr = read_audio(audio) if isinstance(audio, (str, os.PathLike)) else audio
        L = combine(kind, L, audio_features(wave, sr, fps, n_frames=n, settings=audio_st).astype(np.float32))
    V = predict(model, [L])[0]
    bg = as_background(background, aam, fps)
    warn_if_other_speaker(bg, pipe.get("corpus"), f"the model {pipe.get('name') or 'network'}")
    frames = Renderer(aam, bg, Compositor(blend)).render(V, progress=progress)
    if truth is not None:
        tstream = iter_frames(truth) if isinstance(truth, (str, Path)) else truth
        frames = side_by_side([tstream, frames], list(captions or ("recorded", "synthesised")))
    written = write_output(out, frames, fps=fps, audio=audio, crf=crf, **preset_kw(preset))
    return SynthesisResult(Path(out), written, V, alignment, audio is not None)


def synthesize_from_audio(model, aam, audio, background, out, fps: float | None = None, blend: str = "feather",
                          crf: int = 18, preset: str | None = None, progress: bool = False) -> SynthesisResult:
    """Speech-driven synthesis (Fan et al., MTAP 2016): ``audio`` (a WAV / any file with an audio
    track, or ``(wave, sr)``) -> acoustic features -> V̂ -> ``out``, with no text and no aligner.

    ``model`` must read audio alone (``train --input audio``); the features are those its
    metadata records (:func:`talkinghead.audio.inputs.recording_features`).  The frame count is
    round(duration · fps); the recording is muxed into ``out``.  ``background`` as in
    :func:`synthesize`.  The result's ``alignment`` is None."""
    from talkinghead.audio.inputs import recording_features
    from talkinghead.render import Compositor, Renderer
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
    return SynthesisResult(Path(out), n, V, None, True)


def _check_alignment_length(alignment, audio) -> None:
    """An alignment must time speech (:func:`talkinghead.labels.alignment.check_time_unit`) and,
    with ``audio`` (a path or ``(wave, sr)``), last as long as it to within 0.5 s or 10 %."""
    from talkinghead.errors import AlignmentError
    from talkinghead.labels.alignment import check_time_unit

    check_time_unit(alignment)
    if audio is None:
        return
    if isinstance(audio, (str, os.PathLike)):
        from talkinghead.video import read_audio

        audio = read_audio(audio)
    seconds = len(audio[0]) / float(audio[1])
    if abs(alignment.duration_seconds - seconds) > max(0.5, 0.1 * seconds):
        raise AlignmentError(f"the alignment lasts {alignment.duration_seconds:.2f} s but the audio "
                             f"{seconds:.2f} s: wrong time unit (--time-scale) or not this recording's alignment",
                             alignment.path)


def render_comparison(aam, utterance, systems: Mapping[str, np.ndarray], out, fps: float = 25.0,
                      audio=True, blend: str = "feather", crf: int = 18, preset: str | None = None,
                      progress: bool = False, recorded: bool = True, captions: bool = True) -> int:
    """Side-by-side video of a corpus utterance: the recording, then each system's V ``(T, n_a)``
    rendered into the recording itself (same head pose, upper face and timing), with captions
    and the utterance's audio (``audio=True``; or a path / ``(wave, sr)`` / None).  Returns frames written.
    ``recorded=False`` leaves out the recording's panel and ``captions=False`` the caption bars
    (one system, neither: the blind video of an A/B trial, :mod:`talkinghead.experiments.abtest`)."""
    from talkinghead.render import Compositor, Renderer, side_by_side
    from talkinghead.video import write_video

    bg = background_from_utterance(utterance, fps, aam.scheme_.name)
    streams, names = ([iter(bg.frames)], ["recorded"]) if recorded else ([], [])
    for name, V in systems.items():
        if len(V) != utterance.n_frames:
            raise AAMError(f"{name}: {len(V)} frames of parameters for utterance {utterance.id} of "
                           f"{utterance.n_frames} frames")
        streams.append(Renderer(aam, bg, Compositor(blend), selection="segment").render(V, progress=progress))
        names.append(name)
    if audio is True:
        audio = utterance.audio if utterance.audio is not None and Path(utterance.audio).exists() else None
    frames = side_by_side(streams, names) if captions else side_by_side(streams, None, bar=0)
    return write_video(out, frames, fps=fps, audio=audio or None, crf=crf, **preset_kw(preset))


def preset_kw(preset: str | None) -> dict:
    """The x264 keyword of :func:`talkinghead.video.write_output`: ``{"preset": preset}``, or nothing
    for None (the writer's own default)."""
    return {} if preset is None else {"preset": preset}

