"""talkinghead.system.rundir: reading run directories, and the model readers that packages above
the system register (an HMM run is read only once talkinghead.hmm is imported, and says so)."""

import json
import subprocess
import sys

import pytest

from talkinghead.errors import ModelFileError
from talkinghead.system import rundir

#: A fresh interpreter: load_run of an HMM run before talkinghead.hmm is imported, then the CLI.
_FRESH = """
import json, sys
from talkinghead.errors import ModelFileError
from talkinghead.system import load_run
assert "talkinghead.hmm" not in sys.modules
try:
    load_run(sys.argv[1])
except ModelFileError as exc:
    print("refused:", exc)
from talkinghead.cli import main
sys.exit(main(["evaluate", sys.argv[1], "--json", "--no-baselines", "--no-progress"]))
"""


def test_an_hmm_run_needs_its_reader_and_the_command_line_registers_it(hmm_runs):
    out = subprocess.run([sys.executable, "-c", _FRESH, str(hmm_runs / "hmm")], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    first, rest = out.stdout.split("\n", 1)
    assert first.startswith("refused:") and "import talkinghead.hmm" in first and "hmm.npz" in first
    rows = json.loads(rest)
    assert list(rows) == ["HMM-mono+MGE", "oracle", "oracle ±1 phone"] and rows["HMM-mono+MGE"]["appearance_rmse"] > 0


def test_a_registered_reader_reads_its_format_and_others_go_to_the_network_reader(hmm_runs, monkeypatch):
    import talkinghead.hmm.model  # noqa: F401  (registers its reader)

    model, aam = rundir.load_run(hmm_runs / "hmm")
    assert type(model).__name__ == "PhoneHMMs" and model.n_out == aam.n_appearance_
    calls = []
    monkeypatch.setitem(rundir._READERS, "talkinghead.hmm",
                        (lambda path: calls.append(path) or model, "talkinghead.hmm"))
    assert rundir.load_model(hmm_runs / "hmm" / "hmm.npz") is model and len(calls) == 1
    net = rundir.load_model(hmm_runs / "net" / "model.npz")  # a network file never reaches that reader
    assert len(calls) == 1 and net.net.config["topology"] == "FB"


def test_a_directory_without_one_finished_model_is_refused(hmm_runs, tmp_path):
    with pytest.raises(ModelFileError, match="no model.npz or hmm.npz"):
        rundir.load_run(tmp_path)
    both = tmp_path / "both"
    both.mkdir()
    for name in ("model.npz", "hmm.npz"):
        (both / name).write_bytes(b"")
    with pytest.raises(ModelFileError, match="both model.npz and hmm.npz"):
        rundir.load_run(both)
    (tmp_path / "afile").write_text("x")
    from talkinghead.errors import FileFormatError

    with pytest.raises(FileFormatError, match="not a directory"):
        rundir.output_dir(tmp_path / "afile")
