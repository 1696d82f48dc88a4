"""The sound of a clip as the aligner wants it: 16 kHz, mono, 16-bit integer samples.

Any file ffmpeg reads (a video's first audio track, WAV, MP3 ...; any rate, any channel count) is
decoded and resampled by ffmpeg (the binary of imageio-ffmpeg, :func:`talkinghead.video.read_audio`);
channels are averaged to mono here.  A file without an audio track is an :class:`AlignmentError`
naming it, in one line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from talkinghead.errors import AlignmentError, VideoError

#: The pocketsphinx en-us acoustic model's sample rate (Hz).
SAMPLE_RATE = 16000


def to_int16_mono(wave: np.ndarray) -> np.ndarray:
    """Float samples in [-1, 1] ``(N,)`` or ``(N, C)`` -> mono int16 ``(N,)`` (channel mean, clipped)."""
    w = np.asarray(wave, dtype=np.float64)
    if w.ndim == 2:
        w = w.mean(axis=1)
    return np.round(np.clip(w, -1.0, 1.0) * 32767.0).astype(np.int16)


def speech_samples(path) -> np.ndarray:
    """The audio of ``path`` (a video or an audio file) as 16 kHz mono int16 samples ``(N,)``.

    Raises :class:`AlignmentError` naming the file when it has no audio (or the audio is empty)."""
    from talkinghead.video import read_audio

    path = Path(path)
    try:
        wave, sr = read_audio(path, sr=SAMPLE_RATE)
    except VideoError:
        raise AlignmentError("no audio track to align (give the audio with --audio DIR)", path) from None
    if sr != SAMPLE_RATE:
        raise AlignmentError(f"audio was decoded at {sr} Hz, not {SAMPLE_RATE}", path)
    pcm = to_int16_mono(wave)
    if len(pcm) < SAMPLE_RATE // 10:
        raise AlignmentError(f"the audio track is empty or shorter than 0.1 s ({len(pcm)} samples)", path)
    return pcm
