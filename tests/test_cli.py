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


def test_console_script_is_run():
    """The installed ``talkinghead`` executable is :func:`talkinghead.cli.run`, as is ``python -m``."""
    import configparser
    from pathlib import Path

    cfg = configparser.ConfigParser()
    cfg.read(Path(__file__).resolve().parents[1] / "setup.cfg")
    assert cfg["options.entry_points"]["console_scripts"].strip() == "talkinghead = talkinghead.cli:run"


_RUN_SCRIPT = """
import atexit, sys
import talkinghead.cli as cli

class Finalised:                       # the interpreter's finalisation calls this
    def __del__(self):
        sys.stderr.write("finalised\\n")

def main(argv=None):                   # a command that printed, then met Ctrl-C (cli.main's ending)
    print("partial line, not yet flushed", end="")    # block-buffered: stdout is a pipe
    if sys.argv[1] == "interrupt":
        print("talkinghead: interrupted", file=sys.stderr)
        return 130
    return 0

atexit.register(lambda: sys.stderr.write("exit handler ran\\n"))
keep = Finalised()
cli.main = main
cli.run()
"""


@pytest.mark.parametrize("how, status, stderr", [
    ("interrupt", 130, ["talkinghead: interrupted", "exit handler ran"]),
    ("finish", 0, ["exit handler ran", "finalised"]),   # the control: a normal exit finalises
])
def test_run_after_ctrl_c_exits_130_at_once_with_output_flushed_and_exit_handlers_run(how, status, stderr):
    """After Ctrl-C, :func:`run` flushes what was printed, runs the exit handlers (which end
    what multiprocessing started) and leaves without the interpreter's finalisation, which
    took 1-4 s on a loaded machine (issue 13.2: Ctrl-C stops within 2 s)."""
    out = subprocess.run([sys.executable, "-c", _RUN_SCRIPT, how], capture_output=True, text=True, timeout=60)
    assert out.returncode == status
    assert out.stdout == "partial line, not yet flushed"
    assert out.stderr.splitlines() == stderr


def test_run_exits_with_mains_status(monkeypatch):
    import talkinghead.cli as cli

    monkeypatch.setattr(cli, "main", lambda: 2)
    with pytest.raises(SystemExit) as exc:
        cli.run()
    assert exc.value.code == 2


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


# ----------------------------------------------------------------------------- every number (issue 13.10)

@pytest.fixture(scope="module")
def parser():
    return build_parser()


def _options(parser, path=()):
    """``(command path, action)`` of every option of every (sub)command under ``parser``."""
    import argparse

    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _options(sub, path + (name,))
        elif a.option_strings:
            yield path, a


def _numeric_options():
    out = []
    for path, a in _options(build_parser()):
        if a.type is None or not callable(a.type):
            continue
        try:
            value = a.type("3")
        except Exception:  # noqa: BLE001 - not a numeric type (a path, a SYM=PHONE item...)
            continue
        if isinstance(value, (int, float)):
            out.append((path, a))
    return out


def test_no_option_takes_a_bare_int_or_float():
    """Every number goes through a checked type (_cliutil.int_range, float_range, ...)."""
    bare = [(" ".join(p), a.option_strings[0]) for p, a in _options(build_parser()) if a.type in (int, float)]
    assert bare == []


@pytest.mark.parametrize("path, opt", sorted({(p, a.option_strings[-1]) for p, a in _numeric_options()}))
@pytest.mark.parametrize("bad", ["nan", "inf", "-5", "-0.5", "abc"])
def test_every_bad_number_of_every_command_is_a_one_line_usage_error(path, opt, bad, capsys, parser):
    with pytest.raises(SystemExit) as exc:
        parser.parse_args([*path, opt, bad])  # what main() does first
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"talkinghead {' '.join(path)}: error: argument ") and opt in last.split(":")[2]


@pytest.mark.parametrize("argv, name", [
    (["corpus", "synth", "-o", "c", "--utterances", "100000"], "--utterances"),
    (["aam", "build", "--frames", "v", "--landmarks", "l", "-o", "a.npz", "--sample", "-5"], "--sample"),
    (["labels", "x.lab", "--fps", "1e9"], "--fps"),
    (["render", "--aam", "a", "--params", "p", "--background", "b", "-o", "o.mp4", "--crf", "52"], "--crf"),
    (["aam", "show", "m.npz", "-o", "x.png", "--modes", "0"], "--modes"),
    (["aam", "show", "m.npz", "-o", "x.png", "--sd", "-2"], "--sd"),
    (["train", "c", "-o", "r", "--n-shape", "-3"], "--n-shape"),
    (["train", "c", "-o", "r", "--n-texture", "1.5"], "--n-texture"),
    (["train", "c", "-o", "r", "--momentum", "1"], "--momentum"),
    (["demo", "--utterances", "594"], "--utterances"),
])
def test_the_issues_bad_numbers_are_usage_errors(argv, name, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {name}" in err and "Traceback" not in err


def test_corpus_synth_with_ten_thousand_jobs_finishes(tmp_path, capsys):
    assert main(["corpus", "synth", "-o", str(tmp_path / "c"), "--utterances", "2", "--jobs", "10000",
                 "--no-festival"]) == 0
    assert "wrote 2 utterances" in capsys.readouterr().out


def test_memory_error_is_one_line_exit_2(monkeypatch, capsys):
    import talkinghead.labels.cli as labels_cli

    def huge(args):
        raise MemoryError("Unable to allocate 298. GiB for an array with shape (400000, 100000)")

    monkeypatch.setattr(labels_cli, "run", huge)
    assert main(["labels", "x.lab"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "out of memory" in err and "298. GiB" in err
    assert "--max-seconds" in err and "--hidden" not in err  # only options the command has


def test_no_libav_noise_before_our_error(tmp_path):
    """Issue 13.11: OpenCV's FFmpeg backend prints "[mov,mp4,...] moov atom not found" by itself."""
    from pathlib import Path

    bad = tmp_path / "bad.mp4"
    bad.write_text("not a video")
    lm = Path(__file__).resolve().parent / "data" / "faces" / "grid" / "bbaf2n"
    out = subprocess.run([sys.executable, "-m", "talkinghead", "aam", "build", "--frames", str(bad), "--landmarks",
                          str(lm), "-o", str(tmp_path / "a.npz")], capture_output=True, text=True)
    assert out.returncode == 2
    assert f"talkinghead: error: {bad}: cannot open video" in out.stderr
    assert "moov atom" not in out.stderr and "[mov," not in out.stderr


# ----------------------------------------------------------------------------- help (issue 13.12)

def _parsers(parser, path=()):
    import argparse

    yield path, parser
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _parsers(sub, path + (name,))


def _examples(text):
    lines = text.rstrip("\n").splitlines()
    tail = []
    while lines and lines[-1].startswith("  talkinghead"):
        tail.insert(0, lines.pop().strip())
    return tail, (lines[-1] if lines else "")


@pytest.mark.parametrize("path", [p for p, _ in _parsers(build_parser())], ids=lambda p: " ".join(p) or "top")
def test_every_help_ends_with_one_or_two_examples_that_parse(path, parser, capsys):
    import shlex

    with pytest.raises(SystemExit):
        parser.parse_args([*path, "--help"])
    tail, before = _examples(capsys.readouterr().out)
    assert 1 <= len(tail) <= 2 and before in ("example:", "examples:"), tail
    for line in tail:
        argv = shlex.split(line)[1:]
        assert tuple(argv[:len(path)]) == path, line  # an example of this very command
        parser.parse_args(argv)  # and a valid command line


def test_every_option_and_argument_has_help_text(parser):
    import argparse

    missing = [(" ".join(p), a.option_strings[0] if a.option_strings else a.dest)
               for p, sub in _parsers(parser) for a in sub._actions
               if not isinstance(a, argparse._SubParsersAction) and not a.help]
    assert missing == []


LONG_COMMANDS = [("corpus", "synth"), ("corpus", "ingest"), ("train",), ("evaluate",), ("synthesize",), ("render",),
                 ("demo",), ("aam", "build"), ("abtest", "make"), ("sweep",), ("experiments", "sweep"),
                 ("compare",), ("report",), ("baseline", "train")]


def test_every_long_command_has_no_progress(parser):
    found = {p: sub for p, sub in _parsers(parser)}
    checked = 0
    for path in LONG_COMMANDS:
        if path not in found:  # sweep: added by another change
            continue
        opts = {o for a in found[path]._actions for o in a.option_strings}
        assert "--no-progress" in opts, path
        checked += 1
    assert checked >= 8


def test_top_level_help_names_every_subcommand_as_spelled(parser, capsys):
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    out = capsys.readouterr().out
    for path, sub in _parsers(parser):
        if len(path) != 1:
            continue
        names = [n for p, _ in _parsers(sub) for n in p[-1:] if len(p) == 1]
        import re

        entry = re.search(rf"^    {path[0]} +(.*?)(?=^    \S|^\S|\Z)", out, re.M | re.S).group(1)
        words = re.findall(r"[a-z][a-z-]*", entry)
        for n in names:
            assert n in words, (path, n, entry)
