"""talkinghead.stream.speech: feature rows computed while the audio arrives equal those of the
whole recording, each comes out as soon as what it reads is in, and ``stream(speech=...)`` drives
an audio model frame by frame with the latency measured from the audio."""

import numpy as np
import pytest

from talkinghead.audio.features import AudioFeatureSettings, audio_features
from talkinghead.errors import AudioError, TrainingError
from talkinghead.stream.speech import final_after, speech_feature_rows


def _speechlike(sr: int, seconds: float, seed: int = 0) -> np.ndarray:
    """Noise bursts and a gliding tone with silences between: features that change frame to frame."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * sr)) / sr
    w = 0.3 * np.sin(2 * np.pi * (150 + 80 * t) * t) * (np.sin(2 * np.pi * 2.3 * t) > 0)
    w += 0.2 * rng.standard_normal(len(t)) * (np.sin(2 * np.pi * 1.1 * t + 1) > 0.5)
    return w + 1e-4 * rng.standard_normal(len(t))


@pytest.mark.parametrize("sr,settings", [(16000, AudioFeatureSettings()), (16000, AudioFeatureSettings(order=0)),
                                         (44100, AudioFeatureSettings()),
                                         (8000, AudioFeatureSettings(kind="logmel", order=1, delta_window=3))])
def test_rows_equal_the_whole_recording_and_leave_as_soon_as_final(sr, settings):
    wave = _speechlike(sr, 2.37)
    full = audio_features(wave, sr, 25.0, settings=settings)
    rng = np.random.default_rng(1)
    fed = [0]
    spf, block_max = sr // 25, 700

    def blocks():
        i = 0
        while i < len(wave):
            n = int(rng.integers(1, block_max))
            fed[0] = min(i + n, len(wave))
            yield wave[i:i + n]
            i += n

    rows, fed_at = [], []
    for r in speech_feature_rows(blocks(), sr, 25.0, settings):
        rows.append(r)
        fed_at.append(fed[0])
    rows = np.array(rows)
    assert rows.shape == full.shape
    np.testing.assert_allclose(rows, full, rtol=0, atol=1e-9)
    ctx = settings.delta_window * settings.order
    guard = final_after(sr, 25.0, settings)
    streamed = [t for t in range(len(rows)) if fed_at[t] < len(wave)]
    assert len(streamed) > len(rows) // 2                       # most rows left before the audio ended
    for t in streamed:                                          # and none waited for more than it reads
        assert fed_at[t] <= (t + 1 + ctx) * spf + guard + block_max


def test_arrivals_and_what_cannot_stream():
    sr, wave = 16000, _speechlike(16000, 1.0)
    arrivals: list = []
    rows = list(speech_feature_rows([wave[:8000], wave[8000:]], sr, 25.0, arrivals=arrivals))
    assert len(arrivals) == len(rows) == 25 and arrivals == sorted(arrivals)
    with pytest.raises(AudioError, match="whole recording"):
        list(speech_feature_rows([wave], sr, 25.0, AudioFeatureSettings(normalise="utterance")))
    with pytest.raises(AudioError, match="whole samples per video frame"):
        list(speech_feature_rows([wave], 11111, 25.0))
    with pytest.raises(AudioError, match="no audio"):
        list(speech_feature_rows([], sr, 25.0))
    with pytest.raises(AudioError, match="finite mono"):
        list(speech_feature_rows([np.full(100, np.nan)], sr, 25.0))


def test_stream_speech_through_an_audio_run_equals_the_whole_utterance_pass(demo_dir, tmp_path):
    from talkinghead.audio.inputs import recording_features
    from talkinghead.cli import main
    from talkinghead.stream.run import stream
    from talkinghead.system import load_run
    from talkinghead.video import read_audio

    run = tmp_path / "audio-lc"
    assert main(["train", str(demo_dir / "corpus"), "-o", str(run), "--aam", str(demo_dir / "run" / "aam.npz"),
                 "--topology", "FB", "--hidden", "4", "--epochs", "1", "--input", "audio", "--chunk", "1",
                 "--lookahead", "2", "--no-progress"]) == 0
    model, aam = load_run(run)
    wave, sr = read_audio(sorted((demo_dir / "corpus" / "audio").glob("*.wav"))[0])
    r = stream(model, aam, None, None, speech=(wave, sr))
    offline = model.predict([recording_features(wave, sr, 25.0, model.meta)])[0]
    # the streamed network runs in float64, Model.predict in float32: equal to float32 precision
    np.testing.assert_allclose(r.V, offline, rtol=1e-5, atol=1e-6 * np.abs(offline).max())
    assert r.stats.source == "audio" and "latency audio in -> frame out" in r.stats.summary()
    assert len(r.stats.latencies) == len(offline) and min(r.stats.latencies) > 0
    with pytest.raises(TrainingError, match="reads labels"):
        stream(load_run(demo_dir / "run")[0], aam, None, None, speech=(wave, sr))
    with pytest.raises(TrainingError, match="reads audio"):
        stream(model, aam, None, None, text="Hello.")
