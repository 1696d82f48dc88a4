"""talkinghead.audio.inputs: network inputs of each kind, and (talkinghead.system) a video from a
recording alone."""

import numpy as np
import pytest

from talkinghead.aam import AAM
from talkinghead.audio.features import AudioFeatureSettings
from talkinghead.corpus.synthetic import SyntheticSpeaker
from talkinghead.errors import CorpusError, TrainingError
from talkinghead.labels import festival, label_dim
from talkinghead.nn import Network
from talkinghead.nn.modelio import Model
from talkinghead.render import Background
from talkinghead.audio.inputs import (combine, input_meta, input_settings, recording_features,
                                      utterance_audio_features)
from talkinghead.system.synthesis import synthesize_from_audio
from talkinghead.video import media_duration


def test_combine_and_the_recorded_settings():
    L, A = np.ones((5, 3), np.float32), np.zeros((5, 2), np.float32)
    assert combine("labels", L, A) is L and combine("audio", L, A) is A
    assert combine("both", L, A).shape == (5, 5)
    with pytest.raises(TrainingError, match="frames"):
        combine("both", L, A[:4])
    with pytest.raises(TrainingError, match="input must be"):
        combine("video", L, A)
    st = AudioFeatureSettings(kind="logmel", n_filters=20)
    meta = {"pipeline": input_meta("both", st)}
    assert input_settings(meta) == ("both", st)
    assert input_settings({}) == ("labels", None)                  # models written before read labels
    with pytest.raises(TrainingError, match="reads both"):
        recording_features(np.zeros(1600), 16000, 25, meta)


def test_utterance_without_audio_is_a_clear_error():
    class U:
        id, audio, n_frames = "a0001", None, 10

    with pytest.raises(CorpusError, match="a0001 has no audio"):
        utterance_audio_features(U(), 25)


def test_a_video_from_a_recording_alone(tmp_path):
    wave, sr, alignment = festival("Hello there.")          # only to have speech and a face to put it on
    speaker = SyntheticSpeaker(head_motion=False)
    utt = speaker.trajectory(alignment, rng=np.random.default_rng(0))
    frames = list(speaker.frames(utt))
    aam = AAM(n_shape=4, n_texture=4, n_appearance=6).fit(frames[::2], utt.landmarks[::2])
    st = AudioFeatureSettings()
    net = Network.from_topology("FB", st.dim, 8, aam.n_appearance_, seed=0)
    model = Model(net=net, normaliser=None, meta={"pipeline": dict(input_meta("audio", st), fps=25.0)})
    bg = Background(np.stack(frames), utt.landmarks, scheme=aam.scheme_.name)
    r = synthesize_from_audio(model, aam, (wave, sr), bg, tmp_path / "hello.mp4")
    assert r.n_frames == round(len(wave) / sr * 25) == len(r.V)
    n, seconds = media_duration(tmp_path / "hello.mp4")
    assert n == r.n_frames and abs(seconds - len(wave) / sr) < 0.1
    label_model = Model(net=Network.from_topology("FB", label_dim(), 4, aam.n_appearance_), normaliser=None)
    with pytest.raises(TrainingError, match="reads labels"):
        synthesize_from_audio(label_model, aam, (wave, sr), bg, tmp_path / "no.mp4")
