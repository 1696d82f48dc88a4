"""talkinghead.experiments.results: the results page rebuilt from stored runs' files
(tests/data/results, see its README) matches those files, number for number."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from talkinghead.cli import main
from talkinghead.evaluate import METRICS
from talkinghead.experiments import results as R
from talkinghead.experiments import table1

DATA = Path(__file__).resolve().parents[1] / "data" / "results"
SOURCES = [DATA / "sw", DATA / "sw8", DATA / "table3.json"]


@pytest.fixture(scope="module")
def page():
    return R.build_page(SOURCES, "Results")


def _table_rows(md: str, first_cell: str) -> list[list[str]]:
    """The cells of every Markdown table row whose first cell is ``first_cell``."""
    out = []
    for line in md.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_cell:
            out.append(cells)
    return out


def test_every_sweep_cell_is_its_seeds_mean_and_sd(page):
    for name in ("sw", "sw8"):
        rows = json.loads((DATA / name / "results.json").read_text())
        section = page.split(f"## Table 1 / Table 2 analogue: `{name}`")[1].split("\n## ")[0]
        s = table1.summarise(rows)
        for (top, nodes), cell in s.cells.items():
            shown = _table_rows(section, top)[0]
            for k, m in enumerate(METRICS):
                vals = np.array([r["metrics"][m] for r in rows if r["topology"] == top and r["nodes"] == nodes])
                text = f"{vals.mean():.3f}" + (f" ± {vals.std(ddof=1):.3f} (n={len(vals)})" if len(vals) > 1 else "")
                assert shown[1 + k].strip("*") == text, (name, top, m)
        # its oracle rows, set apart, with the caption
        for oname, r in json.loads((DATA / name / "oracles.json").read_text()).items():
            assert _table_rows(section, f"*{oname}*")[0][1:] == [f"{r[m]:.3f}" for m in METRICS]
        assert "demonstrably used longer context" in section
        # under the command that made it, with commit, date and machine
        prov = json.loads((DATA / name / "provenance.json").read_text())
        assert prov[-1]["command"] in section and prov[-1]["commit"] in section
        assert prov[-1]["date"] in section and prov[-1]["machine"] in section
        for r in rows:
            assert _table_rows(section, r["name"])[0][-1] == f"{r['valid_metrics']['appearance_rmse']:.3f}"


def test_table3_rows_and_intervals_are_the_compare_file(page):
    doc = json.loads((DATA / "table3.json").read_text())
    section = page.split("## Table 3 analogue: `table3`")[1].split("\n## ")[0]
    for name, r in doc["systems"].items():
        shown = f"*{name}*" if r.get("oracle") else name
        assert _table_rows(section, shown)[0][1:] == [f"{r[m]:.3f}" for m in METRICS], name
    block = next(b for b in section.split("\n\n") if b.startswith("| system |"))
    shown_order = [line.split(" | ")[0][2:].strip("*") for line in block.splitlines()[2:]]
    assert shown_order == doc["order"]  # the order compare printed them in (the JSON keys are sorted)
    for iv in doc["intervals"]:
        row = _table_rows(section, f"{iv['a']} − {iv['b']}")[0]
        text = f"{iv['difference']:+.3f} [{iv['low']:+.3f}, {iv['high']:+.3f}]"
        assert row[1 + METRICS.index(iv["metric"])] == (f"**{text}**" if iv["excludes_zero"] else text)
    assert doc["provenance"]["command"] in section and doc["provenance"]["commit"] in section


def test_the_chosen_configuration_and_the_claims(page):
    sweeps = [R.load_source(p) for p in SOURCES[:2]]
    cands = R.candidates(sweeps)
    best = min(cands, key=lambda c: np.mean(c["valid"]))
    chosen = page.split("## Configuration chosen on the validation split")[1].split("\n## ")[0]
    assert f"**{best['topology']}-{best['nodes']} in `{best['sweep']}`**" in chosen
    assert f"validation {np.mean(best['valid']):.3f}" in chosen
    claims = page.split("## The paper's claims, on these runs")[1]
    for claim in ("FBB best at 4 nodes", "Three layers better than one or two", "4 nodes enough",
                  "ahead of HMM"):
        assert claim in claims
    assert re.search(r"FBB-4 \d+\.\d{3} ± \d+\.\d{3} \(n=3\)", claims)


def test_cli_writes_the_page(tmp_path, capsys):
    out = tmp_path / "results.md"
    assert main(["results", "build", *map(str, SOURCES), "-o", str(out), "--title", "Results"]) == 0
    text = out.read_text()
    assert "talkinghead results build" in text.splitlines()[2]
    body = lambda t: t.split("\n", 3)[3]  # noqa: E731 - everything after the generator line
    assert body(text) == body(R.build_page(SOURCES, "Results"))
    assert main(["results", "select", str(DATA / "sw"), str(DATA / "sw8"), "--topology", "FBB"]) == 0
    assert "chosen on validation appearance_rmse: FBB-" in capsys.readouterr().out


def test_a_source_that_is_neither_is_refused(tmp_path):
    from talkinghead.errors import FileFormatError

    bad = tmp_path / "x.json"
    bad.write_text("[]")
    with pytest.raises(FileFormatError, match="neither a sweep directory"):
        R.load_source(bad)
    shutil.copytree(DATA / "sw", tmp_path / "sw")
    (tmp_path / "sw" / "results.json").write_text("{not json")
    with pytest.raises(FileFormatError, match="not readable JSON"):
        R.load_source(tmp_path / "sw")
