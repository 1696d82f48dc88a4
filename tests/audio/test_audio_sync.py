"""talkinghead.audio.sync: the lip-sync measure recovers known shifts of a video.

The built-in speaker says one Festival sentence; its video's appearance vectors come from a small
AAM built on its own frames, the mouth opening from the shapes Eq. 7 reconstructs.  Delaying or
advancing the video by 40, 80, 120 ms (1-3 frames at 25 fps) must move the measured offset by that
much, within one video frame, with the MFCC (CCA) and the envelope (correlation) measures.
"""

import numpy as np
import pytest

from talkinghead.aam import AAM
from talkinghead.audio.features import audio_features
from talkinghead.audio.sync import (audio_envelope, measure_sync, mouth_opening, mouth_opening_from_appearance,
                                    sync_curve)
from talkinghead.corpus.synthetic import SyntheticSpeaker
from talkinghead.errors import AudioError
from talkinghead.labels import festival

FPS = 25.0


@pytest.fixture(scope="module")
def spoken():
    wave, sr, alignment = festival("Author of the danger trail, Philip Steels, etc. "
                                   "She will come back to the old house tomorrow.")
    speaker = SyntheticSpeaker(fps=FPS)
    utt = speaker.trajectory(alignment, rng=np.random.default_rng(0))
    frames = list(speaker.frames(utt))
    aam = AAM(n_shape=10, n_texture=10, n_appearance=12).fit(frames[::3], utt.landmarks[::3])
    V = aam.project_sequence(frames, utt.landmarks)
    return wave, sr, utt, aam, V


def _delay(x, k):
    """The video delayed by k frames (k < 0: advanced), its first / last frame held."""
    if k == 0:
        return x.copy()
    idx = np.clip(np.arange(len(x)) - k, 0, len(x) - 1)
    return x[idx]


@pytest.mark.parametrize("ms", [-120, -80, -40, 40, 80, 120])
def test_known_shifts_are_recovered_within_one_frame(spoken, ms):
    wave, sr, utt, aam, V = spoken
    k = int(round(ms * FPS / 1000))
    mfcc = audio_features(wave, sr, FPS, n_frames=len(V))
    env = audio_envelope(wave, sr, FPS, len(V))
    for audio in (mfcc, env):
        base = measure_sync(mouth_opening_from_appearance(aam, V), audio, FPS)
        shifted = measure_sync(mouth_opening_from_appearance(aam, _delay(V, k)), audio, FPS)
        assert abs((shifted.offset_ms - base.offset_ms) - ms) <= 1000 / FPS
        assert abs(shifted.offset_ms - ms) <= 1000 / FPS         # the recorded video is in sync
        assert shifted.confidence > 0.05


def test_opening_from_appearance_follows_the_landmarks(spoken):
    _, _, utt, aam, V = spoken
    assert np.corrcoef(mouth_opening_from_appearance(aam, V), mouth_opening(utt.landmarks))[0, 1] > 0.95


def test_a_frozen_face_has_no_confidence(spoken):
    wave, sr, _, aam, V = spoken
    env = audio_envelope(wave, sr, FPS, len(V))
    rng = np.random.default_rng(1)
    noise = measure_sync(rng.standard_normal(len(V)), env, FPS)
    real = measure_sync(mouth_opening_from_appearance(aam, V), env, FPS)
    assert real.confidence > 3 * noise.confidence


def test_curve_shape_and_errors():
    m = np.sin(np.arange(60) / 3.0)
    lags, d = sync_curve(m, np.roll(m, -2), max_shift=4)      # audio leads by 2: the video lags 2
    assert list(lags) == list(range(-4, 5)) and int(lags[np.argmin(d)]) == 2
    with pytest.raises(AudioError, match="too few"):
        sync_curve(m[:12], m[:12], max_shift=8)
    with pytest.raises(AudioError, match="inner-lip"):
        mouth_opening(np.zeros((3, 20, 2)))
    env = audio_envelope(np.ones(8000), 16000, 25, 20)        # 0.5 s of audio, 20 frames asked
    assert env.shape == (20,) and np.all(env[:12] == 0) and np.all(env[13:] < -20)
