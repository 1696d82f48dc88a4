"""Transcripts: the text a speaker said, as the words the aligner looks up.

:func:`transcript_words` lower-cases the text, makes it ASCII the way the TTS front end does
(:func:`talkinghead.labels.tts.speakable_text`) and keeps runs of letters, digits and inner
apostrophes; a digit string is read as its number words ("2" -> "two", "42" -> "four two").
:func:`grid_transcript` spells a GRID clip's sentence from its file name by the GRID grammar
(Cooke et al. 2006): command, colour, preposition, letter, digit, adverb, one character each,
e.g. ``bbaf2n`` -> "bin blue at f two now".
"""

from __future__ import annotations

import re
from pathlib import Path

from talkinghead.errors import AlignmentError

DIGITS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine")

#: The GRID grammar, slot by slot: the character of the file name -> the word.
GRID_GRAMMAR = (
    {"b": "bin", "l": "lay", "p": "place", "s": "set"},
    {"b": "blue", "g": "green", "r": "red", "w": "white"},
    {"a": "at", "b": "by", "i": "in", "w": "with"},
    {c: c for c in "abcdefghijklmnopqrstuvxyz"},  # the letter slot has no "w"
    {"z": "zero", **{str(k): DIGITS[k] for k in range(1, 10)}},
    {"a": "again", "n": "now", "p": "please", "s": "soon"},
)


def transcript_words(text: str, source=None) -> list[str]:
    """The words of ``text`` (lower case, ASCII; digits as number words).

    Raises :class:`AlignmentError` naming ``source`` when there is no word at all."""
    from talkinghead.labels.tts import speakable_text

    words = []
    for tok in re.findall(r"[a-z0-9]+(?:'[a-z]+)*", speakable_text(str(text)).lower()):
        if tok.isdigit():
            words.extend(DIGITS[int(c)] for c in tok)
        else:
            words.append(tok)
    if not words:
        raise AlignmentError("the transcript is empty (no word to align)", source)
    return words


def read_transcript(path) -> list[str]:
    """The words of a transcript file (UTF-8 text, any layout); see :func:`transcript_words`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise AlignmentError(f"the transcript is not UTF-8 text ({exc.reason} at byte {exc.start})", path) from None
    except OSError as exc:
        raise AlignmentError(f"cannot read the transcript ({exc.strerror})", path) from None
    return transcript_words(text, path)


def grid_transcript(name: str) -> str:
    """The sentence a GRID clip says, from its file name (``bbaf2n``, ``id2_vcd_swwp2s.mpg``: the last
    six characters of the stem after any ``_`` prefix).  ``ValueError`` for a name off the grammar."""
    code = Path(name).stem.split("_")[-1].lower()
    if len(code) != 6:
        raise ValueError(f"not a GRID clip name (six characters by the grammar): {name!r}")
    try:
        return " ".join(slot[c] for slot, c in zip(GRID_GRAMMAR, code))
    except KeyError as exc:
        raise ValueError(f"not a GRID clip name: {name!r} ({exc.args[0]!r} is off the grammar)") from None
