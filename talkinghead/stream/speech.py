"""Speech in, feature rows out, while the audio is still arriving: the acoustic input of a
speech-driven network (``train --input audio``, Fan et al., MTAP 2016) computed incrementally.

The rows equal those :func:`talkinghead.audio.features.audio_features` gives the whole recording
(tested to 1e-9), because each is computed only once everything it depends on has arrived:

* the static features (MFCC or log-mel) of video frame t read the samples of its analysis windows,
  which end (t + 1)/fps − Δ/(2·sub) + 12.5 ms (7.5 ms after the frame with the defaults), plus the
  half-length of the resampling filter when the audio is not at ``settings.sr``
  (:func:`final_after`);
* frame t's deltas and delta-deltas need the static rows up to t + Θ·order (4 frames, 160 ms, with
  Θ = 2 and order 2), so a row is final that long after its frame's audio.

Each step recomputes the statics on a window of the recording that starts one video frame before
the first frame it needs (the pre-emphasis and the resampler then see what they see in the
whole recording) and ends at the newest sample: the work per frame is bounded, whatever the length
of the stream.  Per-utterance normalisation (``normalise="utterance"``) needs the whole utterance
and cannot be streamed.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Iterable, Iterator

import numpy as np

from talkinghead.audio.features import (AudioFeatureSettings, audio_features, deltas, resample_ratio,
                                        resampled_length)
from talkinghead.errors import AudioError

__all__ = ["final_after", "speech_feature_rows", "paced_audio"]


def final_after(sr: int, fps: float, settings: AudioFeatureSettings) -> int:
    """Samples past the end of video frame t after which its static features are final: the end
    of its last analysis window plus the half-length of :func:`scipy.signal.resample_poly`'s
    filter (10 · max(up, down) taps at the upsampled rate), in samples at ``sr``, rounded up."""
    st = settings
    window_end = (st.window_ms / 2000.0 - 0.5 / (st.sub_frames * fps)) * sr
    up, down = resample_ratio(sr, st.sr)
    filt = 0 if up == down == 1 else 10 * max(up, down) / up
    return max(0, int(math.ceil(window_end + filt))) + 1


def speech_feature_rows(blocks: Iterable, sr: int, fps: float = 25.0, settings: AudioFeatureSettings | None = None,
                        arrivals: list | None = None) -> Iterator[np.ndarray]:
    """Consume blocks of audio samples ``(k,)`` as they arrive and yield the feature rows
    ``(settings.dim,)`` of video frames 0, 1, ... as soon as each is final (module text).

    ``arrivals``: a list to which ``time.perf_counter()`` is appended when the audio of each video
    frame is complete (frame t's entry is the "input time" of its latency).  The frame count is that
    of :func:`audio_features` for the whole recording: round(duration at ``settings.sr`` · fps).
    Raises :class:`AudioError` for settings that cannot stream or a rate whose frames do not start on
    whole samples."""
    st = settings or AudioFeatureSettings()
    if st.normalise != "none":
        raise AudioError(f"audio features normalised per utterance ({st.normalise!r}) need the whole recording: "
                         "a model trained with --audio-norm utterance cannot be streamed (train one without it)")
    sr = int(sr)
    spf = sr / fps
    if sr <= 0 or abs(spf - round(spf)) > 1e-9 or abs(st.sr / fps - round(st.sr / fps)) > 1e-9:
        raise AudioError(f"streaming needs whole samples per video frame: {sr} Hz (and {st.sr} Hz) at {fps} fps")
    spf = int(round(spf))
    static_st = replace(st, order=0)
    guard = final_after(sr, fps, st)
    ctx = st.delta_window * st.order
    buf = np.zeros(0)               # samples from global index buf_start on
    buf_start = 0
    n_in = 0                        # samples received
    statics: list = []              # final static rows, frame by frame
    done = 0                        # full rows yielded

    def add_statics(t1: int, n_total: int | None = None) -> None:
        """Compute the static rows of frames len(statics) ... t1 − 1 from the buffer."""
        nonlocal buf, buf_start
        t0 = len(statics)
        if t1 <= t0:
            return
        f0 = max(t0 - 1, 0)
        start = f0 * spf
        window = buf[start - buf_start:]
        S = audio_features(window, sr, fps, n_frames=t1 - f0, settings=static_st)
        statics.extend(S[t0 - f0:])
        keep = max(len(statics) - 1, 0) * spf          # the next window starts one frame before the next frame
        if keep > buf_start:
            buf = buf[keep - buf_start:]
            buf_start = keep

    def full_rows(t1: int) -> np.ndarray:
        """Rows done ... t1 − 1 with their deltas, from the statics (enough of them on both sides)."""
        a = max(done - ctx, 0)
        out = [np.asarray(statics[a:], dtype=np.float64)]
        for _ in range(st.order):
            out.append(deltas(out[-1], st.delta_window))
        return np.concatenate(out, axis=1)[done - a:t1 - a]

    for block in blocks:
        w = np.asarray(block, dtype=np.float64)
        w = w.mean(axis=1) if w.ndim == 2 else w
        if w.ndim != 1 or not np.all(np.isfinite(w)):
            raise AudioError(f"audio blocks must be finite mono samples (k,), got shape {np.shape(block)}")
        now = time.perf_counter()
        buf = np.concatenate([buf, w])
        n_in += len(w)
        if arrivals is not None:
            while len(arrivals) < n_in // spf:
                arrivals.append(now)
        add_statics(max((n_in - guard) // spf, 0))
        t1 = len(statics) - ctx
        if t1 > done:
            yield from full_rows(t1)
            done = t1
    if n_in == 0:
        raise AudioError("no audio arrived")
    n_frames = int(round(resampled_length(n_in, sr, st.sr) * fps / st.sr))
    if n_frames < 1:
        raise AudioError(f"{n_in / sr:.3f} s of audio is less than one video frame at {fps} fps")
    if arrivals is not None:
        now = time.perf_counter()
        while len(arrivals) < n_frames:
            arrivals.append(now)
    add_statics(n_frames)
    del statics[n_frames:]
    if n_frames > done:
        yield from full_rows(n_frames)


def paced_audio(wave: np.ndarray, sr: int, block_s: float = 0.01, realtime: bool = True) -> Iterator[np.ndarray]:
    """Blocks of ``block_s`` seconds of ``wave (n,)``, at the rate a microphone delivers them when
    ``realtime`` (else as fast as they are taken)."""
    n = max(int(round(block_s * sr)), 1)
    start = time.perf_counter()
    for i in range(0, len(wave), n):
        if realtime:
            delay = start + (i + n) / sr - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        yield wave[i:i + n]
