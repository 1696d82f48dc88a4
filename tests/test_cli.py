import subprocess
import sys

import pytest

import talkinghead
from talkinghead.cli import build_parser, main


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"talkinghead {talkinghead.__version__}"


def test_help_lists_every_registered_command(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    parser = build_parser()
    sub = [a for a in parser._actions if a.dest == "command"][0]
    for name in sub.choices:
        assert name in out


def test_console_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "talkinghead", "--version"], capture_output=True, text=True)
    assert out.returncode == 0
    assert out.stdout.startswith("talkinghead ")
