"""Every message a command-line user sees names options that exist on the command that shows it.

The test reads the source of every module (``ast``), takes the string literals of each ``raise``
and of each ``print`` / ``log.warning`` / ``log.error`` / ``warnings.warn`` call, and finds the
``--options`` they name.  Then:

* a module that registers commands (``talkinghead.cli.COMMANDS``, the benchmarks) may name only
  options of the commands it registers;
* a library module whose errors reach several commands (:data:`REACH`) may name only options that
  every one of those commands has (else the message must not name the option, and the command
  adds it: see ``talkinghead.render.cli`` for the background's landmarks);
* any other module may name only options that exist on some command.
"""

import argparse
import ast
import importlib
import re
from pathlib import Path

import talkinghead
from talkinghead.cli import BENCHMARKS, COMMANDS, build_parser

PACKAGE = Path(talkinghead.__file__).parent
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]+")
SHOWN_BY = {"print", "warning", "error", "warn", "exception"}

#: Library modules whose messages reach the user through several commands: each option they name
#: must exist on all of them.
REACH = {
    "labels/readers.py": ["labels", "corpus ingest"],
    "render/background.py": ["render"],
}


def _command_options(parser, prefix=()) -> dict[tuple, set]:
    """``{("corpus", "ingest"): {"--tier", ...}, ...}`` for every (sub)command of ``parser``."""
    out = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                path = (*prefix, name)
                out[path] = {s for a in sub._actions for s in a.option_strings}
                out.update(_command_options(sub, path))
    return out


def _registered(modname) -> set:
    """The options of the commands module ``modname`` registers (on a parser of its own)."""
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    mod = importlib.import_module(modname)
    if hasattr(mod, "register"):
        mod.register(sub)
    else:  # a benchmark
        mod.add_arguments(sub.add_parser("bench"))
    return {o for opts in _command_options(parser).values() for o in opts}


NAMED_COMMAND = re.compile(r"talkinghead ([a-z][\w-]*)(?: ([a-z][\w-]*))?")


def _messages(path: Path):
    """``(line, option, named)`` for each option named in a message of the module at ``path``;
    ``named``: the commands the same string names as ``talkinghead CMD [SUB]`` (an option may be
    one of theirs: "train the baseline with 'talkinghead baseline train --like RUN'")."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and node.exc is not None:
            target = node.exc
        elif isinstance(node, ast.Call):
            fn = node.func
            name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
            if name not in SHOWN_BY:
                continue
            target = node
        else:
            continue
        for sub in ast.walk(target):
            if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
                named = [tuple(x for x in m.groups() if x) for m in NAMED_COMMAND.finditer(sub.value)]
                for opt in OPTION.findall(sub.value):
                    yield sub.lineno, opt, named


def test_every_option_a_message_names_exists_on_its_command():
    commands = _command_options(build_parser())
    anywhere = {o for opts in commands.values() for o in opts}
    own = {m: _registered(m) for m in COMMANDS + list(BENCHMARKS.values())}
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        modname = "talkinghead." + rel[:-3].replace("/", ".")
        for line, opt, named in _messages(path):
            if any(opt in commands.get(c, set()) | commands.get(c[:1], set()) for c in named):
                continue  # an option of the command the message names
            if modname in own:
                ok, where = opt in own[modname], "the commands this module registers"
            elif rel in REACH:
                missing = [c for c in REACH[rel] if opt not in commands[tuple(c.split())]]
                ok, where = not missing, f"'{', '.join(missing)}'"
            else:
                ok, where = opt in anywhere, "any command"
            if not ok:
                bad.append(f"{rel}:{line}: {opt} is not an option of {where}")
    assert not bad, "\n".join(bad)


def test_the_walk_finds_the_messages_it_checks():
    found = {(p, o) for p in ("labels/readers.py", "corpus/staging.py")
             for _, o, _ in _messages(PACKAGE / p)}
    assert ("labels/readers.py", "--tier") in found and ("corpus/staging.py", "--overwrite") in found


def test_messages_name_no_python_spelling_for_command_line_users():
    """No "(x= in Python)" advice, no "pass format=" / "write_manifest" in what a user reads."""
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        for m in re.finditer(r"in Python\)|pass format=|rewrite it with write_manifest", text):
            bad.append(f"{path.relative_to(PACKAGE)}:{text[:m.start()].count(chr(10)) + 1}: {m.group()}")
    assert not bad, "\n".join(bad)
