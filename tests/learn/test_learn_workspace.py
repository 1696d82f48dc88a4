"""talkinghead.learn.workspace: the student's copy without solutions, the instructor's with them,
loading a student's file, and its errors."""

import pytest

from talkinghead.errors import ExerciseError
from talkinghead.learn import grader as G
from talkinghead.learn.workspace import FILENAME, load_module, template_text, write_workspace


def test_student_copy_has_no_solutions_and_instructor_copy_no_markers():
    student, solutions = template_text(False), template_text(True)
    assert "SOLUTION" not in student and "SOLUTION" not in solutions
    assert "dc_prev = (1 - m) * dc + dc_new * f" in solutions and "dc_new * f" not in student
    n_functions = sum(len(e.functions) for e in G.EXERCISES.values()) - 1   # lstm_step_forward counted twice
    assert student.count('raise NotImplementedError("your code here")') == n_functions == 12


def test_write_then_load_then_grade(tmp_path):
    path = write_workspace(tmp_path / "ws")
    assert path == tmp_path / "ws" / FILENAME
    with pytest.raises(ExerciseError, match="exists already"):
        write_workspace(tmp_path / "ws")
    assert not G.grade(load_module(path), "momentum").passed
    write_workspace(tmp_path / "ws", solutions=True, overwrite=True)
    assert G.grade(load_module(path), "momentum").passed      # the file as it is now, not a cached module


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(ExerciseError, match="no such exercise file"):
        load_module(tmp_path / "missing.py")
    bad = tmp_path / "bad.py"
    bad.write_text("import numpy as np\n\ndef f(:\n")
    with pytest.raises(ExerciseError, match=r"bad\.py, line 3: syntax error"):
        load_module(bad)
    bad.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ExerciseError, match=r"bad\.py does not import: RuntimeError: boom"):
        load_module(bad)
