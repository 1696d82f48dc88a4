"""The CMU ARCTIC part-A prompts and their shipped Festival slt phone alignments, for the corpus.

The data live once, in ``talkinghead/data/arctic/`` and are read by
:mod:`talkinghead.labels.durations` (prompts, phone and word MLFs; provenance
and licence in that directory's README.md and COPYING.cmu_arctic).  This
module gives the corpus builder the two views it needs: the prompts in corpus
order, and the phone alignments without their word tier — exactly what
Festival's ``.segs`` give the builder when Festival is installed, so both
paths make the same corpus (apart from the audio).
"""

from __future__ import annotations

import functools

from talkinghead.labels import durations
from talkinghead.labels.alignment import Alignment


@functools.lru_cache(maxsize=1)
def arctic_prompts() -> tuple[tuple[str, str], ...]:
    """The 593 ARCTIC part-A prompts as ``((id, text), ...)``, in corpus order."""
    return tuple((p.uid, p.text) for p in durations.arctic_prompts().values())


@functools.lru_cache(maxsize=1)
def arctic_alignments() -> dict[str, Alignment]:
    """The shipped Festival slt phone alignments: ``{id: Alignment}`` (100 ns units, no word tier)."""
    return {p.uid: Alignment(p.alignment.segments, path=p.alignment.path)
            for p in durations.arctic_prompts().values()}
