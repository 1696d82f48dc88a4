"""talkinghead.audio.features: the mel filterbank, MFCCs and deltas against hand-checked cases,
and the alignment of feature rows with video frames."""

import math

import numpy as np
import pytest
from scipy.fft import dct

from talkinghead.audio.features import (AudioFeatureSettings, audio_features, dct_matrix, deltas, hz_to_mel,
                                        log_mel_spectrogram, mel_filterbank, mel_to_hz, mfcc)
from talkinghead.errors import AudioError

SR = 16000


def test_mel_scale_by_hand():
    # 2595 log10(1 + 1000/700) = 2595 * 0.385350 = 999.99: the scale is built so that 1 kHz = 1000 mel
    assert hz_to_mel(1000.0) == pytest.approx(999.99, abs=0.01)
    assert hz_to_mel(700.0) == pytest.approx(2595 * math.log10(2), abs=1e-9)       # 781.17
    assert mel_to_hz(hz_to_mel(3210.0)) == pytest.approx(3210.0)


def test_filterbank_by_hand():
    """26 filters over 0-8 kHz at 16 kHz, 512-point FFT (HTK's defaults for 16 kHz speech):
    mel(8000) = 2595 log10(1 + 8000/700) = 2840.02, so the 28 edges are 2840.02 / 27 = 105.186 mel
    apart; the centre of filter j (1-based) is mel⁻¹(105.186 j): j = 1 -> 700 (10^(105.186/2595) − 1)
    = 68.48 Hz, j = 10 -> 700 (10^(1051.86/2595) − 1) = 1080.08 Hz."""
    W, centres = mel_filterbank(26, 512, SR)
    assert W.shape == (26, 257)
    assert centres[0] == pytest.approx(68.48, abs=0.01)
    assert centres[9] == pytest.approx(1080.08, abs=0.01)
    # each filter is 1 at its centre and reaches 0 at its neighbours' centres (weights linear in mel)
    f = np.arange(257) * SR / 512
    k = 35                                          # bin 35 = 1093.75 Hz, just above centre 10
    m = hz_to_mel(f[k])
    assert W[9, k] == pytest.approx((hz_to_mel(centres[10]) - m) / 105.186, abs=1e-4)
    assert W[10, k] == pytest.approx((m - hz_to_mel(centres[9])) / 105.186, abs=1e-4)
    inside = (f >= centres[0]) & (f <= centres[-1])
    np.testing.assert_allclose(W[:, inside].sum(axis=0), 1.0, atol=1e-12)    # a partition of unity
    assert np.all(W[:, f > SR / 2 - 1] == 0) and np.all(W >= 0)


def test_pure_tone_lands_in_its_filter():
    W, centres = mel_filterbank(26, 512, SR)
    t = np.arange(SR) / SR
    tone = 0.5 * np.sin(2 * np.pi * centres[9] * t)                # the centre of filter 10
    L = log_mel_spectrogram(tone, SR, fps=25)
    assert L.shape == (100, 26)                                    # 25 frames x 4 analysis instants
    assert np.all(L.argmax(axis=1) == 9)
    # away from the ends of the signal (where the window sees the onset), the Hamming main lobe
    # (4 bins) reaches the neighbouring filters, but below e^-2 of the peak, and the rest far less
    inner = L[2:-2]
    assert np.all(inner[:, 9] - inner[:, [8, 10]].max(axis=1) > 2.0)
    assert np.all(inner[:, 9] - np.delete(inner, [8, 9, 10], axis=1).max(axis=1) > 4.0)


def test_dct_and_liftering_by_hand():
    D = dct_matrix(13, 26)
    # rows i >= 1 are the orthonormal DCT-II; row 0 is sqrt(2) times it (HTK's c_0 convention)
    ref = dct(np.eye(26), type=2, norm="ortho", axis=0)[:13]
    np.testing.assert_allclose(D[1:], ref[1:], atol=1e-12)
    np.testing.assert_allclose(D[0], math.sqrt(2) * ref[0], atol=1e-12)
    # a flat log spectrum m_j = 3 has only c_0 = sqrt(2/26) * 26 * 3 = sqrt(52) * 3
    c = D @ np.full(26, 3.0)
    assert c[0] == pytest.approx(3 * math.sqrt(52))
    np.testing.assert_allclose(c[1:], 0, atol=1e-12)


def test_mfcc_of_a_tone_is_the_dct_of_its_log_mel():
    st = AudioFeatureSettings(lifter=22)
    tone = np.sin(2 * np.pi * 440 * np.arange(SR // 2) / SR)
    C = mfcc(tone, SR, 25, settings=st)
    L = log_mel_spectrogram(tone, SR, 25, settings=st)
    lift = 1 + 11 * np.sin(np.pi * np.arange(13) / 22)              # 1 + L/2 sin(pi n / L)
    np.testing.assert_allclose(C, (L @ dct_matrix(13, 26).T) * lift, atol=1e-10)


def test_deltas_of_a_ramp_and_at_the_edges():
    C = np.arange(10.0)[:, None] * np.array([[2.0, -1.0]])          # c_t = (2t, -t)
    d = deltas(C, window=2)
    np.testing.assert_allclose(d[2:-2], [[2.0, -1.0]] * 6)
    # t = 0 with the first frame repeated: (1 (c_1 - c_0) + 2 (c_2 - c_0)) / 10 = (2 + 8) / 10 = 1 (first column)
    assert d[0, 0] == pytest.approx(1.0)


def test_rows_align_with_video_frames():
    """A burst of noise inside video frame 13 (0.52-0.56 s at 25 fps) is loudest in row 13;
    the row count is the video's frame count, whatever the audio's length."""
    rng = np.random.default_rng(0)
    wave = 1e-4 * rng.standard_normal(SR)                          # 1 s of near silence
    wave[int(0.525 * SR):int(0.555 * SR)] += rng.standard_normal(int(0.03 * SR))
    F = audio_features(wave, SR, fps=25, n_frames=30)
    assert F.shape == (30, 39)
    assert int(np.argmax(F[:, 0])) == 13                           # c_0: the energy term
    F8 = audio_features(wave, SR, fps=50, settings=AudioFeatureSettings(kind="logmel", order=0))
    assert F8.shape == (50, 26) and int(np.argmax(F8.sum(axis=1))) in (26, 27)   # [0.52, 0.54), [0.54, 0.56)
    # resampling: the same burst at 48 kHz gives the same loudest frame
    w48 = np.repeat(wave, 3)
    assert int(np.argmax(audio_features(w48, 48000, fps=25, n_frames=30)[:, 0])) == 13


@pytest.mark.parametrize("wave,msg", [(np.zeros(0), "non-empty"), (np.full(100, np.nan), "NaN"),
                                      (np.zeros((3, 3, 3)), "mono")])
def test_bad_audio_is_a_clear_error(wave, msg):
    with pytest.raises(AudioError, match=msg):
        audio_features(wave, SR)


def test_settings_round_trip_and_refuse_unknown_keys():
    st = AudioFeatureSettings(kind="logmel", n_filters=40, order=1)
    assert AudioFeatureSettings.from_dict(st.to_dict()) == st and st.dim == 80
    with pytest.raises(AudioError, match="unknown"):
        AudioFeatureSettings.from_dict({"n_mel": 3})
    with pytest.raises(AudioError, match="kind"):
        AudioFeatureSettings(kind="plp")


def test_utterance_normalisation_cancels_a_gain_and_leaves_zero_mean_unit_variance_columns():
    """A gain g adds ln g to every log-mel energy (magnitude spectrum), so only c_0 moves, by
    sqrt(2/N)·N·ln g = sqrt(52)·ln 10 = 16.60 for N = 26 filters and g = 10 (the lifter is 1 at
    i = 0): CMVN (``normalise="utterance"``) gives the same rows for the quiet and the loud
    recording."""
    rng = np.random.default_rng(1)
    t = np.arange(SR) / SR
    wave = np.sin(2 * np.pi * 220 * t) * (1 + np.sin(2 * np.pi * 3 * t)) + 0.05 * rng.standard_normal(SR)
    raw = audio_features(wave, SR, fps=25)
    raw_loud = audio_features(10 * wave, SR, fps=25)
    np.testing.assert_allclose(raw_loud[:, 0] - raw[:, 0], math.sqrt(52) * math.log(10), atol=1e-6)
    np.testing.assert_allclose(raw_loud[:, 1:13], raw[:, 1:13], atol=1e-6)   # the other statics did not
    st = AudioFeatureSettings(normalise="utterance")
    cmvn, cmvn_loud = audio_features(wave, SR, fps=25, settings=st), audio_features(10 * wave, SR, fps=25, settings=st)
    np.testing.assert_allclose(cmvn_loud, cmvn, atol=1e-6)
    np.testing.assert_allclose(cmvn.mean(axis=0), 0, atol=1e-9)
    np.testing.assert_allclose(cmvn.std(axis=0), 1, atol=1e-9)
    assert AudioFeatureSettings.from_dict(st.to_dict()) == st
    assert "normalise" not in AudioFeatureSettings().to_dict()        # older runs' dicts compare equal
    with pytest.raises(AudioError, match="normalise"):
        AudioFeatureSettings(normalise="global")
