"""Timings without Festival: shipped ARCTIC alignments, a lexicon and per-phone mean durations.

The fallback path of the TTS front end (no audio).  Everything comes from one
table (:mod:`talkinghead.labels.arctic_data`): Festival's output for the 593
CMU ARCTIC part-A prompts with the slt HTS voice (phones on a 5 ms grid, word
spans).  From it:

* :func:`arctic_alignment` — the exact Festival alignment of a prompt
  (``"arctic_a0001"``), with its word tier;
* :func:`lexicon` — word -> phones (Festival radio set) for the ~1800 words of
  those prompts, the most frequent pronunciation of each;
* :func:`mean_durations` — per-phone mean durations (seconds) over all
  prompts, by canonical phone of a phone set; utterance-initial, inner and
  final pauses are kept apart (:data:`PAUSE_KINDS`);
* :func:`text_alignment` — an alignment for new text: words looked up in the
  lexicon (small numbers spelled out, ``'s`` possessives added), one pause
  at each comma / full stop inside the text, each phone given its mean
  duration.  Words not in the lexicon raise
  :class:`~talkinghead.errors.TTSError` naming them (use Festival for those).

This is a duration *model* in the simplest sense (a mean per phone, as a
baseline); it ignores stress, position and speaking rate.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import re
from typing import Mapping

from talkinghead.errors import TTSError
from talkinghead.labels.alignment import Alignment, Segment
from talkinghead.labels.phoneset import ARPABET, get_phone_set

GRID = 50_000  #: 5 ms in 100 ns units: the HTS frame shift of the table
PAUSE_KINDS = ("initial", "inner", "final")


@dataclasses.dataclass(frozen=True)
class ArcticPrompt:
    """One row of the table: id, prompt text, Festival alignment (radio phones, words)."""

    uid: str
    text: str
    alignment: Alignment


def _parse_row(line: str, no: int) -> ArcticPrompt:
    uid, text, seg_field, word_field = line.split("\t")
    segs, t = [], 0
    for tok in seg_field.split():
        phone, dur = tok.rsplit(":", 1)
        d = int(dur) * GRID
        segs.append(Segment(t, t + d, phone, None, no))
        t += d
    words = []
    for tok in word_field.split():
        w, a, b = tok.rsplit(":", 2)
        words.append(Segment(segs[int(a)].start, segs[int(b) - 1].end, w, None, no))
    return ArcticPrompt(uid, text, Alignment(tuple(segs), words=tuple(words), path=f"arctic_data:{uid}"))


@functools.lru_cache(maxsize=1)
def arctic_prompts() -> dict[str, ArcticPrompt]:
    """All 593 ARCTIC part-A prompts: ``{uid: ArcticPrompt}``."""
    from talkinghead.labels.arctic_data import TABLE

    return {p.uid: p for p in (_parse_row(ln, no) for no, ln in enumerate(TABLE.splitlines(), 1) if ln)}


def arctic_alignment(uid: str) -> Alignment:
    """Festival's alignment (radio phones, 5 ms grid, word tier) of ARCTIC prompt ``uid``."""
    prompts = arctic_prompts()
    if uid not in prompts:
        raise TTSError(f"{uid!r} is not an ARCTIC part-A prompt id (arctic_a0001 .. arctic_a0593)")
    return prompts[uid].alignment


def _word_phones(al: Alignment):
    """Yield ``(word, phones)`` for each word span of ``al``."""
    for w in al.words or ():
        yield w.phone, tuple(s.phone for s in al.segments if w.start <= s.start and s.end <= w.end)


@functools.lru_cache(maxsize=1)
def lexicon() -> dict[str, tuple[str, ...]]:
    """``{lower-case word: phones}`` from the table, most frequent pronunciation first seen on ties."""
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for p in arctic_prompts().values():
        for w, ph in _word_phones(p.alignment):
            counts[w.lower()][ph] += 1
    return {w: c.most_common(1)[0][0] for w, c in counts.items()}


def _pause_kind(k: int, n: int) -> str:
    return "initial" if k == 0 else ("final" if k == n - 1 else "inner")


@functools.lru_cache(maxsize=8)
def _mean_durations(phone_set) -> tuple:
    ps = get_phone_set(phone_set)
    total: dict[str, int] = collections.Counter()
    count: dict[str, int] = collections.Counter()
    for p in arctic_prompts().values():
        mapped = ps.map_alignment(p.alignment, alphabet="arpabet")
        n = len(mapped.segments)
        for k, s in enumerate(mapped.segments):
            key = s.phone if s.phone != ps.silence else f"{ps.silence}:{_pause_kind(k, n)}"
            total[key] += s.duration
            count[key] += 1
    return tuple(sorted((k, total[k] / count[k] / 1e7, count[k]) for k in total))


def mean_durations(phone_set=ARPABET) -> dict[str, float]:
    """Mean duration in seconds per canonical phone of ``phone_set`` over the 593 prompts.

    Silence is split by position: keys ``"sil:initial"``, ``"sil:inner"``,
    ``"sil:final"`` (for ARPABET's ``sil``)."""
    return {k: v for k, v, _ in _mean_durations(phone_set)}


def duration_counts(phone_set=ARPABET) -> dict[str, int]:
    """How many segments each mean of :func:`mean_durations` is based on."""
    return {k: c for k, _, c in _mean_durations(phone_set)}


# ---------------------------------------------------------------- text -> phones
_ONES = ("zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen "
         "sixteen seventeen eighteen nineteen").split()
_TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()


def spell_number(n: int) -> list[str]:
    """Cardinal ``0 <= n < 10**6`` as words: ``1908 -> ['one', 'thousand', 'nine', 'hundred', 'eight']``."""
    if not 0 <= n < 10**6:
        raise TTSError(f"number {n} is out of range for the fallback speller (0 .. 999999); use festival")
    if n < 20:
        return [_ONES[n]]
    if n < 100:
        return [_TENS[n // 10]] + ([_ONES[n % 10]] if n % 10 else [])
    if n < 1000:
        return [_ONES[n // 100], "hundred"] + (spell_number(n % 100) if n % 100 else [])
    return spell_number(n // 1000) + ["thousand"] + (spell_number(n % 1000) if n % 1000 else [])


#: Hand-written radio-set pronunciations of the number words (used when the ARCTIC lexicon lacks them).
NUMBER_WORDS = {w: tuple(p.split()) for w, p in (
    ("zero", "z ih r ow"), ("one", "w ah n"), ("two", "t uw"), ("three", "th r iy"), ("four", "f ao r"),
    ("five", "f ay v"), ("six", "s ih k s"), ("seven", "s eh v ax n"), ("eight", "ey t"), ("nine", "n ay n"),
    ("ten", "t eh n"), ("eleven", "ih l eh v ax n"), ("twelve", "t w eh l v"), ("thirteen", "th er t iy n"),
    ("fourteen", "f ao r t iy n"), ("fifteen", "f ih f t iy n"), ("sixteen", "s ih k s t iy n"),
    ("seventeen", "s eh v ax n t iy n"), ("eighteen", "ey t iy n"), ("nineteen", "n ay n t iy n"),
    ("twenty", "t w eh n t iy"), ("thirty", "th er t iy"), ("forty", "f ao r t iy"), ("fifty", "f ih f t iy"),
    ("sixty", "s ih k s t iy"), ("seventy", "s eh v ax n t iy"), ("eighty", "ey t iy"),
    ("ninety", "n ay n t iy"), ("hundred", "hh ah n d r ax d"), ("thousand", "th aw z ax n d"),
)}

_TOKEN_RE = re.compile(r"[A-Za-z]+(?:'[A-Za-z]+)*|'[A-Za-z]+|\d+|[,.;:!?]")
_VOICELESS = {"p", "t", "k", "f", "th"}
_SIBILANT = {"s", "z", "sh", "zh", "ch", "jh"}


def text_words(text: str, lex: Mapping[str, tuple] | None = None) -> list[tuple[str, tuple[str, ...]]]:
    """Tokenise ``text`` into ``(word, phones)`` and ``(",", ())`` pause marks.

    Words are looked up lower-cased in ``lex`` (default :func:`lexicon` plus
    :data:`NUMBER_WORDS`); digits are spelled as cardinals; apostrophes may be dropped as
    Festival does (``'em`` -> ``em``, ``O'Brien`` -> ``obrien``); an unknown ``word's`` becomes ``word`` +
    ``s``/``z``/``ih z``.  Raises TTSError listing every unknown word."""
    lex = {**NUMBER_WORDS, **lexicon()} if lex is None else lex
    out, unknown = [], []
    for tok in _TOKEN_RE.findall(text):
        if tok in ",.;:!?":
            out.append((tok, ()))
            continue
        words = spell_number(int(tok)) if tok.isdigit() else [tok]
        for w in words:
            key = w.lower()
            key = next((k for k in (key, key.strip("'"), key.replace("'", "")) if k in lex), key)
            if key in lex:
                out.append((w, tuple(lex[key])))
            elif key.endswith("'s") and key[:-2] in lex:
                base = tuple(lex[key[:-2]])
                suffix = ("ih", "z") if base[-1] in _SIBILANT else (("s",) if base[-1] in _VOICELESS else ("z",))
                out.append((w, base + suffix))
            else:
                unknown.append(w)
    if unknown:
        raise TTSError(f"words not in the fallback lexicon (ARCTIC prompts only): {sorted(set(unknown))}; "
                       "use talkinghead.labels.tts.festival for free text")
    return out


def text_alignment(text: str, phone_set=ARPABET, durations: Mapping[str, float] | None = None) -> Alignment:
    """A timed alignment for ``text`` without Festival (no audio).

    Phones are Festival radio symbols (as from :func:`festival`), each lasting
    its mean duration (:func:`mean_durations` of ``phone_set``) rounded to the
    5 ms grid; the utterance starts and ends with a pause, and ``, . ; : ! ?``
    inside the text add an inner pause.  Has a word tier."""
    ps = get_phone_set(phone_set)
    means = dict(mean_durations(ps)) if durations is None else dict(durations)
    items = text_words(text)
    if not any(ph for _, ph in items):
        raise TTSError(f"no words in {text!r}")

    def dur(phone: str, kind: str | None = None) -> int:
        canon = ps.normalise(phone, "arpabet")
        key = f"{canon}:{kind}" if canon == ps.silence and kind else canon
        if key not in means:
            raise TTSError(f"no mean duration for phone {key!r}")
        return max(GRID, int(round(means[key] * 1e7 / GRID)) * GRID)

    segs: list[Segment] = []
    words: list[Segment] = []
    t = 0

    def add(phone, d):
        nonlocal t
        segs.append(Segment(t, t + d, phone))
        t += d

    add("pau", dur("pau", "initial"))
    for k, (w, phones) in enumerate(items):
        if not phones:
            if 0 < k < len(items) - 1 and segs[-1].phone != "pau":
                add("pau", dur("pau", "inner"))
            continue
        w0 = t
        for ph in phones:
            add(ph, dur(ph))
        words.append(Segment(w0, t, w))
    add("pau", dur("pau", "final"))
    return Alignment(tuple(segs), words=tuple(words))


def festival_table_rows(prompts: Mapping[str, str]) -> list[str]:
    """Regenerate rows of :mod:`~talkinghead.labels.arctic_data` with Festival
    (``{uid: text}`` -> table lines); development-time use, needs festival."""
    from talkinghead.labels.tts import festival

    rows = []
    for uid, text in prompts.items():
        _, _, al = festival(text)
        starts = [s.start for s in al.segments]
        ends = [s.end for s in al.segments]
        segs = " ".join(f"{s.phone}:{round(s.duration / GRID)}" for s in al.segments)
        words = " ".join(f"{w.phone}:{starts.index(w.start)}:{ends.index(w.end) + 1}" for w in al.words or ())
        rows.append(f"{uid}\t{text}\t{segs}\t{words}")
    return rows
