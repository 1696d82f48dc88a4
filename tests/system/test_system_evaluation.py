"""talkinghead.system.evaluation: ``evaluate`` and ``talkinghead evaluate`` on the quick demo's run."""

import json

import numpy as np
import pytest

from talkinghead.cli import main
from talkinghead.errors import ModelFileError
from talkinghead.system import evaluate, load_run


def test_cli_evaluate_json_and_errors(demo_dir, tmp_path, capsys):
    capsys.readouterr()
    assert main(["evaluate", str(demo_dir / "run"), "--json", "-o", str(tmp_path / "m.json")]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((tmp_path / "m.json").read_text())
    assert set(printed) == {"FBB-8", "phone-state mean", "global mean", "oracle", "oracle ±1 phone"}
    assert printed["oracle"]["oracle"] is True and "oracle" not in printed["FBB-8"]  # the speaker's own
    # a directory without a model: one readable error line, exit status 2
    assert main(["evaluate", str(tmp_path)]) == 2
    assert "no model.npz" in capsys.readouterr().err
    with pytest.raises(ModelFileError):
        load_run(tmp_path)


def test_paper_recipe_report_example_scores_best_and_last_weights(demo_dir, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "paper_recipe_report.py"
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


def test_evaluate_refuses_a_resplit_corpus_whose_test_split_holds_training_utterances(demo_dir, tmp_path, caplog):
    import shutil
    from types import SimpleNamespace

    from talkinghead.errors import CorpusError
    from talkinghead.system import open_corpus
    from talkinghead.system.evaluation import check_split

    model, _ = load_run(demo_dir / "run")
    pipe = model.meta["pipeline"]
    c = open_corpus(pipe["corpus"])
    assert pipe["split"] == {k: c.manifest["split"][k] for k in ("train", "valid", "test")}   # recorded
    check_split(model, c, "test")                                   # the split it was trained with: fine
    copy = tmp_path / "corpus"
    shutil.copytree(pipe["corpus"], copy, ignore=shutil.ignore_patterns("cache"))
    moved = open_corpus(copy)
    moved.resplit(99)
    here = SimpleNamespace(meta={"pipeline": dict(pipe, corpus=str(copy))})   # the run, as if trained on the copy
    leaked = set(pipe["split"]["train"]) & {u.id for u in moved.split("test")}
    if not leaked:  # this seed happened to keep the test split clean: move a training utterance in
        split = dict(moved.manifest["split"])
        first = split["train"][0] if split["train"][0] in pipe["split"]["train"] else pipe["split"]["train"][0]
        split.update({k: [i for i in split[k] if i != first] for k in ("train", "valid", "test")})
        split["test"].append(first)
        moved.manifest["split"] = split
    with pytest.raises(CorpusError, match="were training utterances of this run.*--split-from-corpus"):
        check_split(here, moved, "test")
    with caplog.at_level("WARNING"):
        check_split(here, moved, "test", split_from_corpus=True)
    assert "these scores include training data" in caplog.text
    check_split(SimpleNamespace(meta={"pipeline": dict(pipe, corpus=str(tmp_path / "elsewhere"))}), moved, "test")


def test_evaluate_output_equal_to_the_model_is_refused(demo_dir, capsys):
    model = demo_dir / "run" / "model.npz"
    before = model.read_bytes()
    assert main(["evaluate", str(demo_dir / "run"), "-o", str(model), "--no-progress"]) == 2
    assert "is the input RUN" in capsys.readouterr().err and model.read_bytes() == before


def test_evaluate_clips_predictions_far_beyond_the_modes_naming_the_utterance(demo_dir, monkeypatch, caplog):
    import talkinghead.system.evaluation as evaluation

    honest = evaluation.predict

    def diverged(model, Ls):
        V_hats = honest(model, Ls)
        V_hats[0][1] = 1e300   # one frame of one utterance: shape and texture errors would overflow
        return V_hats

    monkeypatch.setattr(evaluation, "predict", diverged)
    run = demo_dir / "run"
    with caplog.at_level("WARNING"):
        rows = evaluate(run / "model.npz", run / "aam.npz", demo_dir / "corpus", baselines=False)
    assert "1 frame(s) (1)" in caplog.text and "clipped to +/-10 sd" in caplog.text
    assert "predictions for utterance" in caplog.text
    metrics = next(iter(rows.values()))
    assert all(np.isfinite(metrics[k]) for k in ("appearance_rmse", "shape_rmse", "texture_rmse"))


def test_evaluate_streamed_runs_the_whole_utterance_network_latency_controlled(demo_dir, capsys):
    from talkinghead.system import features, open_corpus, predict

    model, aam = load_run(demo_dir / "run")
    capsys.readouterr()
    assert main(["evaluate", str(demo_dir / "run"), "--lookahead", "1", "--no-baselines", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert "FBB-8 (chunk 1, lookahead 1)" in rows
    # the row is the metrics of the chunked network's own predictions, which differ from the whole-utterance pass
    _, _, teV = features(open_corpus(demo_dir / "corpus"), aam, "test")
    streamed = predict(model.with_chunking(1, 1), features(open_corpus(demo_dir / "corpus"), aam, "test")[1])
    whole = predict(model, features(open_corpus(demo_dir / "corpus"), aam, "test")[1])
    assert max(float(np.abs(a - b).max()) for a, b in zip(streamed, whole)) > 1e-6
    from talkinghead.evaluate import evaluate_predictions

    want = evaluate_predictions(aam, [np.asarray(v, np.float64) for v in streamed], teV)
    assert rows["FBB-8 (chunk 1, lookahead 1)"]["appearance_rmse"] == pytest.approx(want["appearance_rmse"], rel=1e-6)
    # one chunk as long as any utterance and no lookahead is the whole-utterance network (to rounding:
    # the chunked kernel multiplies in other shapes, 2e-9 relative was seen on another machine)
    long = main(["evaluate", str(demo_dir / "run"), "--chunk", "100000", "--no-baselines", "--json"])
    assert long == 0
    plain = evaluate(model, aam, demo_dir / "corpus", "test", baselines=False, oracles=False, sync=False)
    assert json.loads(capsys.readouterr().out)["FBB-8 (chunk 100000, lookahead 0)"]["appearance_rmse"] == \
        pytest.approx(plain["FBB-8"]["appearance_rmse"], rel=1e-7)
