"""``talkinghead learn``: start, check (a student's file, the solutions), list, and a bug hunt
played through the command line, with exit codes."""

from talkinghead.cli import main
from talkinghead.learn import hunt


def test_start_and_check(tmp_path, capsys):
    assert main(["learn", "start", str(tmp_path)]) == 0
    f = tmp_path / "lstm_exercises.py"
    assert main(["learn", "check", "momentum", "--file", str(f)]) == 1
    out = capsys.readouterr().out
    assert "not done yet: momentum_step still raises NotImplementedError" in out and "0 of 1 exercises passed" in out
    assert main(["learn", "check", "--solutions", "momentum", "dense_sse"]) == 0
    assert "2 of 2 exercises passed" in capsys.readouterr().out
    assert main(["learn", "start", str(tmp_path)]) == 2                       # refuses to overwrite
    assert "exists already" in capsys.readouterr().err
    assert main(["learn", "start", "--solutions", "--force", str(tmp_path)]) == 0
    assert main(["learn", "check", "step_forward", "--file", str(f)]) == 0
    assert main(["learn", "check", "nope", "--file", str(f)]) == 2
    assert "unknown exercise 'nope'" in capsys.readouterr().err
    assert main(["learn", "check", "--file", str(tmp_path / "missing.py")]) == 2
    assert main(["learn", "list"]) == 0
    assert "step_backward" in capsys.readouterr().out


def test_hunt_through_the_cli(tmp_path, capsys):
    d = str(tmp_path / "h")
    assert main(["learn", "hunt", "start", d, "--seed", "0"]) == 0
    assert "seed 0" in capsys.readouterr().out
    assert main(["learn", "hunt", "answer", d, "1"]) == 1
    assert "keep looking" in capsys.readouterr().out
    m = hunt.mutation_for_seed(0)
    line = next(i for i, t in enumerate((tmp_path / "h" / "reference.py").read_text().splitlines(), 1)
                if m.bad.strip() in t)
    assert main(["learn", "hunt", "answer", d, str(line)]) == 0
    assert "right: line" in capsys.readouterr().out
    assert main(["learn", "hunt", "status", d]) == 0
    assert "round 1: seed 0, solved" in capsys.readouterr().out
    assert main(["learn", "hunt", "next", d, "--seed", "3"]) == 0
    assert "round 2: planted a new bug" in capsys.readouterr().out
    assert main(["learn", "hunt", "next", d]) == 2                            # round 2 is still open
    assert "round 2 is still open" in capsys.readouterr().err
    assert main(["learn", "hunt", "reveal", d]) == 0
    capsys.readouterr()
    assert main(["learn", "hunt", "status", d]) == 0
    out = capsys.readouterr().out
    assert "round 2: seed 3, revealed" in out and "total 75 of 200 over 2 rounds" in out
