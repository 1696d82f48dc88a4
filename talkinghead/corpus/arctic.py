"""The CMU ARCTIC part-A prompts and their shipped Festival slt phone alignments.

``talkinghead/data/arctic/cmuarctic_partA.data`` holds the 593 prompts
``arctic_a0001 .. arctic_a0593`` (CMU ARCTIC, free for any use; notice in
``COPYING.cmu_arctic`` beside it).  ``arctic_a_slt_festival.mlf.gz`` holds, for
every prompt, the phone segmentation that Festival 2.5.0 with the
``cmu_us_slt_arctic_hts`` voice produces (``utt.save.segs``, radio phone set,
5 ms grid), as an HTK master label file; the synthetic speaker uses it for
timings when Festival is not installed, so both paths give the same corpus
(apart from the audio).
"""

from __future__ import annotations

import functools
import gzip
import re
from pathlib import Path

from talkinghead.errors import CorpusError

DATA = Path(__file__).resolve().parent.parent / "data" / "arctic"
PROMPTS_FILE = DATA / "cmuarctic_partA.data"
ALIGNMENTS_FILE = DATA / "arctic_a_slt_festival.mlf.gz"

_LINE = re.compile(r'^\(\s*(\S+)\s+"(.*)"\s*\)\s*$')


def parse_prompts(text: str, path=None) -> list[tuple[str, str]]:
    """Parse Festival ``.data`` prompt lines ``( id "text" )`` -> ``[(id, text), ...]``."""
    out = []
    for no, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        m = _LINE.match(line.strip())
        if not m:
            raise CorpusError(f"not a prompt line ( id \"text\" ): {line[:60]!r}", path, no)
        out.append((m.group(1), m.group(2)))
    return out


@functools.lru_cache(maxsize=1)
def arctic_prompts() -> tuple[tuple[str, str], ...]:
    """The 593 ARCTIC part-A prompts as ``((id, text), ...)``, in corpus order."""
    return tuple(parse_prompts(PROMPTS_FILE.read_text(encoding="utf-8"), PROMPTS_FILE))


@functools.lru_cache(maxsize=1)
def arctic_alignments() -> dict:
    """The shipped Festival slt phone alignments: ``{id: Alignment}`` (100 ns units)."""
    from talkinghead.labels.readers import parse_mlf

    text = gzip.decompress(ALIGNMENTS_FILE.read_bytes()).decode("utf-8")
    entries = parse_mlf(text, ALIGNMENTS_FILE)
    return {Path(k.replace("*/", "")).stem: v for k, v in entries.items()}
