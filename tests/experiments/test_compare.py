"""talkinghead.experiments.compare: the Table 3 analogue of a network run and an HMM run."""

import json

import pytest

from talkinghead.cli import main
from talkinghead.evaluate import METRICS, PAPER_TABLE3
from talkinghead.experiments.compare import compare_runs, markdown_table


def test_compare_cli_prints_markdown_and_writes_json(hmm_runs, capsys, tmp_path):
    capsys.readouterr()
    out = tmp_path / "table3.json"
    assert main(["compare", str(hmm_runs / "net"), str(hmm_runs / "hmm"), "--corpus", str(hmm_runs / "corpus"),
                 "-o", str(out), "--bootstrap", "200"]) == 0
    printed = capsys.readouterr().out
    doc = json.loads(out.read_text())
    table = doc["systems"]
    measured = ["FB-4", "HMM-mono+MGE", "phone-state mean", "global mean", "oracle", "oracle ±1 phone"]
    order = measured + list(PAPER_TABLE3)
    assert set(table) == set(order)  # (the JSON keys are sorted)
    for name, row in table.items():
        assert set(row) - {"n_frames", "oracle"} == set(METRICS), name
    assert table["oracle"]["oracle"] is True and "oracle" not in table["FB-4"]
    assert table["FBB-128 (paper)"] == {"shape_rmse": 1.122, "texture_rmse": 6.286, "appearance_rmse": 156.502,
                                        "correlation": 0.647}
    assert table["HMM (paper)"]["correlation"] == 0.582
    # the built-in speaker's truth is mostly label-driven: the oracle is far ahead of the global mean
    assert table["oracle"]["appearance_rmse"] < table["global mean"]["appearance_rmse"]
    # one interval per pair of measured rows and metric, each around its difference
    n = len(measured)
    assert len(doc["intervals"]) == n * (n - 1) // 2 * len(METRICS) and doc["n_boot"] == 200
    for iv in doc["intervals"]:
        assert iv["low"] <= iv["difference"] + 1e-12 or iv["high"] >= iv["difference"] - 1e-12
        assert iv["excludes_zero"] == (iv["low"] > 0 or iv["high"] < 0)
    d = next(iv for iv in doc["intervals"] if iv["a"] == "FB-4" and iv["b"] == "global mean"
             and iv["metric"] == "appearance_rmse")
    assert d["difference"] == pytest.approx(table["FB-4"]["appearance_rmse"] - table["global mean"]["appearance_rmse"])
    md = out.with_suffix(".md").read_text()
    first = md.split("\n\n")[0]
    assert [line.split(" | ")[0][2:] for line in first.splitlines()[2:]] == \
        [f"*{n}*" if n.startswith("oracle") else n for n in order]  # runs, baselines, oracles (set apart), paper
    assert "demonstrably used longer context" in md and "| FB-4 − HMM-mono+MGE |" in md
    assert md.strip() in printed and "| HMM (paper) | 1.223 | 6.602 | 167.540 |" in md


def test_compare_runs_library_call_without_extras(hmm_runs):
    t = compare_runs([hmm_runs / "hmm", hmm_runs / "hmm"], hmm_runs / "corpus", "test", baselines=False, paper=False,
                     oracles=False)
    assert len(t) == 2 and list(t)[1].startswith("HMM-mono+MGE (")  # the same name twice gets its directory
    assert t[list(t)[0]]["appearance_rmse"] == t[list(t)[1]]["appearance_rmse"]


def test_markdown_table_shows_missing_values_as_a_dash():
    md = markdown_table({"global mean": {"shape_rmse": 1.0, "texture_rmse": 2.0, "appearance_rmse": 3.0,
                                         "correlation": None}})
    assert md.splitlines()[-1] == "| global mean | 1.000 | 2.000 | 3.000 | – |"
