"""The docs and the tests speak of the project, not of its history: no "session 5", "this
sitting", "other engineers", "we measured".  A number carries its command, commit, date and
machine instead (DESIGN.md, "Conventions").

A word on the list that is right in its place (a pytest session fixture, a recording session,
``start_new_session``) is allowed by the exact phrase in :data:`ALLOWED`; add such a phrase there
rather than shortening the list."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Narrative of who measured what when, as case-insensitive patterns.
WORDS = [
    r"\bsessions?\b",
    r"\bsittings?\b",
    r"\bengineers\b|\bother engineer\b",   # "a careful engineer would check" is a role, not a history
    r"\bagents?\b",
    r"\bcoordinator\b",
    r"\bthe brief\b",
    r"\bclosing note\b",
    r"\bthis time\b",
    r"\b(we|I) (measured|ran|saw|found)\b",
    r"\btoday('s)?\b",
    r"\byesterday\b",
]
#: Phrases in which a word of the list means something else (checked case-insensitively).
ALLOWED = [
    'scope="session"',          # pytest's fixture scope
    "session fixture",          # a fixture of that scope
    "test session",             # the run of pytest itself
    "start_new_session",        # subprocess.Popen's argument
    "its own session",          # a POSIX process session (setsid)
    "recording session",        # the sitting of a speaker in front of a camera
    "browser session",          # a selenium-driven browser
]
PATTERN = re.compile("|".join(WORDS), re.I)


def files():
    """The Markdown pages of docs/ (not its build), README.md, DESIGN.md and the Python files and
    READMEs of tests/ (this file is the list itself, so it is left out)."""
    found = [p for p in (ROOT / "docs").rglob("*.md") if "_build" not in p.parts]
    found += [ROOT / "README.md", ROOT / "DESIGN.md"]
    found += [p for p in (ROOT / "tests").rglob("*") if p.suffix in (".py", ".md") or p.name.startswith("README")]
    return sorted(p for p in found if p.is_file() and p.resolve() != Path(__file__).resolve())


def narrative(text: str) -> list[tuple[int, str]]:
    """``(line number, line)`` of each line with a word of the list outside the allowed phrases."""
    rest = text
    for phrase in ALLOWED:  # blanked out where they stand, also across a line break
        words = r"\s+".join(re.escape(w) for w in phrase.split())
        rest = re.sub(words, lambda m: re.sub(r"\S", " ", m.group(0)), rest, flags=re.I)
    return [(n, line.strip()) for n, (line, left) in enumerate(zip(text.splitlines(), rest.splitlines()), 1)
            if PATTERN.search(left)]


@pytest.mark.parametrize("path", files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_history_of_measurements(path):
    hits = narrative(path.read_text(encoding="utf-8", errors="replace"))
    assert not hits, (f"{path.relative_to(ROOT)} tells who measured what when; state the command, commit, date "
                      "and machine instead (or, for another meaning of the word, add the exact phrase to ALLOWED "
                      "in tests/test_docs_wording.py):\n" + "\n".join(f"  line {n}: {line}" for n, line in hits))


def test_the_list_finds_narrative_and_lets_the_allowed_phrases_pass():
    assert narrative("Measured in session 5 (load 2).\nok")[0][0] == 1
    assert narrative("what this sitting found") and narrative("shared with five other engineers")
    assert narrative("We measured 3.8 s") and narrative("Session 3 took the same measurement")
    assert not narrative('@pytest.fixture(scope="session")\nthe session fixture ``demo_dir``')
    assert not narrative("Popen(args, start_new_session=True)\nthe lead-in of a recording session")
    assert not narrative("what a careful engineer would check")
    assert narrative("a recording session, and session 4 measured it")   # the allowed phrase does not cover the rest
    assert not narrative("the quick demo's corpus (the session\nfixture ``demo_dir``)")     # across a line break
