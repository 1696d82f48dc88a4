"""The docs stay true to the code: every code excerpt in docs/*.md still appears in its source file
(line by line, in order), and every equation row of docs/nn.md links to the line of
talkinghead/nn/reference.py that carries its label."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md"))
EXCERPT = re.compile(r"<!-- excerpt: (\S+) -->\n```python\n(.*?)\n```", re.S)
ROW = re.compile(r"^\| (\((?:L|B|G)\d\)|Eq\. \d+) \|.*\[reference\.py#L(\d+)\]\(\.\./talkinghead/nn/reference\.py#L(\d+)\) \|$",
                 re.M)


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
        m = re.search(r"# (\((?:L|B|G)\d\)|Eq\. \d+)", line)
        if m:
            labels.setdefault(m.group(1), n)           # an equation's first line
    return labels


def test_every_equation_row_links_to_its_line_of_the_reference():
    labels = _label_lines()
    rows = {m.group(1): (int(m.group(2)), int(m.group(3))) for m in ROW.finditer((ROOT / "docs" / "nn.md").read_text())}
    expected = ({f"(L{i})" for i in range(1, 8)} | {f"(B{i})" for i in range(1, 10)} | {f"(G{i})" for i in range(1, 6)}
                | {f"Eq. {i}" for i in range(10, 16)})
    assert set(rows) == expected == set(labels)
    for label, (shown, target) in rows.items():
        assert shown == target == labels[label], f"{label}: docs link line {target}, reference.py has it on {labels[label]}"
