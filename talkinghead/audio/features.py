"""MFCCs and log-mel energies, one row per video frame: the acoustic input of speech-driven
synthesis (Fan et al., "A deep bidirectional LSTM approach for video-realistic talking head",
MTAP 2016, which drives the same BLSTM -> AAM system from acoustic features instead of labels).

The cepstrum is that of Davis & Mermelstein (1980) with the conventions of the HTK Book
(Section 5.4, "Filterbank analysis" and "Mel-frequency cepstral coefficients"):

1. pre-emphasis  s'(n) = s(n) − k s(n−1), k = 0.97 (here on the whole signal);
2. a Hamming window of 25 ms, centred on each analysis instant;
3. the magnitude spectrum ``|X(f)|`` of a zero-padded FFT (HTK: USEPOWER = F);
4. a bank of triangular filters equally spaced on the mel scale
   mel(f) = 2595 log10(1 + f / 700), each rising from the centre of its left neighbour to its own
   centre and falling to the centre of its right neighbour (weights linear in mel);
5. the log of each filter's output, ln(max(m_j, floor)): the **log-mel** energies;
6. the DCT  c_i = sqrt(2/N) Σ_{j=1..N} m_j cos(π i (j − 0.5) / N), i = 0 ... n_ceps−1 (HTK Eq. 5.16,
   with c_0 kept as the energy term);
7. cepstral liftering  c'_i = (1 + L/2 sin(π i / L)) c_i, L = 22 (HTK Eq. 5.12).

Frames align with video frames: video frame t covers [tΔ, (t+1)Δ) with Δ = 1/fps (the project's
rule); it gets ``sub_frames`` analysis instants at (t + (k + ½) / sub_frames) Δ, k = 0 ... sub−1
(10 ms apart at 25 fps with the default 4), whose features are averaged.  Deltas and
delta-deltas are then taken at the video rate by HTK's regression formula (Eq. 5.16 of the
book's Section 5.9): d_t = Σ_θ θ (c_{t+θ} − c_{t−θ}) / (2 Σ_θ θ²), θ = 1 ... Θ, the first and last
frames repeated at the edges.  The frame count comes from the caller (the video's), not from
the audio.

``normalise="utterance"`` then standardises every column over the utterance (cepstral mean and
variance normalisation, Viikki & Laurila, Speech Communication 25, 1998): a gain or a fixed channel
only adds a constant to each log-mel energy, hence to each cepstrum, so it cancels, and a voice
recorded on another microphone, at another level, reaches the network on the scale it was trained
on.  It needs the whole utterance (its mean), so it is for offline synthesis.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np
from scipy.fft import rfft
from scipy.signal import resample_poly

from talkinghead.errors import AudioError

__all__ = ["AudioFeatureSettings", "hz_to_mel", "mel_to_hz", "mel_filterbank", "analysis_frames",
           "log_mel_spectrogram", "dct_matrix", "mfcc", "deltas", "audio_features", "normalise_utterance",
           "frame_count", "resample_ratio", "resampled_length", "NORMALISATIONS"]


#: Per-utterance normalisations of :func:`audio_features`' columns.
NORMALISATIONS = ("none", "utterance")


@dataclass(frozen=True)
class AudioFeatureSettings:
    """Settings of :func:`audio_features` (stored with a model trained on audio input).

    ``kind``: ``"mfcc"`` (``n_ceps`` cepstra c_0 ... c_{n_ceps−1}) or ``"logmel"`` (the
    ``n_filters`` log-mel energies); ``order``: 0 static only, 1 + deltas, 2 + delta-deltas;
    ``sr``: the rate the audio is resampled to first; ``normalise``: ``"none"`` or ``"utterance"``
    (each column standardised over the utterance, CMVN)."""

    kind: str = "mfcc"
    n_ceps: int = 13
    n_filters: int = 26
    window_ms: float = 25.0
    sub_frames: int = 4
    low_hz: float = 0.0
    high_hz: float | None = None
    preemphasis: float = 0.97
    lifter: int = 22
    delta_window: int = 2
    order: int = 2
    sr: int = 16000
    normalise: str = "none"

    def __post_init__(self):
        if self.kind not in ("mfcc", "logmel"):
            raise AudioError(f"audio feature kind must be 'mfcc' or 'logmel', got {self.kind!r}")
        if self.kind == "mfcc" and not 1 <= self.n_ceps <= self.n_filters:
            raise AudioError(f"n_ceps must be in 1 ... n_filters={self.n_filters}, got {self.n_ceps}")
        if self.normalise not in NORMALISATIONS:
            raise AudioError(f"audio feature normalise must be one of {', '.join(NORMALISATIONS)}, "
                             f"got {self.normalise!r}")
        if self.order not in (0, 1, 2) or self.sub_frames < 1 or self.delta_window < 1 or self.n_filters < 2:
            raise AudioError(f"bad audio feature settings: {self}")

    @property
    def n_static(self) -> int:
        return self.n_ceps if self.kind == "mfcc" else self.n_filters

    @property
    def dim(self) -> int:
        """Columns of :func:`audio_features`: the static features and their deltas."""
        return self.n_static * (self.order + 1)

    def to_dict(self) -> dict:
        d = asdict(self)
        if d["normalise"] == "none":    # as written before the field existed, so older runs compare equal
            del d["normalise"]
        return d

    @classmethod
    def from_dict(cls, d: dict | None) -> "AudioFeatureSettings":
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise AudioError(f"unknown audio feature settings {unknown}; known: {sorted(known)}")
        return cls(**d)


def hz_to_mel(f):
    """mel(f) = 2595 log10(1 + f / 700) (HTK Book Eq. 5.13)."""
    return 2595.0 * np.log10(1.0 + np.asarray(f, dtype=np.float64) / 700.0)


def mel_to_hz(m):
    """The inverse of :func:`hz_to_mel`: f = 700 (10^(m / 2595) − 1)."""
    return 700.0 * (10.0 ** (np.asarray(m, dtype=np.float64) / 2595.0) - 1.0)


def mel_filterbank(n_filters: int, n_fft: int, sr: float, low_hz: float = 0.0, high_hz: float | None = None):
    """Triangular filters equally spaced in mel between ``low_hz`` and ``high_hz`` (default sr/2).

    Returns ``W (n_filters, n_fft // 2 + 1)`` over the FFT bins f_k = k sr / n_fft and the centre
    frequencies ``(n_filters,)`` in Hz.  Filter j rises linearly *in mel* from the centre of
    filter j−1 (or ``low_hz``) to 1 at its own centre and falls to 0 at the centre of filter j+1
    (or ``high_hz``), so between the first and the last centre the weights sum to 1."""
    high_hz = sr / 2.0 if high_hz is None else float(high_hz)
    if not 0 <= low_hz < high_hz <= sr / 2.0:
        raise AudioError(f"filterbank edges must satisfy 0 <= low < high <= sr/2, got {low_hz}, {high_hz}, sr={sr}")
    edges = np.linspace(hz_to_mel(low_hz), hz_to_mel(high_hz), n_filters + 2)     # mel
    mel_bins = hz_to_mel(np.arange(n_fft // 2 + 1) * sr / n_fft)
    lo, centre, hi = edges[:-2, None], edges[1:-1, None], edges[2:, None]
    rising = (mel_bins - lo) / (centre - lo)
    falling = (hi - mel_bins) / (hi - centre)
    W = np.clip(np.minimum(rising, falling), 0.0, None)
    return W, mel_to_hz(edges[1:-1])


def frame_count(n_samples: int, sr: float, fps: float) -> int:
    """Video frames a recording of ``n_samples`` covers when none is given: round(duration · fps)."""
    return int(round(n_samples * fps / sr))


def analysis_frames(wave: np.ndarray, sr: float, fps: float, n_frames: int, sub_frames: int,
                    window_ms: float) -> np.ndarray:
    """Windowed analysis frames ``(n_frames · sub_frames, W)``: frame t, k is centred at
    (t + (k + ½) / sub_frames) / fps seconds, with a Hamming window of ``window_ms`` (W samples);
    the signal is zero outside its samples."""
    W = int(round(window_ms * sr / 1000.0))
    centres = (np.arange(n_frames)[:, None] + (np.arange(sub_frames)[None, :] + 0.5) / sub_frames) / fps
    start = np.round(centres.reshape(-1) * sr).astype(np.int64) - W // 2
    pad = W + 1
    padded = np.concatenate([np.zeros(pad), wave, np.zeros(max(pad, int(start.max(initial=0)) + W - len(wave) + 1))])
    idx = start[:, None] + pad + np.arange(W)[None, :]
    return padded[idx] * np.hamming(W)


def _check_wave(wave, sr) -> np.ndarray:
    w = np.asarray(wave, dtype=np.float64)
    if w.ndim == 2 and w.shape[1] <= 2:
        w = w.mean(axis=1)
    if w.ndim != 1 or w.size == 0:
        raise AudioError(f"audio must be a non-empty mono wave (n,), got shape {np.shape(wave)}")
    if not np.all(np.isfinite(w)):
        raise AudioError("audio contains NaN or Inf")
    if not sr or sr <= 0:
        raise AudioError(f"sample rate must be positive, got {sr!r}")
    return w


def resample_ratio(sr: float, target: int) -> tuple[int, int]:
    """``(up, down)`` of :func:`scipy.signal.resample_poly` from ``sr`` to ``target`` Hz, in lowest
    terms (``(1, 1)``: no resampling)."""
    g = math.gcd(int(sr), int(target))
    return int(target) // g, int(sr) // g


def resampled_length(n: int, sr: float, target: int) -> int:
    """Samples :func:`_resampled` gives for ``n`` samples: ceil(n · up / down)."""
    up, down = resample_ratio(sr, target)
    return -(-int(n) * up // down)


def _resampled(wave: np.ndarray, sr: float, target: int) -> np.ndarray:
    up, down = resample_ratio(sr, target)
    return wave if up == down == 1 else resample_poly(wave, up, down)


def log_mel_spectrogram(wave, sr: float, fps: float = 25.0, n_frames: int | None = None,
                        settings: AudioFeatureSettings | None = None, floor: float = 1e-8) -> np.ndarray:
    """Steps 1-5: ln of the mel filterbank outputs, ``(n_frames · sub_frames, n_filters)``, at the
    analysis instants of :func:`analysis_frames` (after resampling to ``settings.sr``)."""
    st = settings or AudioFeatureSettings()
    w = _resampled(_check_wave(wave, sr), sr, st.sr)
    n_frames = frame_count(len(w), st.sr, fps) if n_frames is None else int(n_frames)
    if n_frames < 1:
        raise AudioError(f"{len(w) / st.sr:.3f} s of audio is less than one video frame at {fps} fps")
    w = np.append(w[0], w[1:] - st.preemphasis * w[:-1])                # 1. pre-emphasis
    frames = analysis_frames(w, st.sr, fps, n_frames, st.sub_frames, st.window_ms)   # 2. Hamming
    n_fft = 1 << int(math.ceil(math.log2(frames.shape[1])))
    mag = np.abs(rfft(frames, n=n_fft, axis=1))                           # 3. |X(f)|
    fb, _ = mel_filterbank(st.n_filters, n_fft, st.sr, st.low_hz, st.high_hz)
    return np.log(np.maximum(mag @ fb.T, floor))                          # 4-5. ln(filterbank)


def dct_matrix(n_ceps: int, n_filters: int) -> np.ndarray:
    """HTK's DCT as a matrix ``(n_ceps, n_filters)``: c_i = sqrt(2/N) Σ_j m_j cos(π i (j − ½) / N)."""
    i = np.arange(n_ceps)[:, None]
    j = np.arange(1, n_filters + 1)[None, :]
    return math.sqrt(2.0 / n_filters) * np.cos(np.pi * i * (j - 0.5) / n_filters)


def mfcc(wave, sr: float, fps: float = 25.0, n_frames: int | None = None,
         settings: AudioFeatureSettings | None = None) -> np.ndarray:
    """Steps 1-7: liftered MFCCs c_0 ... c_{n_ceps−1}, ``(n_frames · sub_frames, n_ceps)``."""
    st = settings or AudioFeatureSettings()
    logmel = log_mel_spectrogram(wave, sr, fps, n_frames, st)
    C = logmel @ dct_matrix(st.n_ceps, st.n_filters).T                     # 6. DCT
    if st.lifter > 0:
        n = np.arange(st.n_ceps)
        C = C * (1.0 + st.lifter / 2.0 * np.sin(np.pi * n / st.lifter))   # 7. liftering
    return C


def deltas(C: np.ndarray, window: int = 2) -> np.ndarray:
    """HTK regression deltas d_t = Σ_{θ=1..Θ} θ (c_{t+θ} − c_{t−θ}) / (2 Σ θ²), edges repeated:
    ``(T, D)`` -> ``(T, D)``."""
    C = np.asarray(C, dtype=np.float64)
    T = C.shape[0]
    P = np.concatenate([np.repeat(C[:1], window, axis=0), C, np.repeat(C[-1:], window, axis=0)])
    d = np.zeros_like(C)
    for theta in range(1, window + 1):
        d += theta * (P[window + theta:window + theta + T] - P[window - theta:window - theta + T])
    return d / (2.0 * sum(t * t for t in range(1, window + 1)))


def audio_features(wave, sr: float, fps: float = 25.0, n_frames: int | None = None,
                   settings: AudioFeatureSettings | None = None) -> np.ndarray:
    """The network's acoustic input, one row per video frame: ``(n_frames, settings.dim)`` =
    [static | Δ | ΔΔ], static = MFCC or log-mel averaged over the frame's ``sub_frames`` analysis
    instants.  ``n_frames``: the video's frame count (default: round(duration · fps)); audio
    shorter than that is zero-padded (its frames are then the floor's features).  With
    ``settings.normalise == "utterance"`` every column is then standardised over the utterance
    (:func:`normalise_utterance`)."""
    st = settings or AudioFeatureSettings()
    static = (mfcc if st.kind == "mfcc" else log_mel_spectrogram)(wave, sr, fps, n_frames, st)
    static = static.reshape(-1, st.sub_frames, static.shape[1]).mean(axis=1)
    out = [static]
    for _ in range(st.order):
        out.append(deltas(out[-1], st.delta_window))
    X = np.concatenate(out, axis=1)
    return normalise_utterance(X) if st.normalise == "utterance" else X


def normalise_utterance(X: np.ndarray, floor: float = 1e-8) -> np.ndarray:
    """Cepstral mean and variance normalisation over one utterance: ``X (T, d)`` -> ``(X − mean) /
    std`` per column (a column of constant value becomes 0; std floored at ``floor``)."""
    X = np.asarray(X, dtype=np.float64)
    return (X - X.mean(axis=0)) / np.maximum(X.std(axis=0), floor)
