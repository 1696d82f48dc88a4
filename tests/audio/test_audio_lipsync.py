"""talkinghead.audio.lipsync: per-utterance offsets and their medians for each system."""

from types import SimpleNamespace

import numpy as np

from talkinghead.audio.lipsync import lip_sync_rows
from talkinghead.video import write_wav

FPS = 25.0


class LipAAM:
    """A stand-in AAM whose one appearance parameter is the inner-lip gap of a 68-point shape."""

    model_indices_ = np.arange(68)

    def params_from_appearance(self, V):
        return V, None

    def reconstruct_shape(self, b):
        S = np.zeros((len(b), 68, 2))
        S[:, 65:68, 1] = b                       # lower inner lip moves down with the parameter
        return S


def test_offsets_per_utterance_and_system(tmp_path):
    rng = np.random.default_rng(0)
    sr, utts, truth = 16000, [], []
    for k in range(2):
        T = 80
        gap = np.clip(np.convolve(rng.standard_normal(T), np.ones(4) / 4, "same"), 0, None) + 0.05
        # the audio: noise whose loudness follows the gap, frame by frame
        env = np.repeat(gap, sr // int(FPS))
        write_wav(tmp_path / f"u{k}.wav", 0.3 * env * rng.standard_normal(len(env)), sr)
        utts.append(SimpleNamespace(id=f"u{k}", audio=tmp_path / f"u{k}.wav", n_frames=T))
        truth.append(gap[:, None])
    late = [np.concatenate([V[:2], V[:-2]]) for V in truth]       # the video two frames (80 ms) late
    rows = lip_sync_rows(LipAAM(), {"recorded": truth, "late": late}, utts, FPS, max_shift=6)
    assert abs(rows["recorded"]["sync_offset_ms"]) <= 40
    assert abs(rows["late"]["sync_offset_ms"] - 80) <= 40
    assert set(rows["late"]["sync_per_utterance"]) == {"u0", "u1"}
    assert len(rows["late"]["sync_curve"]) == len(rows["late"]["sync_lags_ms"]) == 13
    assert rows["recorded"]["sync_confidence"] > 0.05
