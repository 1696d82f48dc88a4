"""talkinghead.experiments.compare: the Table 3 analogue of a network run and an HMM run."""

import json

from talkinghead.cli import main
from talkinghead.evaluate import METRICS, PAPER_TABLE3
from talkinghead.experiments.compare import compare_runs, markdown_table


def test_compare_cli_prints_markdown_and_writes_json(hmm_runs, capsys, tmp_path):
    capsys.readouterr()
    out = tmp_path / "table3.json"
    assert main(["compare", str(hmm_runs / "net"), str(hmm_runs / "hmm"), "--corpus", str(hmm_runs / "corpus"),
                 "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    table = json.loads(out.read_text())
    order = ["FB-4", "HMM-mono+MGE", "phone-state mean", "global mean", *PAPER_TABLE3]
    assert set(table) == set(order)
    for name, row in table.items():
        assert set(row) == set(METRICS), name
    assert table["FBB-128 (paper)"] == {"shape_rmse": 1.122, "texture_rmse": 6.286, "appearance_rmse": 156.502,
                                        "correlation": 0.647}
    assert table["HMM (paper)"]["correlation"] == 0.582
    md = out.with_suffix(".md").read_text()
    assert [line.split(" | ")[0][2:] for line in md.splitlines()[2:]] == order  # runs, baselines, paper
    assert md.strip() in printed and "| HMM-mono+MGE |" in md and "| HMM (paper) | 1.223 | 6.602 | 167.540 |" in md


def test_compare_runs_library_call_without_extras(hmm_runs):
    t = compare_runs([hmm_runs / "hmm", hmm_runs / "hmm"], hmm_runs / "corpus", "test", baselines=False, paper=False)
    assert len(t) == 2 and list(t)[1].startswith("HMM-mono+MGE (")  # the same name twice gets its directory
    assert t[list(t)[0]]["appearance_rmse"] == t[list(t)[1]]["appearance_rmse"]


def test_markdown_table_shows_missing_values_as_a_dash():
    md = markdown_table({"global mean": {"shape_rmse": 1.0, "texture_rmse": 2.0, "appearance_rmse": 3.0,
                                         "correlation": None}})
    assert md.splitlines()[-1] == "| global mean | 1.000 | 2.000 | 3.000 | – |"
