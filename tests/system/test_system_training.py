"""talkinghead.system.training: ``train`` and ``talkinghead train`` on the quick demo's corpus
(the session fixture ``demo_dir``): resuming, refusing other settings, the recipes, run.json."""

import json
import shutil

import numpy as np
import pytest
from quick_demo import QUICK, TEXT

from talkinghead.cli import main
from talkinghead.errors import AAMError, TrainingError
from talkinghead.system import evaluate, features, load_run, predict, settings_of_run, synthesize, train


def test_train_resumes_a_finished_run_without_training(demo_dir, caplog):
    import logging

    s = QUICK
    before = np.load(demo_dir / "run" / "model.npz")
    aam_stamp = (demo_dir / "run" / "aam.npz").stat().st_mtime_ns
    with caplog.at_level(logging.INFO, logger="talkinghead.system"):
        res = train(demo_dir / "corpus", demo_dir / "run", s.train_settings(), progress=False)
    assert res.n_epochs == 2 and len(res.history) == 2
    # the AAM of the run is reused, not rebuilt (issue 13.3)
    assert "reusing the AAM" in caplog.text and (demo_dir / "run" / "aam.npz").stat().st_mtime_ns == aam_stamp
    after = np.load(res.model_path)
    for k in before.files:
        if k.startswith("param/"):
            np.testing.assert_array_equal(before[k], after[k])


def test_train_refuses_a_run_directory_with_other_settings(demo_dir):
    with pytest.raises(TrainingError, match="other settings.*n_hidden"):
        train(demo_dir / "corpus", demo_dir / "run", QUICK.train_settings(), n_hidden=4, epochs=1, progress=False)


def test_train_with_given_aam_and_sgd_then_evaluate(demo_dir, tmp_path):
    res = train(demo_dir / "corpus", tmp_path / "run2", topology="FB", n_hidden=4, optimizer="sgd", lr=1e-5,
                epochs=1, aam=demo_dir / "run" / "aam.npz", progress=False)
    model, aam = load_run(tmp_path / "run2")
    assert model.net.config["topology"] == "FB" and res.name == "FB-4"
    rows = evaluate(model, aam, demo_dir / "corpus", "valid", baselines=False)
    assert list(rows) == ["FB-4", "oracle", "oracle ±1 phone"] and rows["FB-4"]["n_utterances"] == 1
    assert evaluate(model, aam, demo_dir / "corpus", "valid", baselines=False, oracles=False).keys() == {"FB-4"}
    # features of a split are what the network sees: L (T, 3K+3), V (T, n_a)
    ids, Ls, Vs = features(demo_dir / "corpus", aam, "valid")
    assert Ls[0].shape == (Vs[0].shape[0], model.net.config["n_in"]) and Vs[0].shape[1] == aam.n_appearance_
    V_hat = predict(model, Ls)
    assert V_hat[0].shape == Vs[0].shape and V_hat[0].dtype == np.float64


def test_cli_train_paper_recipe_total_blstm_nodes_is_recorded(demo_dir, tmp_path, capsys):
    from talkinghead.nn.train import Trainer  # noqa: F401  (the trainer the run used)

    run = tmp_path / "paper"
    capsys.readouterr()
    assert main(["train", str(demo_dir / "corpus"), "-o", str(run), "--aam", str(demo_dir / "run" / "aam.npz"),
                 "--topology", "FB", "--hidden", "6", "--recipe", "paper", "--blstm-nodes", "total",
                 "--epochs", "2", "--patience", "3", "--min-delta", "0.01", "--batch-size", "3",
                 "--clip-norm", "1e9"]) == 0
    out = capsys.readouterr().out
    info = json.loads((run / "run.json").read_text())
    rec, net = info["recipe"], info["network"]
    assert rec["name"] == "paper" and info["settings"]["recipe"] == "paper"
    assert rec["optimizer"]["kind"] == "MomentumSGD" and rec["optimizer"]["lr"] == 1e-6
    assert rec["optimizer"]["momentum"] == 0.9 and rec["optimizer"]["clip_norm"] == 1e9
    assert info["train"]["clip_norm"] == 1e9 and info["train"]["recipe"] == "paper"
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
    assert settings_of_run(run) == s.train_settings()           # run.json's "train" entry
    del info["train"]
    for key in ("recipe", "normalise_inputs", "normalise_targets", "init_std", "min_delta", "blstm_nodes"):
        del info["settings"][key]                     # as run.json was written before these existed
    (run / "run.json").write_text(json.dumps(info))
    assert settings_of_run(run) == s.train_settings()           # rebuilt from "settings", "epochs", aam.json
    res = train(demo_dir / "corpus", run, s.train_settings(), progress=False)
    assert res.n_epochs == 2 and res.recipe["name"] == "fast"


def test_shape_weight_reaches_the_aam_and_a_mismatch_is_refused(demo_dir, tmp_path):
    s = QUICK
    res = train(demo_dir / "corpus", tmp_path / "sw", s.train.replace(topology="F", n_hidden=4, epochs=1,
                                                                      shape_weight="none"), progress=False)
    _, aam = load_run(res.out_dir)
    assert aam.shape_weight == "none" and aam.shape_weight_ == 1.0
    assert json.loads((res.out_dir / "aam.json").read_text())["params"]["shape_weight"] == "none"
    with pytest.raises(AAMError, match="shape_weight='cootes'"):
        train(demo_dir / "corpus", tmp_path / "sw2", topology="F", n_hidden=4, epochs=1,
              aam=demo_dir / "run" / "aam.npz", shape_weight=2.0, progress=False)


def test_train_with_a_network_too_large_for_memory_is_one_line(demo_dir, tmp_path, capsys):
    assert main(["train", str(demo_dir / "corpus"), "-o", str(tmp_path / "big"), "--hidden", "1000000"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GiB of memory is available" in err and "--hidden" in err
    assert not (tmp_path / "big").exists()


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


def test_a_second_train_into_a_run_directory_in_use_is_one_line(demo_dir, tmp_path, capsys):
    import os
    import subprocess
    import sys

    run = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom talkinghead.outputs import "
                               "directory_lock\nwith directory_lock(sys.argv[1], 'run'):\n print('held', flush=True)"
                               "\n time.sleep(60)", str(run)], stdout=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["train", str(demo_dir / "corpus"), "-o", str(run), "--epochs", "1", "--no-progress"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.splitlines() == [err] and f"run in use by PID {holder.pid}" in err
    finally:
        holder.kill()
        holder.wait()
    assert sorted(p.name for p in run.iterdir()) == [".talkinghead.lock"]   # nothing of a second run written


def test_train_on_a_corpus_without_utterances_or_training_split_is_one_line(demo_dir, tmp_path, capsys):
    from talkinghead.corpus.format import read_manifest

    c = tmp_path / "c"
    shutil.copytree(demo_dir / "corpus", c, ignore=shutil.ignore_patterns("cache"))
    m = read_manifest(c)
    (c / "corpus.json").write_text(json.dumps(dict(m, split={"train": [], "valid": [], "test": [u["id"] for u in
                                                                                            m["utterances"]]})))
    assert main(["train", str(c), "-o", str(tmp_path / "run"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and "the training split is empty" in err and "corpus resplit" in err
    (c / "corpus.json").write_text(json.dumps(dict(m, utterances=[], split={"train": [], "valid": [], "test": []})))
    assert main(["train", str(c), "-o", str(tmp_path / "run"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and "no utterances" in err


def test_train_refuses_a_run_whose_checkpoint_directory_links_outside_it(demo_dir, tmp_path, capsys):
    elsewhere = tmp_path / "someone-elses"
    elsewhere.mkdir()
    (elsewhere / "checkpoint.npz").write_bytes(b"not ours")
    run = tmp_path / "run"
    run.mkdir()
    (run / "train").symlink_to(elsewhere)
    assert main(["train", str(demo_dir / "corpus"), "-o", str(run), "--overwrite", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and "is a symlink to" in err and "outside the run" in err
    assert (elsewhere / "checkpoint.npz").read_bytes() == b"not ours"


def test_targets_raw_and_stopping_on_the_raw_rmse(demo_dir, tmp_path):
    """TrainSettings(targets="raw", stop_on="rmse"): the network learns V as it is (the fast recipe
    otherwise), early stopping watches Eq. 18 of raw V, and run.json records both."""
    res = train(demo_dir / "corpus", tmp_path / "raw", topology="F", n_hidden=4, epochs=2, patience=1,
                aam=demo_dir / "run" / "aam.npz", progress=False, targets="raw", stop_on="rmse")
    run = json.loads((tmp_path / "raw" / "run.json").read_text())
    assert run["settings"]["normalise_targets"] is False and run["settings"]["stop_on"] == "rmse"
    model, _ = load_run(tmp_path / "raw")
    assert model.normaliser.y_mean_ is None and model.normaliser.x_mean_ is not None
    assert res.n_epochs >= 1
