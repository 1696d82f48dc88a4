"""docs/guide.md describes what ``talkinghead demo`` prints, and it is what the demo prints: the
guide's ``demo-output`` block against the stdout of the session fixture ``demo_dir``, a real
``talkinghead demo --quick`` run (tests/conftest.py), numbers left out on both sides."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"<!-- demo-output -->\n```\n(.*?)\n```", re.S)


def shape_of(text: str, out_dir: str | None = None) -> list[str]:
    """The lines of a demo printout with what varies from run to run taken out: the output
    directory becomes ``demo``, every number (and an utterance's number) ``…``, the spoken
    sentence ``'…'``, Festival or not ``audio: …``, rules of dashes ``---``, and runs of spaces
    one space."""
    if out_dir:
        text = text.replace(out_dir.rstrip("/"), "demo")
    lines = []
    for line in text.splitlines():
        line = re.sub(r"\('.*'\)", "('…')", line)
        line = re.sub(r"\b(arctic_a)\d+", r"\1…", line)                   # an utterance id
        line = re.sub(r"(?<![A-Za-z])\d+(?:[.,]\d+)*|…", "…", line)      # a number (not the 4 of mp4)
        line = re.sub(r"(?<=\s)[+-]…", "…", line)                          # and its sign
        line = re.sub(r"audio: (festival|none)", "audio: …", line)
        line = re.sub(r"-{3,}", "---", line)
        lines.append(" ".join(line.split()))
    return [ln for ln in lines if ln]


def test_the_guide_shows_the_lines_the_demo_prints(demo_dir):
    m = BLOCK.search((ROOT / "docs" / "guide.md").read_text(encoding="utf-8"))
    assert m, "docs/guide.md has no '<!-- demo-output -->' block"
    printed = shape_of((demo_dir / "stdout.txt").read_text(encoding="utf-8"), str(demo_dir))
    guide = shape_of(m.group(1))
    if not any(ln.startswith("wrote demo/tts.mp4") for ln in printed):   # no Festival: no tts.mp4
        guide = [ln for ln in guide if not ln.startswith("wrote demo/tts.mp4")]
    if not any(ln.startswith("lip sync") for ln in printed):             # no audio: no lip-sync rows
        start = next(i for i, ln in enumerate(guide) if ln.startswith("lip sync"))
        end = next(i for i, ln in enumerate(guide) if ln.startswith("wrote "))
        guide = guide[:start] + guide[end:]
    assert guide == printed, "docs/guide.md's demo output differs from what `talkinghead demo` prints:\n" + \
        "\n".join(f"guide: {g}\ndemo:  {p}" for g, p in zip(guide, printed) if g != p)


def test_shape_of_keeps_the_words_and_drops_the_numbers():
    a = shape_of("AAM: 4 shape, 77 texture, 7 appearance components; FBB-128 (675593 parameters)\n")
    b = shape_of("AAM: … shape, … texture, … appearance components; FBB-… (… parameters)")
    assert a == b
    assert shape_of("global mean  1.8  -") != shape_of("global mean  1.8  0.1")    # a missing value shows
    assert shape_of("wrote /tmp/x/demo.mp4", "/tmp/x") == ["wrote demo/demo.mp4"]
