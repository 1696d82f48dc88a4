"""The system's speech-driven and latency-controlled runs on the quick demo's corpus (the session
fixture ``demo_dir``, Festival audio): ``train --input audio --chunk --lookahead``, ``synthesize
--audio`` with no text, ``evaluate`` with the lip-sync measure, ``stream`` from an alignment."""

import json

import numpy as np

from talkinghead.cli import main
from talkinghead.system import evaluate, load_run
from talkinghead.video import media_duration, read_audio


def test_audio_input_latency_controlled_run_end_to_end(demo_dir, tmp_path, capsys):
    run = tmp_path / "audio"
    aam = demo_dir / "run" / "aam.npz"
    assert main(["train", str(demo_dir / "corpus"), "-o", str(run), "--aam", str(aam), "--topology", "FB",
                 "--hidden", "4", "--epochs", "1", "--input", "audio", "--chunk", "2", "--lookahead", "1",
                 "--no-progress"]) == 0
    model, aam_obj = load_run(run)
    pipe = model.meta["pipeline"]
    assert pipe["input"] == "audio" and pipe["audio_features"]["kind"] == "mfcc"
    assert (model.net.chunk, model.net.lookahead) == (2, 1) and model.net.n_in == 39
    assert pipe["name"] == "FB-4-audio-lc2+1"
    assert json.loads((run / "run.json").read_text())["settings"]["input"] == "audio"

    rows = evaluate(model, aam_obj, demo_dir / "corpus", "test", baselines=False)
    r = rows["FB-4-audio-lc2+1"]
    assert {"sync_offset_ms", "sync_confidence", "sync_per_utterance", "sync_recorded_offset_ms"} <= set(r)
    assert len(r["sync_curve"]) == len(r["sync_lags_ms"]) == 17

    wav = sorted((demo_dir / "corpus" / "audio").glob("*.wav"))[0]
    out = tmp_path / "from_audio.mp4"
    capsys.readouterr()
    assert main(["synthesize", str(run), "--audio", str(wav), "-o", str(out), "--no-progress"]) == 0
    wave, sr = read_audio(wav)
    n, _ = media_duration(out)
    assert n == round(len(wave) / sr * 25) and "from the recording" in capsys.readouterr().out

    assert main(["evaluate", str(run), "--no-progress", "--no-baselines"]) == 0
    printed = capsys.readouterr().out
    assert "lip sync" in printed and "(recorded video)" in printed


def test_stream_an_alignment_through_the_demo_run(demo_dir, tmp_path, capsys):
    lab = sorted((demo_dir / "corpus" / "alignments").glob("*"))[0]
    out = tmp_path / "streamed.gif"
    assert main(["stream", str(demo_dir / "run"), "--labels", str(lab), "-o", str(out), "--lookahead", "2"]) == 0
    text = capsys.readouterr().out
    assert out.exists() and "latency label in -> frame out" in text and "real-time factor" in text
    assert np.isfinite(float(text.split("real-time factor ")[1].split()[0]))


def test_audio_norm_run_reads_a_louder_recording_as_the_same_voice(demo_dir, tmp_path):
    """``--audio-norm utterance`` is stored with the model and applied at synthesis: the same
    recording 10x louder gives the same V̂ (CMVN cancels the gain), while the plain audio run's
    V̂ moves with the level."""
    from talkinghead.audio.inputs import recording_features
    from talkinghead.system import predict

    aam = demo_dir / "run" / "aam.npz"
    runs = {}
    for norm in ("none", "utterance"):
        runs[norm] = tmp_path / norm
        assert main(["train", str(demo_dir / "corpus"), "-o", str(runs[norm]), "--aam", str(aam), "--topology", "FB",
                     "--hidden", "4", "--epochs", "1", "--input", "audio", "--audio-norm", norm,
                     "--no-progress"]) == 0
    models = {norm: load_run(run)[0] for norm, run in runs.items()}
    assert models["utterance"].meta["pipeline"]["audio_features"]["normalise"] == "utterance"
    assert "normalise" not in models["none"].meta["pipeline"]["audio_features"]
    wave, sr = read_audio(sorted((demo_dir / "corpus" / "audio").glob("*.wav"))[0])
    V = {(norm, gain): predict(m, [recording_features(gain * wave, sr, 25.0, m.meta)])[0]
         for norm, m in models.items() for gain in (1.0, 10.0)}     # what synthesize --audio feeds the model
    np.testing.assert_allclose(V["utterance", 10.0], V["utterance", 1.0], atol=1e-3)
    assert np.abs(V["none", 10.0] - V["none", 1.0]).max() > 1e-2
