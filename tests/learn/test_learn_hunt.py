"""talkinghead.learn.hunt and .mutations: every planted bug is caught by the hunt's report, the
unmutated copy passes it, a seed plants the same bug, answers and hints are scored."""

import json

import pytest

from talkinghead.errors import ExerciseError
from talkinghead.learn import hunt
from talkinghead.learn.mutations import REFERENCE_MUTATIONS, mutated_line, reference_source


def _seed_for(name):
    return next(s for s in range(10_000) if hunt.mutation_for_seed(s).name == name)


def test_every_mutation_applies_once_and_every_seed_draws_one():
    src = reference_source()
    for m in REFERENCE_MUTATIONS:
        assert src.count(m.good) == 1, m.name
        assert m.function in src[: src.index(m.good)].rsplit("\ndef ", 1)[-1].split("(")[0], m.name
    assert {hunt.mutation_for_seed(s).name for s in range(200)} == {m.name for m in REFERENCE_MUTATIONS}


def test_the_unmutated_reference_passes_the_report(tmp_path):
    hunt.start(tmp_path, seed=0)
    (tmp_path / "reference.py").write_text(reference_source())      # the student fixed it
    text = hunt.report(tmp_path)
    assert "WRONG" not in text and "DIFFERENT" not in text
    assert text.count("all ok") == 3


@pytest.mark.parametrize("mutation", REFERENCE_MUTATIONS, ids=[m.name for m in REFERENCE_MUTATIONS])
def test_the_report_catches_every_planted_bug(tmp_path, mutation):
    hunt.start(tmp_path, seed=_seed_for(mutation.name))
    planted = (tmp_path / "reference.py").read_text()
    assert mutation.bad.strip() in planted.splitlines()[mutated_line(reference_source(), mutation) - 1]
    text = hunt.report(tmp_path)
    assert "WRONG" in text or "DIFFERENT" in text, text


def test_the_same_seed_plants_the_same_bug(tmp_path):
    hunt.start(tmp_path / "a", seed=1234)
    hunt.start(tmp_path / "b", seed=1234)
    assert (tmp_path / "a" / "reference.py").read_text() == (tmp_path / "b" / "reference.py").read_text()
    state = hunt.start(tmp_path / "c")                               # no seed: a fresh one, recorded
    assert json.loads((tmp_path / "c" / "hunt.json").read_text())["rounds"][0]["seed"] == state["seed"]


def test_answers_hints_and_score(tmp_path):
    seed = _seed_for("forget_path")
    hunt.start(tmp_path, seed=seed)
    with pytest.raises(ExerciseError, match="a hunt is going on there"):
        hunt.start(tmp_path, seed=seed)
    line = next(i for i, text in enumerate((tmp_path / "reference.py").read_text().splitlines(), 1)
                if text.strip().startswith("dc_prev = "))
    right, text = hunt.answer(tmp_path, line - 1)
    assert not right and "score now 75" in text
    assert "lstm_step_backward" in hunt.hint(tmp_path)               # -20
    assert "B8" in hunt.hint(tmp_path)                               # -20
    right, text = hunt.answer(tmp_path, line)
    assert right and text.endswith("score 35; total 35 of 100 over 1 round") and "forget gate" in text
    assert hunt.status(tmp_path)["status"] == "solved"
    right, text = hunt.answer(tmp_path, line + 1)                    # over: nothing changes
    assert "this round is over" in text and hunt.status(tmp_path)["score"] == 35


def test_giving_up_scores_zero(tmp_path):
    hunt.start(tmp_path, seed=_seed_for("bias_mean"))
    assert "db = dz.mean(axis=0)" in hunt.reveal(tmp_path)
    assert hunt.status(tmp_path)["score"] == 0


def test_a_damaged_state_file_is_named(tmp_path):
    with pytest.raises(ExerciseError, match="no bug hunt here"):
        hunt.report(tmp_path)
    (tmp_path / "hunt.json").write_text("{not json")
    with pytest.raises(ExerciseError, match=r"hunt\.json, line 1: not valid JSON"):
        hunt.status(tmp_path)


def _solve(directory):
    """Answer the current round right: the line where the planted copy differs from the reference."""
    planted = (directory / "reference.py").read_text().splitlines()
    line = next(i for i, (a, b) in enumerate(zip(planted, reference_source().splitlines()), 1) if a != b)
    return hunt.answer(directory, line)


def test_rounds_keep_a_running_score(tmp_path):
    hunt.start(tmp_path, seed=5)
    with pytest.raises(ExerciseError, match="round 1 is still open"):
        hunt.next_round(tmp_path)
    hunt.answer(tmp_path, 1)                                         # round 1: one wrong answer, 75
    assert _solve(tmp_path)[0]
    second = hunt.next_round(tmp_path)                               # round 2: a new bug, given up
    assert second["seed"] != 5 and second["status"] == "open"
    assert hunt.mutation_for_seed(second["seed"]).name != hunt.mutation_for_seed(5).name
    assert hunt.status(tmp_path)["round"] == 2
    hunt.reveal(tmp_path)
    hunt.next_round(tmp_path, seed=_seed_for("bias_mean"))           # round 3: a chosen bug, 2 hints
    assert "db = dz.mean(axis=0)" in (tmp_path / "reference.py").read_text()
    hunt.hint(tmp_path), hunt.hint(tmp_path)
    right, text = _solve(tmp_path)
    assert right and "total 135 of 300 over 3 rounds" in text
    s = hunt.status(tmp_path)
    assert [(r["round"], r["status"], r["score"]) for r in s["rounds"]] == [
        (1, "solved", 75), (2, "revealed", 0), (3, "solved", 60)]
    assert s["total"] == 135 and s["score"] == 60


def test_the_rounds_of_a_seeded_game_replay_and_avoid_repeats(tmp_path):
    seeds = {}
    for name in ("a", "b"):
        hunt.start(tmp_path / name, seed=11)
        for _ in range(3):
            hunt.reveal(tmp_path / name)
            hunt.next_round(tmp_path / name)
        seeds[name] = [r["seed"] for r in hunt.status(tmp_path / name)["rounds"]]
    assert seeds["a"] == seeds["b"]
    assert len({hunt.mutation_for_seed(s).name for s in seeds["a"]}) == 4


def test_a_one_round_file_of_version_1_still_loads(tmp_path):
    hunt.start(tmp_path, seed=0)
    (tmp_path / "hunt.json").write_text(json.dumps({"format": hunt.FORMAT, "version": 1, "seed": 0,
                                                    "status": "solved", "wrong": [3], "hints": 0}))
    s = hunt.status(tmp_path)
    assert s["total"] == 75 and len(s["rounds"]) == 1
    hunt.next_round(tmp_path)
    assert json.loads((tmp_path / "hunt.json").read_text())["version"] == 2
    (tmp_path / "hunt.json").write_text(json.dumps({"format": hunt.FORMAT, "version": 2, "rounds": [{"seed": 1}]}))
    with pytest.raises(ExerciseError, match="round 1 is damaged"):
        hunt.status(tmp_path)
