"""The student's exercise file: the template with its solutions cut out, written to a directory,
and loaded back as a module for the grader.

The template (``talkinghead/data/learn/lstm_exercises.py``) holds every exercise with its
solution between ``### BEGIN SOLUTION`` and ``### END SOLUTION`` (nbgrader's markers).  The
student's copy has each such block replaced by ``raise NotImplementedError(...)``; the
instructor's copy (``solutions=True``) keeps the solutions and drops the markers.
"""

from __future__ import annotations

import importlib.util
import itertools
import re
import sys
from pathlib import Path

from talkinghead.errors import ExerciseError
from talkinghead.fileio import atomic_write

__all__ = ["TEMPLATE", "FILENAME", "template_text", "write_workspace", "load_module", "solutions_module"]

#: The exercise template shipped with the package.
TEMPLATE = Path(__file__).resolve().parents[1] / "data" / "learn" / "lstm_exercises.py"
#: The name of the student's file in a directory made by ``talkinghead learn start``.
FILENAME = "lstm_exercises.py"

_BLOCK = re.compile(r"^(?P<indent>[ \t]*)### BEGIN SOLUTION\n(?P<body>.*?)^[ \t]*### END SOLUTION\n", re.M | re.S)
_counter = itertools.count()


def template_text(solutions: bool = False) -> str:
    """The exercise file: with ``solutions`` the instructor's (solutions kept, markers removed),
    otherwise the student's (each solution replaced by ``raise NotImplementedError``)."""
    text = TEMPLATE.read_text(encoding="utf-8")

    def cut(m: re.Match) -> str:
        if solutions:
            return m.group("body")
        return f'{m.group("indent")}raise NotImplementedError("your code here")\n'

    return _BLOCK.sub(cut, text)


def write_workspace(directory, solutions: bool = False, overwrite: bool = False) -> Path:
    """Write the exercise file into ``directory`` (created if needed) and return its path.
    Refuses to overwrite a student's work unless ``overwrite``."""
    directory = Path(directory)
    path = directory / FILENAME
    if path.exists() and not overwrite:
        raise ExerciseError(f"{path} exists already (your work?); pass --force to overwrite it")
    directory.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w") as fh:
        fh.write(template_text(solutions))
    return path


def load_module(path):
    """Import the Python file ``path`` as a fresh module (not kept in :data:`sys.modules`), so
    the grader runs the student's current code.  A missing file or one that does not import is
    an :class:`ExerciseError` naming the file (and the line, for a syntax error)."""
    path = Path(path)
    if not path.is_file():
        raise ExerciseError(f"{path}: no such exercise file (make one with: talkinghead learn start DIR)")
    name = f"_talkinghead_exercises_{next(_counter)}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module            # dataclasses and pickling look a module up by its name
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        raise ExerciseError(f"{path}, line {exc.lineno}: syntax error: {exc.msg}") from exc
    except Exception as exc:              # the student's code may raise anything at import
        raise ExerciseError(f"{path} does not import: {type(exc).__name__}: {exc}") from exc
    finally:
        sys.modules.pop(name, None)
    return module


def solutions_module():
    """The instructor's solutions, as a module (what ``--solutions`` grades)."""
    namespace = {"__name__": "talkinghead_exercise_solutions"}
    exec(compile(template_text(solutions=True), str(TEMPLATE), "exec"), namespace)
    module = type(sys)("talkinghead_exercise_solutions")
    module.__dict__.update(namespace)
    return module
