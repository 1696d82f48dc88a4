"""The docs stay true to the code: every code excerpt in docs/*.md still appears in its source file
(line by line, in order); every equation of talkinghead/nn/reference.py (the tag on its line) is
typeset in docs/nn.md with that tag and shown beside it by a ``literalinclude`` of the reference
whose range (``:start-at:`` ... ``:end-at:``, or ``:pyobject:``) holds the tagged line."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md"))
EXCERPT = re.compile(r"<!-- excerpt: (\S+) -->\n```python\n(.*?)\n```", re.S)
INCLUDE = re.compile(r"^```\{literalinclude\} \.\./talkinghead/nn/reference\.py\n((?::\S+:.*\n)*)```", re.M)
OPTION = re.compile(r"^:(\S+):\s*(.*)$", re.M)


def excerpts():
    for doc in DOCS:
        for m in EXCERPT.finditer(doc.read_text()):
            yield pytest.param(m.group(1), m.group(2), id=f"{doc.name}:{m.group(1)}:{m.start()}")


def missing_lines(source: str, excerpt: str) -> list[str]:
    """The lines of ``excerpt`` (stripped; ``...`` skipped) not found in ``source`` in order."""
    lines = [line.strip() for line in source.splitlines()]
    pos, missing = 0, []
    for want in (line.strip() for line in excerpt.splitlines()):
        if want in ("", "..."):
            continue
        try:
            pos = lines.index(want, pos) + 1
        except ValueError:
            missing.append(want)
    return missing


def test_docs_have_excerpts():
    assert len(list(excerpts())) >= 5          # the nn.md kernel excerpts at least


@pytest.mark.parametrize("path,excerpt", list(excerpts()))
def test_excerpt_appears_in_source(path, excerpt):
    missing = missing_lines((ROOT / path).read_text(), excerpt)
    assert not missing, f"docs excerpt lines no longer in {path} (in this order): {missing}"


def test_missing_lines_catches_a_changed_or_reordered_line():
    src = "a = 1\nb = 2\nc = 3\n"
    assert missing_lines(src, "a = 1\n...\nc = 3") == []
    assert missing_lines(src, "a = 1\nb = 3") == ["b = 3"]
    assert missing_lines(src, "c = 3\na = 1") == ["a = 1"]


def test_python_blocks_in_the_optimised_layout_are_all_checked_excerpts():
    text = (ROOT / "docs" / "nn.md").read_text()
    section = text[text.index("## The optimised layout"):text.index("## Gradient check")]
    assert section.count("```python") == section.count("<!-- excerpt: ")


def _label_lines():
    labels = {}
    for n, line in enumerate((ROOT / "talkinghead" / "nn" / "reference.py").read_text().splitlines(), 1):
        for m in re.finditer(r"\((?:L|B|G)\d\)|Eq\. \d+", line.split("#", 1)[1] if "#" in line else ""):
            labels.setdefault(m.group(0), set()).add(n)
    return labels


def included_lines(doc: str, source: str) -> set[int]:
    """The 1-based lines of ``source`` that the doc's literalincludes of reference.py show (the
    first line containing ``:start-at:`` through the first one after it containing ``:end-at:``,
    or the whole ``:pyobject:`` function), as Sphinx reads those options."""
    lines = source.splitlines()
    shown = set()
    for block in INCLUDE.finditer(doc):
        opts = {k: v.strip().strip('"') for k, v in OPTION.findall(block.group(1))}
        assert "lineno-match" in opts, "a literalinclude of the reference without :lineno-match:"
        if "pyobject" in opts:
            start = next(i for i, ln in enumerate(lines) if ln.startswith(f"def {opts['pyobject']}("))
            end = next((i for i in range(start + 1, len(lines)) if lines[i] and not lines[i][0].isspace()), len(lines))
        else:
            start = next(i for i, ln in enumerate(lines) if opts["start-at"] in ln)
            end = next(i for i in range(start, len(lines)) if opts["end-at"] in lines[i]) + 1
        shown.update(range(start + 1, end + 1))
    return shown


def test_included_lines_follows_the_options():
    src = "a = 1  # (L1)\nb = 2\nc = 3  # (L2)\n\ndef f(x):\n    return x\n\ny = 4\n"
    doc = ("```{literalinclude} ../talkinghead/nn/reference.py\n:start-at: \"b = 2\"\n:end-at: c = 3\n:lineno-match:\n```\n"
           "```{literalinclude} ../talkinghead/nn/reference.py\n:pyobject: f\n:lineno-match:\n```\n")
    assert included_lines(doc, src) == {2, 3, 5, 6, 7}


def test_every_equation_is_typeset_and_shown_with_its_line_of_the_reference():
    labels = _label_lines()
    expected = ({f"(L{i})" for i in range(1, 8)} | {f"(B{i})" for i in range(1, 10)} | {f"(G{i})" for i in range(1, 6)}
                | {f"Eq. {i}" for i in range(10, 16)})
    assert set(labels) == expected
    doc = (ROOT / "docs" / "nn.md").read_text()
    shown = included_lines(doc, (ROOT / "talkinghead" / "nn" / "reference.py").read_text())
    for label, lines in sorted(labels.items()):
        tag = label.strip("()").replace("Eq. ", "")
        assert f"\\tag{{{tag}}}" in doc, f"{label} is not typeset in docs/nn.md (no \\tag{{{tag}}})"
        assert lines & shown, f"{label} (reference.py lines {sorted(lines)}) is in no literalinclude of docs/nn.md"


def test_the_docs_build_stops_clearly_without_mathjax(monkeypatch):
    """docs/conf.py serves MathJax from the site; with no MathJax 2.7 to copy, setup() stops the
    build with one message saying how to install it (not a page of raw TeX)."""
    errors = pytest.importorskip("sphinx.errors")
    monkeypatch.delenv("TALKINGHEAD_MATHJAX", raising=False)
    conf = ROOT / "docs" / "conf.py"
    src = conf.read_text().replace('"/usr/share/javascript/mathjax"', '"/nonexistent/mathjax"')
    src = src.replace("\n_copy_notebooks()\n", "\n")                 # no side effects on docs/
    assert "/nonexistent/mathjax" in src
    namespace = {"__file__": str(conf)}
    exec(compile(src, str(conf), "exec"), namespace)
    with pytest.raises(errors.ConfigError, match="apt-get install libjs-mathjax"):
        namespace["setup"](None)
