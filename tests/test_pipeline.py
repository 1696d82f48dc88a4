"""talkinghead.pipeline and its CLI end to end on a tiny corpus of the built-in synthetic speaker.

One module fixture runs ``talkinghead demo --quick`` with 8 utterances, an FBB-8 network and 2
epochs (corpus synthesis with Festival audio when installed, AAM, features, training,
evaluation, rendering); the other tests reuse its corpus and run directory.
"""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from talkinghead.cli import main
from talkinghead.errors import AAMError, ModelFileError, TrainingError
from talkinghead.labels import festival_available, frame_count, read_alignment
from talkinghead.pipeline import (
    DemoSettings,
    evaluate,
    features,
    load_run,
    open_corpus,
    predict,
    synthesize,
    train,
)
from talkinghead.video import read_audio, video_info

QUICK = DemoSettings.quick(utterances=8, epochs=2, n_hidden=8)
#: ARCTIC words only, so the Festival-free fallback (mean durations) can time it too.
TEXT = "Author of the danger trail."


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    args = ["demo", "-o", str(out), "--quick", "--utterances", "8", "--epochs", "2", "--hidden", "8",
            "--no-progress", "--jobs", "2", "--text", TEXT]
    assert main(args) == 0
    return out


def _frames(path):
    info = video_info(path)
    return info.n_frames, info.width, info.height


def test_demo_writes_corpus_run_metrics_and_videos(demo_dir, capsys):
    summary = json.loads((demo_dir / "demo.json").read_text())
    c = open_corpus(demo_dir / "corpus")
    assert len(c) == 8 and summary["corpus"]["frames"] == c.n_frames
    assert summary["training"]["n_epochs"] == 2 and summary["training"]["name"] == "FBB-8"
    hist = json.loads((demo_dir / "run" / "train" / "history.json").read_text())
    assert [h["epoch"] for h in hist] == [1, 2]
    # metrics: the network and both baselines, finite where defined
    rows = json.loads((demo_dir / "metrics.json").read_text())
    assert set(rows) == {"FBB-8", "HMM-mono+MGE", "phone-state mean", "global mean"}
    assert summary["hmm"]["name"] == "HMM-mono+MGE" and (demo_dir / "hmm" / "hmm.npz").exists()
    for name, r in rows.items():
        for m in ("shape_rmse", "texture_rmse", "appearance_rmse"):
            assert math.isfinite(r[m]) and r[m] > 0, (name, m)
    # Eq. 19 per frame gives every system a number; the per-dimension reading has none for a constant
    assert rows["global mean"]["correlation_per_dim"] is None
    for name in rows:
        assert -1 <= rows[name]["correlation"] <= 1
        assert rows[name]["pooled_appearance_rmse"] >= rows[name]["appearance_rmse"]
    # demo.mp4: one frame per frame of the held-out utterance, five panels side by side
    u = c[summary["demo_video"]["utterance"]]
    assert u.id in c.manifest["split"]["test"]
    n, w, h = _frames(demo_dir / "demo.mp4")
    assert n == u.n_frames == summary["demo_video"]["n_frames"]
    assert w >= 5 * c.frame_size[0] and h > c.frame_size[1]
    assert summary["demo_video"]["panels"] == ["recorded", "AAM (true V)", "FBB-8", "HMM-mono+MGE", "phone-state mean"]
    if summary["festival"]:
        wave, sr = read_audio(demo_dir / "demo.mp4")
        assert abs(len(wave) / sr - n / c.fps) < 0.1
        tts = summary["tts_video"]
        n_tts, w_tts, _ = _frames(demo_dir / "tts.mp4")
        assert n_tts == tts["n_frames"] > 10 and w_tts == c.frame_size[0]
    else:
        assert summary["tts_video"] is None


def test_train_resumes_a_finished_run_without_training(demo_dir, caplog):
    import logging

    s = QUICK
    before = np.load(demo_dir / "run" / "model.npz")
    aam_stamp = (demo_dir / "run" / "aam.npz").stat().st_mtime_ns
    with caplog.at_level(logging.INFO, logger="talkinghead.pipeline"):
        res = train(demo_dir / "corpus", demo_dir / "run", progress=False, **s.train_kwargs())
    assert res.n_epochs == 2 and len(res.history) == 2
    # the AAM of the run is reused, not rebuilt (issue 13.3)
    assert "reusing the AAM" in caplog.text and (demo_dir / "run" / "aam.npz").stat().st_mtime_ns == aam_stamp
    after = np.load(res.model_path)
    for k in before.files:
        if k.startswith("param/"):
            np.testing.assert_array_equal(before[k], after[k])


def test_train_refuses_a_run_directory_with_other_settings(demo_dir):
    with pytest.raises(TrainingError, match="other settings.*n_hidden"):
        train(demo_dir / "corpus", demo_dir / "run", n_hidden=4, aam_params=QUICK.aam_params,
              aam_sample=QUICK.aam_sample, epochs=1, progress=False)


def test_train_with_given_aam_and_sgd_then_evaluate(demo_dir, tmp_path):
    res = train(demo_dir / "corpus", tmp_path / "run2", topology="FB", n_hidden=4, optimizer="sgd", lr=1e-5,
                epochs=1, aam=demo_dir / "run" / "aam.npz", progress=False)
    model, aam = load_run(tmp_path / "run2")
    assert model.net.config["topology"] == "FB" and res.name == "FB-4"
    rows = evaluate(model, aam, demo_dir / "corpus", "valid", baselines=False)
    assert list(rows) == ["FB-4"] and rows["FB-4"]["n_utterances"] == 1
    # features of a split are what the network sees: L (T, 3K+3), V (T, n_a)
    ids, Ls, Vs = features(demo_dir / "corpus", aam, "valid")
    assert Ls[0].shape == (Vs[0].shape[0], model.net.config["n_in"]) and Vs[0].shape[1] == aam.n_appearance_
    V_hat = predict(model, Ls)
    assert V_hat[0].shape == Vs[0].shape and V_hat[0].dtype == np.float64


def test_synthesize_from_text(demo_dir, tmp_path):
    model, aam = load_run(demo_dir / "run")
    c = open_corpus(demo_dir / "corpus")
    bg = c.split("train")[0]
    r = synthesize(model, aam, TEXT, bg, tmp_path / "hello.mp4")
    n, w, h = _frames(r.path)
    assert n == r.n_frames == frame_count(r.alignment, c.fps) == len(r.V)
    assert (w, h) == tuple(c.frame_size) and r.V.shape[1] == aam.n_appearance_
    assert r.audio == festival_available()
    if r.audio:
        wave, sr = read_audio(r.path)
        assert abs(len(wave) / sr - n / c.fps) < 0.1


def test_synthesize_natural_alignment_side_by_side_with_truth(demo_dir, tmp_path):
    model, aam = load_run(demo_dir / "run")
    c = open_corpus(demo_dir / "corpus")
    u = c.split("test")[0]
    r = synthesize(model, aam, u.alignment, c.split("train")[0], tmp_path / "nat.mp4", audio=u.audio,
                   truth=u.video, captions=["recorded", "FBB-8"])
    n, w, _ = _frames(r.path)
    assert n == u.n_frames == frame_count(read_alignment(u.alignment), c.fps)
    assert w >= 2 * c.frame_size[0]


def test_synthesize_refuses_an_aam_the_model_was_not_trained_with(demo_dir, tmp_path):
    from talkinghead.aam import AAM
    from talkinghead.video import read_frames

    model, _ = load_run(demo_dir / "run")
    u = open_corpus(demo_dir / "corpus").split("train")[0]
    other = AAM.build(iter(read_frames(u.video, max_frames=20)), u.load_landmarks()[:20], n_shape=2,
                      n_texture=3, n_appearance=0.98)
    with pytest.raises(AAMError, match="AAM"):
        synthesize(model, other, TEXT, u, tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


def test_cli_evaluate_json_and_errors(demo_dir, tmp_path, capsys):
    capsys.readouterr()
    assert main(["evaluate", str(demo_dir / "run"), "--json", "-o", str(tmp_path / "m.json")]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((tmp_path / "m.json").read_text())
    assert set(printed) == {"FBB-8", "phone-state mean", "global mean"}
    # a directory without a model: one readable error line, exit status 2
    assert main(["evaluate", str(tmp_path)]) == 2
    assert "no model.npz" in capsys.readouterr().err
    with pytest.raises(ModelFileError):
        load_run(tmp_path)


def test_cli_synthesize_default_background_and_params(demo_dir, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(demo_dir / "run", run)
    out, params = tmp_path / "cli.mp4", tmp_path / "V.npy"
    assert main(["synthesize", str(run), "--text", TEXT, "--tts", "durations", "-o", str(out),
                 "--save-params", str(params)]) == 0
    V = np.load(params)
    assert _frames(out)[0] == len(V) and "without audio" in capsys.readouterr().out


def test_bad_outputs_and_topology_fail_before_any_work(demo_dir, tmp_path, capsys):
    from talkinghead.errors import FileFormatError, NetworkError, RenderError

    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(FileFormatError, match="exists and is not a directory"):
        train(demo_dir / "corpus", afile, progress=False)
    with pytest.raises(NetworkError, match="unknown letter"):
        train(demo_dir / "corpus", tmp_path / "r", topology="FXB", progress=False)
    assert not (tmp_path / "r").exists()  # refused before the run directory was made
    with pytest.raises(RenderError, match="unknown output type '.avi'"):
        synthesize(demo_dir / "run" / "model.npz", demo_dir / "run" / "aam.npz", TEXT, None, tmp_path / "x.avi")
    capsys.readouterr()
    assert main(["synthesize", str(demo_dir / "run"), "--text", TEXT, "--utterance", "nope",
                 "-o", str(tmp_path / "y.mp4")]) == 2
    assert "no utterance 'nope'" in capsys.readouterr().err


def test_synthesize_writes_a_gif_by_name(demo_dir, tmp_path):
    model, aam = load_run(demo_dir / "run")
    r = synthesize(model, aam, TEXT, open_corpus(demo_dir / "corpus").split("train")[0], tmp_path / "s.gif",
                   tts="durations")
    from talkinghead.video import read_frames

    assert read_frames(r.path).shape[0] == r.n_frames == len(r.V)


def test_cli_train_paper_recipe_total_blstm_nodes_is_recorded(demo_dir, tmp_path, capsys):
    from talkinghead.nn.train import Trainer  # noqa: F401  (the trainer the run used)

    run = tmp_path / "paper"
    capsys.readouterr()
    assert main(["train", str(demo_dir / "corpus"), "-o", str(run), "--aam", str(demo_dir / "run" / "aam.npz"),
                 "--topology", "FB", "--hidden", "6", "--recipe", "paper", "--blstm-nodes", "total",
                 "--epochs", "2", "--patience", "3", "--min-delta", "0.01", "--batch-size", "3"]) == 0
    out = capsys.readouterr().out
    info = json.loads((run / "run.json").read_text())
    rec, net = info["recipe"], info["network"]
    assert rec["name"] == "paper" and info["settings"]["recipe"] == "paper"
    assert rec["optimizer"]["kind"] == "MomentumSGD" and rec["optimizer"]["lr"] == 1e-6
    assert rec["optimizer"]["momentum"] == 0.9
    assert rec["normalise_inputs"] is False and rec["normalise_targets"] is False
    assert rec["init"]["kind"] == "gaussian" and rec["batch_size"] == {"utterances": 3}
    assert rec["early_stopping"] == {"patience": 3, "min_delta": 0.01, "min_delta_mode": "relative",
                                     "watches": rec["early_stopping"]["watches"]}
    assert net["blstm_nodes"] == "total" and net["cells_per_direction"] == [6, 3]
    model, aam = load_run(run)
    assert model.net.n_hidden == [6, 3] and model.net.n_params == net["n_params"]
    assert f"{net['n_params']} parameters, recipe paper" in out
    # no z-scoring: the model's normaliser is the identity on both sides
    assert model.normaliser.x_mean_ is None and model.normaliser.y_mean_ is None
    assert info["aam"]["shape_weight"] == "cootes" and info["aam"]["r"] == pytest.approx(aam.shape_weight_)
    # the validation loss is the per-frame ½‖v̂ − v‖² of the raw appearance vectors
    _, vL, vV = features(demo_dir / "corpus", aam, "valid")
    V_hat = predict(model, vL)
    want = sum(0.5 * np.sum((a - b) ** 2) for a, b in zip(V_hat, vV)) / sum(len(v) for v in vV)
    best = [h for h in json.loads((run / "train" / "history.json").read_text()) if h["best"]][-1]
    assert best["val_loss"] == pytest.approx(want, rel=1e-4)
    # a rerun with another recipe is refused, naming it
    with pytest.raises(TrainingError, match="recipe"):
        train(demo_dir / "corpus", run, topology="FB", n_hidden=6, recipe="fast", blstm_nodes="total", epochs=2,
              patience=3, min_delta=0.01, batch_size=3, aam=demo_dir / "run" / "aam.npz", progress=False)


def test_run_json_of_earlier_versions_still_resumes(demo_dir, tmp_path):
    s = QUICK
    run = tmp_path / "run"
    shutil.copytree(demo_dir / "run", run)
    info = json.loads((run / "run.json").read_text())
    for key in ("recipe", "normalise_inputs", "normalise_targets", "init_std", "min_delta", "blstm_nodes"):
        del info["settings"][key]                     # as run.json was written before these existed
    (run / "run.json").write_text(json.dumps(info))
    res = train(demo_dir / "corpus", run, progress=False, **s.train_kwargs())
    assert res.n_epochs == 2 and res.recipe["name"] == "fast"


def test_shape_weight_reaches_the_aam_and_a_mismatch_is_refused(demo_dir, tmp_path):
    s = QUICK
    res = train(demo_dir / "corpus", tmp_path / "sw", topology="F", n_hidden=4, epochs=1,
                aam_params=s.aam_params, aam_sample=s.aam_sample, shape_weight="none", progress=False)
    _, aam = load_run(res.out_dir)
    assert aam.shape_weight == "none" and aam.shape_weight_ == 1.0
    assert json.loads((res.out_dir / "aam.json").read_text())["params"]["shape_weight"] == "none"
    with pytest.raises(AAMError, match="shape_weight='cootes'"):
        train(demo_dir / "corpus", tmp_path / "sw2", topology="F", n_hidden=4, epochs=1,
              aam=demo_dir / "run" / "aam.npz", shape_weight=2.0, progress=False)


def test_paper_recipe_report_example_scores_best_and_last_weights(demo_dir, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "paper_recipe_report.py"
    spec = importlib.util.spec_from_file_location("paper_recipe_report", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    # the spread is 0 for a constant and 1 for the truth itself
    V = [np.arange(12.0).reshape(6, 2)]
    assert mod.prediction_spread([np.ones((6, 2))], V) == 0.0 and mod.prediction_spread(V, V) == 1.0
    capsys.readouterr()
    assert mod.main([str(demo_dir / "corpus"), str(demo_dir / "run")]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["recipe"] == "fast" and r["epochs"] == 2 and r["last"]["epoch"] == 2
    assert r["global_mean"]["spread"] == 0.0
    # the best weights are what model.npz holds: its metrics are evaluate()'s
    rows = evaluate(*load_run(demo_dir / "run"), demo_dir / "corpus", "test", baselines=False)
    assert r["best"]["appearance_rmse"] == pytest.approx(rows["FBB-8"]["appearance_rmse"], abs=1e-3)


def test_cli_demo_passes_the_recipe_options_to_demo_settings(monkeypatch, tmp_path):
    import talkinghead.pipeline as pipeline

    class Captured(Exception):
        pass

    def fake_demo(out_dir, settings, progress=True):
        raise Captured(settings)

    monkeypatch.setattr(pipeline, "demo", fake_demo)
    with pytest.raises(Captured) as got:
        main(["demo", "-o", str(tmp_path), "--quick", "--recipe", "paper", "--min-delta", "0.02",
              "--blstm-nodes", "total", "--shape-weight", "none"])
    s = got.value.args[0]
    assert (s.recipe, s.min_delta, s.blstm_nodes, s.shape_weight, s.patience) == ("paper", 0.02, "total", "none", 3)
    kw = s.train_kwargs()
    assert kw["recipe"] == "paper" and kw["lr"] is None and kw["optimizer"] is None  # the recipe's own SGD, 1e-6
    with pytest.raises(Captured) as got:
        main(["demo", "-o", str(tmp_path), "--patience", "5"])
    s = got.value.args[0]
    assert s.patience == 5 and s.recipe == "fast" and s.train_kwargs()["lr"] == 2e-3


def test_aam_is_reused_when_the_deciding_inputs_match_and_rebuilt_when_one_changes(demo_dir, tmp_path, caplog):
    """Issue 13.3: aam.json records timings and component counts beside the inputs; only the
    inputs (corpus, training frames, sample, parameters, seed) decide whether to rebuild."""
    import logging

    from talkinghead.corpus.features import aam_fingerprint
    from talkinghead.pipeline import build_or_load_aam

    shutil.copy(demo_dir / "run" / "aam.npz", tmp_path / "aam.npz")
    shutil.copy(demo_dir / "run" / "aam.json", tmp_path / "aam.json")
    recorded = json.loads((tmp_path / "aam.json").read_text())
    assert "seconds" in recorded and "n_appearance" in recorded  # recorded, but not compared
    stamp = (tmp_path / "aam.npz").stat().st_mtime_ns
    s = QUICK
    with caplog.at_level(logging.INFO, logger="talkinghead.pipeline"):
        aam = build_or_load_aam(demo_dir / "corpus", tmp_path / "aam.npz", s.aam_sample, s.aam_params, s.seed)
    assert "reusing the AAM" in caplog.text and (tmp_path / "aam.npz").stat().st_mtime_ns == stamp
    assert aam_fingerprint(aam) == aam_fingerprint(load_run(demo_dir / "run")[1])
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="talkinghead.pipeline"):
        build_or_load_aam(demo_dir / "corpus", tmp_path / "aam.npz", s.aam_sample, s.aam_params, s.seed + 1)
    assert "other settings: rebuilding" in caplog.text
    assert json.loads((tmp_path / "aam.json").read_text())["seed"] == s.seed + 1



def test_text_is_never_taken_for_a_file_name(demo_dir, tmp_path, monkeypatch, capsys):
    """Issue 13.6: --text over 255 bytes, and --text that names an existing file, are spoken."""
    run = demo_dir / "run"
    monkeypatch.chdir(tmp_path)
    (tmp_path / TEXT).write_text("this is not an alignment\n")
    out = tmp_path / "named.mp4"
    assert main(["synthesize", str(run), "--text", TEXT, "--tts", "durations", "-o", str(out)]) == 0
    long_text = " ".join([TEXT] * 12)
    assert len(long_text.encode()) > 255
    assert main(["synthesize", str(run), "--text", long_text, "--tts", "durations", "-o", str(tmp_path / "long.mp4")]) == 0
    n_named, n_long = _frames(out)[0], _frames(tmp_path / "long.mp4")[0]
    assert n_long > 10 * n_named > 0
    # the library: a str is text, a Path is an alignment file
    model, aam = load_run(run)
    bg = open_corpus(demo_dir / "corpus").split("train")[0]
    r = synthesize(model, aam, TEXT, bg, tmp_path / "lib.gif", tts="durations")
    assert r.n_frames == n_named


def test_typographic_text_is_spoken_with_and_without_festival(demo_dir, tmp_path):
    """Issue 13.7: curly quotes, dashes and ellipses become ASCII before timing (either TTS)."""
    model, aam = load_run(demo_dir / "run")
    bg = open_corpus(demo_dir / "corpus").split("train")[0]
    fancy = "\u201cAuthor\u201d of the danger trail\u2026"
    r = synthesize(model, aam, fancy, bg, tmp_path / "d.gif", tts="durations")
    assert r.n_frames > 10 and [w.phone for w in r.alignment.words] == ["Author", "of", "the", "danger", "trail"]
    if festival_available():
        r = synthesize(model, aam, "Caf\u00e9 na\u00efve \u2014 \u201cyes\u201d.", bg, tmp_path / "f.gif", tts="festival")
        assert r.n_frames > 10 and r.audio


@pytest.mark.skipif(not festival_available(), reason="festival is not installed")
def test_demo_refuses_unspeakable_text_before_any_work(tmp_path, capsys, caplog):
    out = tmp_path / "d"
    assert main(["demo", "-o", str(out), "--quick", "--no-progress", "--text", "\u6f22\u5b57 \U0001F642"]) == 2
    err = capsys.readouterr().err
    assert "nothing to speak" in err and "left out '\u6f22' '\u5b57'" in caplog.text
    assert not (out / "corpus").exists() and not (out / "run").exists()


GRID = Path(__file__).resolve().parent / "data" / "faces" / "grid"


def test_synthesize_grid_alignment_needs_its_time_scale_and_never_writes_a_stub(demo_dir, tmp_path, capsys, caplog):
    """Issue 13.8: a GRID .align read as 100 ns units lasts 7 ms; refuse it, and accept it with
    --time-scale 400 --word-alignments.  Issue 13.11: its background is another speaker: a warning."""
    import logging

    run, align = demo_dir / "run", GRID / "id2_vcd_swwp2s.align"
    bg = GRID / "id2_vcd_swwp2s.mpg"
    out = tmp_path / "grid.mp4"
    assert main(["synthesize", str(run), "--alignment", str(align), "--background", str(bg), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--time-scale" in err and not out.exists()
    with caplog.at_level(logging.WARNING):
        assert main(["synthesize", str(run), "--alignment", str(align), "--time-scale", "400", "--word-alignments",
                     "--background", str(bg), "-o", str(out), "--save-params", str(tmp_path / "V.npy")]) == 0
    assert _frames(out)[0] == 75
    assert "not from the model FBB-8's training corpus" in caplog.text
    # the same warning from `talkinghead render` with the run's AAM (aam.json names its corpus)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        assert main(["render", "--aam", str(run / "aam.npz"), "--params", str(tmp_path / "V.npy"), "--background",
                     str(bg), "-o", str(tmp_path / "r.gif"), "--no-progress"]) == 0
    assert "not from the AAM" in caplog.text and "training corpus" in caplog.text
    # and none for the speaker's own video
    caplog.clear()
    c = open_corpus(demo_dir / "corpus")
    with caplog.at_level(logging.WARNING):
        synthesize(load_run(run)[0], load_run(run)[1], TEXT, c.split("train")[0], tmp_path / "own.gif", tts="durations")
    assert "training corpus" not in caplog.text


def test_an_alignment_that_does_not_fit_its_audio_is_refused(demo_dir, tmp_path):
    from talkinghead.errors import AlignmentError

    c = open_corpus(demo_dir / "corpus")
    if not any(u.audio for u in c):
        pytest.skip("the demo corpus has no audio (no Festival)")
    us = sorted(c, key=lambda u: u.n_frames)
    short, long_ = us[0], us[-1]
    model, aam = load_run(demo_dir / "run")
    with pytest.raises(AlignmentError, match="lasts .* but the audio"):
        synthesize(model, aam, Path(short.alignment), short, tmp_path / "x.gif", audio=long_.audio)
    assert not (tmp_path / "x.gif").exists()


def test_train_with_a_network_too_large_for_memory_is_one_line(demo_dir, tmp_path, capsys):
    assert main(["train", str(demo_dir / "corpus"), "-o", str(tmp_path / "big"), "--hidden", "1000000"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GiB of memory is available" in err and "--hidden" in err
    assert not (tmp_path / "big").exists()
