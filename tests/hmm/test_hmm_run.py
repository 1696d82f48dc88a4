"""talkinghead.hmm.run / cli and the pipeline with an HMM run: ``baseline train --like``, then
``evaluate``, ``synthesize`` and ``load_run`` + ``predict`` take the HMM run like a network run.

The runs are the session fixture ``hmm_runs`` (tests/conftest.py)."""

import json

import numpy as np
import pytest

from talkinghead.cli import main
from talkinghead.errors import AAMError, ModelFileError, TrainingError
from talkinghead.hmm import HMMWarning, PhoneHMMs
from talkinghead.system import evaluate, features, load_run, open_corpus, predict, synthesize, train

def _assert_never_falls_within_a_stage(history):
    stages = {}
    for h in history:
        stages.setdefault(h["stage"], []).append(h["loglik"])
    for stage, ll in stages.items():
        assert np.all(np.diff(ll) >= -1e-9 * np.abs(np.array(ll[1:]))), (stage, ll)


def test_run_directory_has_the_shape_of_a_network_run(hmm_runs):
    d = hmm_runs / "hmm"
    assert {p.name for p in d.iterdir()} >= {"aam.npz", "hmm.npz", "run.json", "train"}
    hist = json.loads((d / "train" / "history.json").read_text())
    assert len(hist["ml"]) >= 2 and hist["mge"]["before"]["train_rmse"] >= hist["mge"]["after"]["train_rmse"]
    # a real run (the built-in speaker's AAM features): Viterbi, HRest and HERest each never fall
    assert {h["stage"] for h in hist["ml"]} == {"viterbi", "hrest", "herest"}
    _assert_never_falls_within_a_stage(hist["ml"])
    assert set(hist["seconds"]) >= {"ml", "mge", "total"}
    settings = json.loads((d / "run.json").read_text())["settings"]
    assert settings["system"] == "hmm" and settings["hmm"]["context"] == "mono"


def test_load_run_and_predict_work_for_both_kinds_of_run(hmm_runs):
    net, aam_n = load_run(hmm_runs / "net")
    hmm, aam_h = load_run(hmm_runs / "hmm")
    assert isinstance(hmm, PhoneHMMs) and hmm.meta["pipeline"]["name"] == "HMM-mono+MGE"
    assert hmm.meta["pipeline"]["aam_fingerprint"] == net.meta["pipeline"]["aam_fingerprint"]
    np.testing.assert_array_equal(aam_n.appearance_components_, aam_h.appearance_components_)
    _, Ls, Vs = features(hmm_runs / "corpus", aam_h, "test")
    for model in (net, hmm):
        V_hat = predict(model, Ls)
        assert [v.shape for v in V_hat] == [v.shape for v in Vs] and all(v.dtype == np.float64 for v in V_hat)


def test_evaluate_cli_takes_the_hmm_run(hmm_runs, capsys):
    capsys.readouterr()
    assert main(["evaluate", str(hmm_runs / "hmm"), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    # the synthetic corpus stores its generator's oracle trajectories, shown as rows of their own
    assert set(rows) == {"HMM-mono+MGE", "phone-state mean", "global mean", "oracle", "oracle ±1 phone"}
    assert rows["HMM-mono+MGE"]["appearance_rmse"] > 0


def test_synthesize_with_the_hmm_run_and_unseen_phones_only_warn(hmm_runs, tmp_path):
    from talkinghead.labels.alignment import Alignment, Segment

    hmm, aam = load_run(hmm_runs / "hmm")
    c = open_corpus(hmm_runs / "corpus")
    unseen = sorted(set(hmm.phones_) - set(hmm.names_))  # six utterances do not cover the phone set
    assert unseen
    seen = [p for p in hmm.phones_ if p in hmm.index_ and p != "sil"]
    phones = ["sil", seen[0], unseen[0], seen[1], "sil"]
    second = 10_000_000  # 100 ns units
    al = Alignment(tuple(Segment(k * second // 5, (k + 1) * second // 5, p) for k, p in enumerate(phones)))
    with pytest.warns(HMMWarning, match=f"never seen in training.*{unseen[0]}"):
        r = synthesize(hmm, aam, al, c.split("train")[0], tmp_path / "z.gif")
    assert len(r.V) == r.n_frames == 25 and np.isfinite(r.V).all()
    assert main(["synthesize", str(hmm_runs / "hmm"), "--text", "Author of the danger trail.", "--tts", "durations",
                 "-o", str(tmp_path / "a.gif"), "--save-params", str(tmp_path / "V.npy")]) == 0
    assert np.load(tmp_path / "V.npy").shape[1] == aam.n_appearance_


def test_rerun_with_other_settings_is_refused_and_mismatched_aams_named(hmm_runs, tmp_path, capsys):
    from talkinghead.hmm.run import train_baseline

    with pytest.raises(TrainingError, match="other settings"):
        train_baseline(hmm_runs / "corpus", hmm_runs / "hmm", like=hmm_runs / "net", context="tri", progress=False)
    with pytest.raises(TrainingError, match="network run"):
        train_baseline(hmm_runs / "corpus", hmm_runs / "net", aam=hmm_runs / "net" / "aam.npz", mge_epochs=0, max_iter=1,
                       progress=False)
    other = tmp_path / "other"
    train(hmm_runs / "corpus", other, topology="F", n_hidden=2, epochs=1, aam_sample=150, n_shape=3, n_texture=3,
          n_appearance=0.9, progress=False)
    with pytest.raises(AAMError, match=r"AAM [0-9a-f]{16} but the run .* AAM [0-9a-f]{16}"):
        train_baseline(hmm_runs / "corpus", tmp_path / "h2", like=hmm_runs / "net", aam=other / "aam.npz", progress=False)
    from talkinghead.aam import AAM
    from talkinghead.corpus.features import aam_fingerprint

    before = aam_fingerprint(AAM.load(hmm_runs / "hmm" / "aam.npz"))
    with pytest.raises(TrainingError, match="other settings"):  # refused, and the run's AAM is left alone
        train_baseline(hmm_runs / "corpus", hmm_runs / "hmm", aam=other / "aam.npz", progress=False)
    assert aam_fingerprint(AAM.load(hmm_runs / "hmm" / "aam.npz")) == before
    capsys.readouterr()
    assert main(["compare", str(hmm_runs / "net"), str(other), "--corpus", str(hmm_runs / "corpus")]) == 2
    err = capsys.readouterr().err
    assert "uses AAM" in err and err.count("AAM ") >= 2


def test_a_directory_with_both_models_is_refused(hmm_runs, tmp_path):
    import shutil

    both = tmp_path / "both"
    shutil.copytree(hmm_runs / "hmm", both)
    shutil.copy(hmm_runs / "net" / "model.npz", both / "model.npz")
    with pytest.raises(ModelFileError, match="both model.npz and hmm.npz"):
        load_run(both)


def test_tree_baseline_trains_from_the_cli_and_info_prints_its_trees(hmm_runs, tmp_path, capsys):
    out = tmp_path / "tree"
    assert main(["baseline", "train", str(hmm_runs / "corpus"), "-o", str(out), "--like", str(hmm_runs / "net"),
                 "--context", "tree", "--training", "baum-welch", "--max-iter", "2", "--bw-iter", "1",
                 "--embedded-iter", "2", "--mge-epochs", "1", "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["baseline", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("HMM-tree+MGE: context tree, training baum-welch")
    assert "state 1" in text and "duration" in text and "first questions: " in text
    assert main(["baseline", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert len(info["trees"]) == 6 and sum(t["leaves"] for t in info["trees"][:5]) == info["n_models"]
    hist = json.loads((out / "train" / "history.json").read_text())
    assert {h["stage"] for h in hist["ml"]} == {"mono-viterbi", "mono-hrest", "mono-herest", "tree-baum-welch"}
    _assert_never_falls_within_a_stage(hist["ml"])
    assert hist["peak_rss_mb"] > 0 and set(hist["cpu_seconds"]) == {"ml", "mge"}
    assert main(["evaluate", str(out), "--json"]) == 0
    assert main(["baseline", "info", str(hmm_runs / "hmm")]) == 0
    assert "HMM-mono+MGE: context mono, training baum-welch" in capsys.readouterr().out
    assert main(["baseline", "info", str(tmp_path)]) == 2
    assert "not a baseline run" in capsys.readouterr().err


def test_mge_from_an_ml_run_equals_training_both_stages_in_one_run(hmm_runs, tmp_path, capsys):
    corpus, net = str(hmm_runs / "corpus"), str(hmm_runs / "net")
    common = ["--like", net, "--max-iter", "3", "--bw-iter", "1", "--embedded-iter", "1", "--no-progress"]
    assert main(["baseline", "train", corpus, "-o", str(tmp_path / "ml"), "--mge-epochs", "0", *common]) == 0
    assert main(["baseline", "train", corpus, "-o", str(tmp_path / "both"), "--mge-epochs", "2", *common]) == 0
    assert main(["baseline", "train", corpus, "-o", str(tmp_path / "from"), "--mge-epochs", "2",
                 "--ml-from", str(tmp_path / "ml"), *common]) == 0
    both, _ = load_run(tmp_path / "both")
    from_ml, _ = load_run(tmp_path / "from")
    np.testing.assert_array_equal(from_ml.means_, both.means_)   # ML is deterministic: the same start, the same MGE
    np.testing.assert_array_equal(from_ml.variances_, both.variances_)
    hist = json.loads((tmp_path / "from" / "train" / "history.json").read_text())
    assert hist["ml_from"]["run"].endswith("hmm.npz") and len(hist["ml_from"]["sha256"]) == 64
    assert hist["ml"] == json.loads((tmp_path / "ml" / "train" / "history.json").read_text())["ml"]
    assert hist["cpu_seconds"]["ml"] < 0.5 * json.loads((tmp_path / "both" / "train" / "history.json")
                                                         .read_text())["cpu_seconds"]["ml"] + 0.05
    capsys.readouterr()
    # refused: a run with MGE, another context, and MGE off
    assert main(["baseline", "train", corpus, "-o", str(tmp_path / "x"), "--ml-from", str(tmp_path / "both"),
                 *common]) == 2
    assert "MGE already ran on it" in capsys.readouterr().err
    assert main(["baseline", "train", corpus, "-o", str(tmp_path / "x"), "--ml-from", str(tmp_path / "ml"),
                 "--context", "tree", *common]) == 2
    assert "context mono / training baum-welch (asked: tree / baum-welch)" in capsys.readouterr().err
    assert main(["baseline", "train", corpus, "-o", str(tmp_path / "x"), "--ml-from", str(tmp_path / "ml"),
                 "--mge-epochs", "0", *common]) == 2
    assert "would only copy that run" in capsys.readouterr().err
    assert main(["baseline", "train", corpus, "-o", str(tmp_path / "x"), "--ml-from", str(tmp_path), *common]) == 2
    assert "no baseline run there" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # refused before the run directory is made
