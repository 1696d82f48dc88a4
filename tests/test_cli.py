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


def test_count_or_fraction_argument_type(capsys):
    from talkinghead._cliutil import count_or_fraction

    assert count_or_fraction("66") == 66 and isinstance(count_or_fraction("66"), int)
    assert count_or_fraction("0.99") == 0.99
    assert count_or_fraction("ALL") is None and count_or_fraction("none") is None
    with pytest.raises(SystemExit) as exc:  # argparse turns the ValueError into a usage error
        main(["train", "corpus", "-o", "run", "--n-shape", "many"])
    assert exc.value.code == 2
    assert "--n-shape" in capsys.readouterr().err


@pytest.mark.parametrize("argv, name", [
    (["corpus", "synth", "-o", "c", "--utterances", "0"], "--utterances"),
    (["corpus", "synth", "-o", "c", "--crf", "52"], "--crf"),
    (["train", "corpus", "-o", "run", "--epochs", "-1"], "--epochs"),
    (["demo", "--jobs", "0"], "--jobs"),
    (["labels", "x.lab", "--fps", "0"], "--fps"),
    (["corpus", "ingest", "v.mp4", "-o", "c", "--alignments", "a", "--landmarks", "l", "--time-scale", "-4"],
     "--time-scale"),
])
def test_out_of_range_counts_are_usage_errors(argv, name, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert name in err and "must be" in err and "Traceback" not in err


def test_a_directory_given_as_output_file_is_one_line_exit_2(tmp_path, capsys):
    lab = tmp_path / "a.lab"
    lab.write_text("0 1000000 sil\n1000000 3000000 aa\n")
    (tmp_path / "L.npy").mkdir()
    assert main(["labels", str(lab), "--npy", str(tmp_path / "L.npy")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"talkinghead: error: {tmp_path / 'L.npy'}: is a directory, expected a file name"
    assert sorted(tmp_path.iterdir()) == sorted([lab, tmp_path / "L.npy"])  # no temporary file left behind
