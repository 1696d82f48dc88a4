"""Writers for HTK ``.lab`` and Praat TextGrid, exact under a read round trip.

* :func:`write_lab`: ``start end label`` in 100 ns units, state-level
  segments get their ``[k]`` suffix.  ``read_alignment`` gives back the same
  segments.
* :func:`write_textgrid`: long text format, UTF-8; times are written as exact
  decimals with 7 places (100 ns resolution), so they read back to the same
  integers.  Gaps become empty intervals (which the reader treats as gaps).
  A word tier is written when the alignment has one.

Both write atomically (:func:`talkinghead.fileio.atomic_write`).
"""

from __future__ import annotations

from talkinghead.errors import AlignmentError
from talkinghead.fileio import atomic_write
from talkinghead.labels.alignment import Alignment, units_to_seconds_str
from talkinghead.labels.readers import _STATE_RE, current_phone


def _check_label(text: str, what: str, path) -> None:
    """Refuse labels that would not read back as themselves from an HTK file."""
    if not text or any(ch.isspace() for ch in text):
        raise AlignmentError(f"{what} {text!r} cannot be written to an HTK label (empty or contains whitespace)", path)
    if current_phone(text) != text or _STATE_RE.match(text):
        raise AlignmentError(f"{what} {text!r} would read back as a context or state label ('-'...'+', '[k]')", path)


def format_lab(alignment: Alignment) -> str:
    """The HTK ``.lab`` text of ``alignment`` (one ``start end label`` line per segment)."""
    lines = []
    for s in alignment.segments:
        _check_label(s.phone, "label", None)
        label = s.phone if s.state is None else f"{s.phone}[{s.state}]"
        lines.append(f"{s.start} {s.end} {label}")
    return "\n".join(lines) + "\n"


def write_lab(alignment: Alignment, path) -> None:
    """Write ``alignment`` as an HTK/HTS ``.lab`` file (times in 100 ns units)."""
    try:
        text = format_lab(alignment)
    except AlignmentError as exc:
        raise AlignmentError(exc.reason, path) from None
    with atomic_write(path, "w") as fh:
        fh.write(text)


def format_mlf(entries, tier: str = "phones") -> str:
    """HTK master label file text: ``{utterance id: Alignment}`` -> ``#!MLF!#`` then, per
    utterance, ``"*/<id>.lab"``, one ``start end label`` line per segment and ``.``.

    ``tier="words"`` writes each alignment's word tier instead of its phones (a
    word-level MLF).  :func:`~talkinghead.labels.readers.parse_mlf` reads it back."""
    out = ["#!MLF!#"]
    for uid, al in entries.items():
        segs = al.segments if tier == "phones" else al.words
        if not segs:
            raise AlignmentError(f"utterance {uid!r} has no {tier} to write", al.path)
        out.append(f'"*/{uid}.lab"')
        out.append(format_lab(Alignment(tuple(segs))).rstrip("\n"))
        out.append(".")
    return "\n".join(out) + "\n"


def _quote(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


def _tier_intervals(segs, xmax: int) -> list[tuple[int, int, str]]:
    """Contiguous intervals covering [0, xmax): segments plus empty gap intervals."""
    out = []
    t = 0
    for s in segs:
        if s.start > t:
            out.append((t, s.start, ""))
        out.append((s.start, s.end, s.phone))
        t = s.end
    if xmax > t:
        out.append((t, xmax, ""))
    return out


def format_textgrid(alignment: Alignment, tier: str = "phones", word_tier: str = "words") -> str:
    """Praat long-format TextGrid text with a phone tier (and a word tier if present).

    State-level alignments are written at phone level (TextGrid has no states)."""
    al = alignment.phone_level()
    for s in al.segments:
        if not s.phone.strip():
            raise AlignmentError(f"segment at {s.start} has an empty label; TextGrid would read it as a gap",
                                 alignment.path)
        if s.phone != s.phone.strip():
            raise AlignmentError(f"label {s.phone!r} has leading/trailing spaces, which a TextGrid round trip drops",
                                 alignment.path)
    tiers = [(tier, al.segments)]
    if al.words:
        tiers.append((word_tier, al.words))
    xmax = max(segs[-1].end for _, segs in tiers)
    sec = units_to_seconds_str
    out = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", f"xmin = {sec(0)}", f"xmax = {sec(xmax)}",
           "tiers? <exists>", f"size = {len(tiers)}", "item []:"]
    for k, (name, segs) in enumerate(tiers, 1):
        ivs = _tier_intervals(segs, xmax)
        out += [f"    item [{k}]:", '        class = "IntervalTier"', f"        name = {_quote(name)}",
                f"        xmin = {sec(0)}", f"        xmax = {sec(xmax)}", f"        intervals: size = {len(ivs)}"]
        for j, (a, b, text) in enumerate(ivs, 1):
            out += [f"        intervals [{j}]:", f"            xmin = {sec(a)}", f"            xmax = {sec(b)}",
                    f"            text = {_quote(text)}"]
    return "\n".join(out) + "\n"


def write_textgrid(alignment: Alignment, path, tier: str = "phones", word_tier: str = "words") -> None:
    """Write ``alignment`` as a Praat TextGrid (long text format, UTF-8)."""
    text = format_textgrid(alignment, tier, word_tier)
    with atomic_write(path, "w") as fh:
        fh.write(text)


__all__ = ["write_lab", "write_textgrid", "format_lab", "format_mlf", "format_textgrid"]
