"""Word-level alignments (GRID ``.align``, a forced aligner's word tier) made phone-level.

A word-level alignment times words, not phones: the network input L of Section 3.1 needs phones.
:func:`spread_words` gives each word its phones (:func:`pronunciations`: the ARCTIC lexicon and
number words of :mod:`talkinghead.labels.durations`, then Festival's lexicon and letter-to-sound
rules when Festival is installed, then spelled letters) and divides the word's interval among
them in proportion to their mean durations (the phone duration model of
:func:`talkinghead.labels.durations.mean_durations`), so the word boundaries are kept exactly.
:func:`unknown_symbols` tells a word-level alignment from a phone-level one.
"""

from __future__ import annotations

import logging
from typing import Iterable, Mapping, Sequence

from talkinghead.errors import AlignmentError, TTSError
from talkinghead.labels.alignment import Alignment, Segment
from talkinghead.labels.phoneset import ARPABET, get_phone_set

log = logging.getLogger(__name__)

#: Spelled letters in Festival's radio phone set (GRID's letter slot: "bin blue at f two now").
LETTERS = {k: tuple(v.split()) for k, v in {
    "a": "ey", "b": "b iy", "c": "s iy", "d": "d iy", "e": "iy", "f": "eh f", "g": "jh iy", "h": "ey ch",
    "i": "ay", "j": "jh ey", "k": "k ey", "l": "eh l", "m": "eh m", "n": "eh n", "o": "ow", "p": "p iy",
    "q": "k y uw", "r": "aa r", "s": "eh s", "t": "t iy", "u": "y uw", "v": "v iy",
    "w": "d ah b ax l y uw", "x": "eh k s", "y": "w ay", "z": "z iy"}.items()}


def unknown_symbols(alignment: Alignment, phone_set=ARPABET) -> list[str]:
    """Symbols of ``alignment`` that are not phones (nor silences) of ``phone_set`` in its
    alphabet (the reader's hint, else detected), sorted: empty for a phone-level alignment."""
    ps = get_phone_set(phone_set)
    symbols = [s.phone for s in alignment.segments]
    alphabet = alignment.alphabet or ps.detect_alphabet(symbols)
    return sorted({s for s in symbols if ps.lookup(s, alphabet) is None})


def pronunciations(words: Iterable[str], festival: str | bool = "auto") -> dict[str, tuple[str, ...]]:
    """``{word: radio phones}`` for each distinct word (looked up lower-cased): the ARCTIC
    lexicon and number words first, then Festival (``festival``: True, False or ``"auto"`` =
    when installed; its lexicon plus letter-to-sound rules know every word), then
    :data:`LETTERS` for single letters.  A word none of them knows is a :class:`TTSError`
    listing every such word."""
    from talkinghead.labels.durations import NUMBER_WORDS, lexicon
    from talkinghead.labels.tts import festival_available, festival_lexicon

    lex = {**NUMBER_WORDS, **lexicon()}
    want = sorted({w.lower() for w in words})
    out = {w: tuple(lex[w]) for w in want if w in lex}
    rest = [w for w in want if w not in out]
    use_festival = festival_available() if festival == "auto" else bool(festival)
    if rest and use_festival:
        out.update(festival_lexicon(rest))
        rest = [w for w in rest if w not in out]
    out.update({w: LETTERS[w] for w in rest if w in LETTERS})
    missing = [w for w in rest if w not in out]
    if missing:
        raise TTSError(f"no pronunciation for the words {missing[:10]} (the built-in lexicon knows the ARCTIC "
                       "prompts' words, numbers and letters; install Festival for any other word)")
    return out


def spread_words(alignment: Alignment, phone_set=ARPABET, festival: str | bool = "auto",
                 durations: Mapping[str, float] | None = None) -> Alignment:
    """A phone-level alignment from a word-level one.

    Silence symbols of ``phone_set`` (``sil``, ``sp``, ``""`` ...) stay silence segments; every
    other segment is a word whose interval ``[a, b)`` is divided among its phones
    ``p_1 .. p_n`` (:func:`pronunciations`) in proportion to their mean durations ``d_i``
    (:func:`~talkinghead.labels.durations.mean_durations`): phone ``i`` ends at
    ``a + round((b - a) · Σ_{j<=i} d_j / Σ_j d_j)``, so the last ends exactly at ``b``.  The
    words become the alignment's word tier.  A word too short for one 100 ns unit per phone
    is an :class:`AlignmentError` naming it."""
    from talkinghead.labels.durations import mean_durations

    ps = get_phone_set(phone_set)
    means = dict(mean_durations(ps)) if durations is None else dict(durations)
    is_silence = [s.phone.strip().lower() in ps.silence_symbols for s in alignment.segments]
    words = [s for s, sil in zip(alignment.segments, is_silence) if not sil]
    pron = pronunciations((w.phone for w in words), festival)
    segs: list[Segment] = []
    for s, sil in zip(alignment.segments, is_silence):
        if sil:
            segs.append(s)
            continue
        phones = pron[s.phone.lower()]
        if s.duration < len(phones):
            raise AlignmentError(f"word {s.phone!r} lasts {s.duration} units, too short for its "
                                 f"{len(phones)} phones", alignment.path, s.line)
        segs.extend(_spread(s, phones, [_mean(means, ps, p) for p in phones]))
    return Alignment(tuple(segs), words=tuple(words), path=alignment.path)


def _mean(means: Mapping[str, float], ps, phone: str) -> float:
    canon = ps.normalise(phone, "arpabet")
    return float(means.get(canon, means.get(f"{canon}:inner", 0.08)))


def _spread(word: Segment, phones: Sequence[str], weights: Sequence[float]) -> list[Segment]:
    """Cut ``word``'s interval into one segment per phone, lengths proportional to ``weights``
    (each at least one unit)."""
    a, b, n = word.start, word.end, len(phones)
    total = float(sum(weights))
    ends, acc = [], 0.0
    for k, w in enumerate(weights):
        acc += w
        e = b if k == n - 1 else a + int(round((b - a) * acc / total))
        lo = (ends[-1] if ends else a) + 1
        ends.append(min(max(e, lo), b - (n - 1 - k)))
    starts = [a] + ends[:-1]
    return [Segment(s, e, p, None, word.line) for s, e, p in zip(starts, ends, phones)]
