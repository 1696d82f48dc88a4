"""Timings without Festival: shipped ARCTIC alignments, a lexicon and per-phone mean durations.

The fallback path of the TTS front end (no audio).  Everything comes from the
package data in ``talkinghead/data/arctic/`` (provenance and licence in its
README.md and COPYING.cmu_arctic), the one copy of these data in the package:

* ``cmuarctic_partA.data`` — the 593 CMU ARCTIC part-A prompts (``( id "text" )``);
* ``arctic_a_slt_festival.mlf.gz`` — Festival's phone alignment of every prompt
  with the slt HTS voice (radio phones, 5 ms grid), an HTK master label file;
* ``arctic_a_slt_festival_words.mlf.gz`` — the word tier of the same runs, a
  word-level MLF.

From them:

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
import gzip
import re
from pathlib import Path
from typing import Mapping

from talkinghead.errors import FileFormatError, TTSError
from talkinghead.labels.alignment import Alignment, Segment
from talkinghead.labels.phoneset import ARPABET, get_phone_set

GRID = 50_000  #: 5 ms in 100 ns units: the HTS frame shift of the shipped alignments
PAUSE_KINDS = ("initial", "inner", "final")

DATA = Path(__file__).resolve().parent.parent / "data" / "arctic"
PROMPTS_FILE = DATA / "cmuarctic_partA.data"  #: the 593 prompts, ``( id "text" )`` per line
PHONES_FILE = DATA / "arctic_a_slt_festival.mlf.gz"  #: Festival slt phone alignments (gzipped MLF)
WORDS_FILE = DATA / "arctic_a_slt_festival_words.mlf.gz"  #: their word tiers (gzipped word-level MLF)

_PROMPT_LINE = re.compile(r'^\(\s*(\S+)\s+"(.*)"\s*\)\s*$')


@dataclasses.dataclass(frozen=True)
class ArcticPrompt:
    """One ARCTIC prompt: id, prompt text, Festival alignment (radio phones, words)."""

    uid: str
    text: str
    alignment: Alignment


def parse_prompts(text: str, path=None) -> list[tuple[str, str]]:
    """Parse Festival ``.data`` prompt lines ``( id "text" )`` -> ``[(id, text), ...]``.

    Raises :class:`~talkinghead.errors.FileFormatError` naming the file and line of a bad line."""
    out = []
    for no, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        m = _PROMPT_LINE.match(line.strip())
        if not m:
            raise FileFormatError(f"not a prompt line ( id \"text\" ): {line[:60]!r}", path, no)
        out.append((m.group(1), m.group(2)))
    return out


def _read_mlf_gz(path: Path) -> dict[str, Alignment]:
    """A gzipped MLF of the package data as ``{utterance id: Alignment}`` (``"*/<id>.lab"`` -> ``<id>``)."""
    from talkinghead.labels.readers import parse_mlf

    entries = parse_mlf(gzip.decompress(path.read_bytes()).decode("utf-8"), path)
    return {Path(k.replace("*/", "")).stem: v for k, v in entries.items()}


@functools.lru_cache(maxsize=1)
def arctic_prompts() -> dict[str, ArcticPrompt]:
    """All 593 ARCTIC part-A prompts in corpus order: ``{uid: ArcticPrompt}``.

    Each alignment holds the phone segments of :data:`PHONES_FILE` and the word
    tier of :data:`WORDS_FILE`; segments remember their line in those files."""
    texts = parse_prompts(PROMPTS_FILE.read_text(encoding="utf-8"), PROMPTS_FILE)
    phones, words = _read_mlf_gz(PHONES_FILE), _read_mlf_gz(WORDS_FILE)
    for uid, _ in texts:
        for name, table in ((PHONES_FILE, phones), (WORDS_FILE, words)):
            if uid not in table:
                raise FileFormatError(f"prompt {uid!r} has no entry", name)
    return {uid: ArcticPrompt(uid, text, Alignment(phones[uid].segments, words=words[uid].segments,
                                                   path=PHONES_FILE))
            for uid, text in texts}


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
        raise TTSError(f"number {n} is out of range for the fallback speller (0 .. 999999); spell it out, or "
                       "install Festival and use --tts festival")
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
                       "for free text install Festival (sudo apt-get install festival festvox-us-slt-hts) and "
                       "use --tts festival")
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


def festival_mlf_texts(prompts: Mapping[str, str]) -> tuple[str, str]:
    """Regenerate :data:`PHONES_FILE` and :data:`WORDS_FILE` (before gzip) with Festival:
    ``{uid: text}`` -> ``(phone MLF text, word MLF text)``.  Development-time use, needs festival."""
    from talkinghead.labels.tts import festival
    from talkinghead.labels.writers import format_mlf

    alignments = {uid: festival(text)[2] for uid, text in prompts.items()}
    return format_mlf(alignments, "phones"), format_mlf(alignments, "words")
