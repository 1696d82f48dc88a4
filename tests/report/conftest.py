"""Shared fixture of the report tests: ``talkinghead demo --quick`` at its smallest (8 utterances,
FBB-8, 2 epochs, no Festival), which writes a corpus, a run, metrics.json, demo.mp4 and report.html.

It is not the session fixture ``demo_dir`` of tests/conftest.py: that one has Festival audio, and the
report of a run with audio has a lip-sync section, which these tests do not count on."""

import pytest

from talkinghead.cli import main


@pytest.fixture(scope="session")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report-demo")
    args = ["demo", "-o", str(out), "--quick", "--utterances", "8", "--epochs", "2", "--hidden", "8",
            "--no-progress", "--no-festival", "--jobs", "2"]
    assert main(args) == 0
    return out
