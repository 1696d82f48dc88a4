"""The import rule of DESIGN.md holds: read from the code's own imports with :mod:`ast`.

Every ``import`` and ``from ... import`` of talkinghead/ counts, at module level or inside a
function (a function-level import runs too, and a circle through one breaks the same way).
The floors come from the ``floors`` block of DESIGN.md, so the rule is written in one place.
"""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "talkinghead"
RULE = "see 'The import rule' in DESIGN.md"


def read_floors(text: str) -> dict[str, int]:
    """``{room: floor}`` from the ``text`` block after the ``<!-- floors`` comment of DESIGN.md."""
    m = re.search(r"<!-- floors.*?-->\s*```text\n(.*?)```", text, re.S)
    if not m:
        raise AssertionError("DESIGN.md has no '<!-- floors ... -->' block followed by a ```text block")
    floors = {}
    for line in m.group(1).splitlines():
        if line.strip():
            number, *rooms = line.split()
            for room in rooms:
                assert room not in floors, f"DESIGN.md puts {room} on two floors"
                floors[room] = int(number)
    return floors


def module_name(path: Path, root: Path = ROOT) -> str:
    """``talkinghead/hmm/model.py`` -> ``talkinghead.hmm.model``; a package's ``__init__.py`` is the package."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(test: ast.expr) -> bool:
    """``TYPE_CHECKING`` or ``typing.TYPE_CHECKING``: the condition of imports for annotations only."""
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` that can run: all but the body of an ``if TYPE_CHECKING:`` block
    (imports there serve annotations and never execute, so they close no circle)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def imports_of(path: Path, modules: set[str], root: Path = ROOT):
    """``(line, imported module)`` for every talkinghead import in ``path``, at any depth.

    ``from a.b import c`` imports ``a.b.c`` when that is a module, else ``a.b``; relative imports
    are resolved against the file's package."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "talkinghead":
                    yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "talkinghead":
                continue
            for alias in node.names:
                full = f"{target}.{alias.name}"
                yield node.lineno, full if full in modules else target


def room_of(module: str) -> str:
    """The room of a module: the first name after ``talkinghead.`` (``talkinghead`` itself for the package)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "talkinghead"


def is_module(path: Path, root: Path = ROOT) -> bool:
    """Whether ``path`` is importable as a module of the package: every folder from talkinghead/
    down to it holds an ``__init__.py`` (the .py files of ``talkinghead/data/`` are package data)."""
    return all((d / "__init__.py").exists() for d in path.parents if d != root and root in d.parents)


def import_graph(root: Path = ROOT) -> dict[str, list[tuple[str, int, str]]]:
    """``{module: [(file, line, imported module)]}`` over every module of talkinghead/ (:func:`is_module`)."""
    files = sorted(p for p in (root / "talkinghead").rglob("*.py") if is_module(p, root))
    modules = {module_name(p, root) for p in files}
    return {module_name(p, root): [(str(p.relative_to(root)), line, target)
                                    for line, target in imports_of(p, modules, root)] for p in files}


def rule_violations(graph, floors: dict[str, int]) -> list[str]:
    """One message per import against the rule of DESIGN.md, naming the file, line, both rooms and floors."""
    bad = []
    for module, edges in graph.items():
        here = room_of(module)
        if here not in floors:
            bad.append(f"{module}: the room {here!r} has no floor; add it to the floors block of DESIGN.md ({RULE})")
            continue
        for file, line, target in edges:
            there = room_of(target)
            if there == here:
                continue                                  # (1) its own package
            if there not in floors:
                bad.append(f"{file}:{line} imports {target}: the room {there!r} has no floor in DESIGN.md ({RULE})")
            elif floors[there] > floors[here]:
                bad.append(f"{file}:{line} imports {target}: {here} (floor {floors[here]}) may not import "
                           f"{there} (floor {floors[there]}), a floor above it; move the shared code down or turn "
                           f"the dependency round ({RULE})")
            elif floors[there] == floors[here] and floors[here] != 0:
                bad.append(f"{file}:{line} imports {target}: {here} and {there} share floor {floors[here]}, and "
                           f"rooms on one floor do not import each other ({RULE})")
    return bad


def cycles(graph) -> list[list[str]]:
    """The import circles among modules: strongly connected components of two or more modules,
    or one module that imports itself (Tarjan's algorithm, iterative)."""
    succ = {m: sorted({t for _, _, t in edges if t in graph}) for m, edges in graph.items()}
    index, low, on_stack, stack, found, counter = {}, {}, set(), [], [], [0]
    for start in sorted(succ):
        if start in index:
            continue
        work = [(start, iter(succ[start]))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(succ[w])))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1 or v in succ[v]:
                    found.append(sorted(comp))
    return found


def describe_cycle(graph, comp: list[str]) -> str:
    """The imports that close a circle, ``file:line imports module`` each."""
    inside = set(comp)
    lines = [f"{file}:{line} imports {t}" for m in comp for file, line, t in graph[m] if t in inside]
    return f"import circle among {', '.join(comp)}: " + "; ".join(sorted(set(lines))) + f" ({RULE})"


FLOORS = read_floors((ROOT / "DESIGN.md").read_text(encoding="utf-8"))
GRAPH = import_graph()


def test_every_import_follows_the_floors_of_design_md():
    bad = rule_violations(GRAPH, FLOORS)
    assert not bad, "imports against the layering rule:\n" + "\n".join(bad)


def test_there_is_no_import_circle():
    found = cycles(GRAPH)
    assert not found, "\n".join(describe_cycle(GRAPH, c) for c in found)


def test_the_graph_holds_function_level_imports():
    edges = {(m, t) for m, es in GRAPH.items() for _, _, t in es}
    assert ("talkinghead.hmm.model", "talkinghead.hmm.train") in edges        # inside PhoneHMMs.fit
    assert ("talkinghead.hmm.model", "talkinghead.system.rundir") in edges    # registers its reader
    assert len(GRAPH) > 80 and not any(m.startswith("talkinghead.data") for m in GRAPH)   # package data


def _tree(tmp_path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return tmp_path


@pytest.mark.parametrize("files,expect", [
    ({"talkinghead/__init__.py": "", "talkinghead/nn/__init__.py": "",
      "talkinghead/nn/x.py": "def f():\n    from talkinghead.system import train\n",
      "talkinghead/system/__init__.py": "def train(): pass\n"},
     f"talkinghead/nn/x.py:2 imports talkinghead.system: nn (floor {FLOORS['nn']}) may not import system "
     f"(floor {FLOORS['system']})"),
    ({"talkinghead/__init__.py": "", "talkinghead/hmm/__init__.py": "", "talkinghead/report/__init__.py": "",
      "talkinghead/experiments/__init__.py": "from ..report import page\n", "talkinghead/report/page.py": ""},
     f"experiments and report share floor {FLOORS['report']}"),
    ({"talkinghead/__init__.py": "", "talkinghead/newroom/__init__.py": "import talkinghead.errors\n",
      "talkinghead/errors.py": ""},
     "the room 'newroom' has no floor"),
])
def test_a_violation_is_reported_with_file_line_and_rule(tmp_path, files, expect):
    root = _tree(tmp_path, files)
    bad = rule_violations(import_graph(root), FLOORS)
    assert any(expect in b and "DESIGN.md" in b for b in bad), bad


def test_an_import_for_annotations_only_is_not_an_edge(tmp_path):
    root = _tree(tmp_path, {"talkinghead/__init__.py": "", "talkinghead/hmm/__init__.py": "",
                            "talkinghead/hmm/model.py": "def fit():\n    from talkinghead.hmm import train\n",
                            "talkinghead/hmm/train.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                                        "    from talkinghead.hmm.model import M\nelse:\n"
                                                        "    import talkinghead.errors\n"})
    graph = import_graph(root)
    assert [t for _, _, t in graph["talkinghead.hmm.train"]] == ["talkinghead.errors"] and cycles(graph) == []


def test_a_circle_through_a_function_level_import_is_found(tmp_path):
    root = _tree(tmp_path, {"talkinghead/__init__.py": "", "talkinghead/hmm/__init__.py": "",
                            "talkinghead/hmm/model.py": "from talkinghead.hmm.features import d\n",
                            "talkinghead/hmm/features.py": "def d():\n    from . import model\n"})
    graph = import_graph(root)
    found = cycles(graph)
    assert found == [["talkinghead.hmm.features", "talkinghead.hmm.model"]]
    msg = describe_cycle(graph, found[0])
    assert "talkinghead/hmm/features.py:2 imports talkinghead.hmm.model" in msg
    assert "talkinghead/hmm/model.py:1 imports talkinghead.hmm.features" in msg
    assert cycles(import_graph(_tree(tmp_path / "ok", {"talkinghead/__init__.py": "",
                                                       "talkinghead/a.py": "import talkinghead.b\n",
                                                       "talkinghead/b.py": ""}))) == []
