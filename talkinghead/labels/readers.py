"""Readers for phone alignment files, auto-detected by content.

=============  ==========================================================
format name    files
=============  ==========================================================
``htk``        HTK / HTS ``.lab``: ``start end label [score ...]`` in 100 ns
               units; mono, triphone or HTS full-context labels (the current
               phone is taken), state-level labels with ``[2]``..``[6]``.
``mlf``        HTK master label files (``#!MLF!#``): :func:`read_mlf` reads
               all utterances; :func:`read_alignment` needs ``utterance=``
               when there is more than one.
``xlabel``     Festival / ESPS xlabel ``.lab`` and Festival ``.segs``: a
               header up to a ``#`` line, then ``end_time colour label``
               with end times in seconds (aliases ``festival``, ``segs``).
``seconds``    ``start end label`` with times in seconds: wavesurfer ``.lab``,
               Audacity label tracks (tab-separated), ``0.1 0.5 sil``
               (aliases ``wavesurfer``, ``audacity``).  Told apart from
               header-less xlabel (``end colour label``) by its second
               column: an end time after the start, each start at or after
               the previous end (:func:`looks_like_seconds`).
``textgrid``   Praat TextGrid, long ("text") and short formats, UTF-8 or
               UTF-16 (with or without BOM); tier chosen by name.
``pho``        MBROLA ``.pho``: ``phone duration_ms [pitch pairs]``, SAMPA.
=============  ==========================================================

Every reader returns an :class:`~talkinghead.labels.alignment.Alignment`
whose segments remember their source line; every failure is an
:class:`~talkinghead.errors.AlignmentError` naming the file and line.
Seconds are converted to 100 ns units by exact decimal rounding.

Zero-length segments (``end == start``, e.g. an xlabel line repeating the
previous end time) are dropped with a logged warning: they hold no frame.
Negative lengths and overlaps are errors.
"""

from __future__ import annotations

import logging
import re
from decimal import Decimal, InvalidOperation
from pathlib import Path

from talkinghead.errors import AlignmentError
from talkinghead.labels.alignment import Alignment, Segment, seconds_to_units

log = logging.getLogger(__name__)

FORMATS = ("htk", "mlf", "xlabel", "seconds", "textgrid", "pho")
_ALIASES = {"lab": "htk", "hts": "htk", "festival": "xlabel", "segs": "xlabel", "esps": "xlabel",
            "praat": "textgrid", "mbrola": "pho", "wavesurfer": "seconds", "audacity": "seconds"}

#: Tier names (lower case) taken as the phone tier when ``tier`` is not given, in order of preference.
PHONE_TIER_NAMES = ("phones", "phone", "phonemes", "phoneme", "segments", "segment", "phon", "ph")
#: Tier names taken as the word tier.
WORD_TIER_NAMES = ("words", "word", "orthography", "wrd")

_INT_RE = re.compile(r"^[+-]?\d+$")
_NUM_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
# HTS full context "a^b-c+d=e@...": current phone between the first '-' and the next '+'.
_FULL_CONTEXT_RE = re.compile(r"^[^-+]*-([^-+]+)\+")
_STATE_RE = re.compile(r"^(.*)\[(\d+)\]$")


# ---------------------------------------------------------------- decoding
def decode_text(data: bytes, path=None, encoding: str | None = None) -> str:
    """Decode label-file bytes: an explicit ``encoding``, else a BOM (UTF-8 /
    UTF-16 LE / BE), else UTF-16 without BOM when every other byte is NUL,
    else strict UTF-8.  A decoding failure names the file and the line."""
    if encoding is None:
        if data.startswith(b"\xef\xbb\xbf"):
            encoding = "utf-8-sig"
        elif data.startswith((b"\xff\xfe", b"\xfe\xff")):
            encoding = "utf-16"
        elif len(data) >= 4 and data[1:40:2].count(0) == len(data[1:40:2]) and data[0] != 0:
            encoding = "utf-16-le"
        elif len(data) >= 4 and data[0:40:2].count(0) == len(data[0:40:2]) and data[1] != 0:
            encoding = "utf-16-be"
        else:
            encoding = "utf-8"
    try:
        text = data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1 if "16" not in encoding else None
        raise AlignmentError(
            f"cannot decode as {encoding} (byte {data[exc.start:exc.start + 1]!r} at offset {exc.start}); "
            "label files must be UTF-8 or UTF-16, or their encoding named (--encoding)",
            path,
            line,
        ) from None
    except LookupError:
        raise AlignmentError(f"unknown text encoding {encoding!r}", path) from None
    if "\x00" in text:
        raise AlignmentError("file contains NUL characters (binary file or wrong encoding?)", path,
                             text[: text.index("\x00")].count("\n") + 1)
    return text


# ---------------------------------------------------------------- detection
def detect_format(text: str, path=None) -> str:
    """Guess the alignment format from the file content (see the module table).

    Raises :class:`AlignmentError` when no format fits."""
    lines = [(i, ln.strip()) for i, ln in enumerate(text.splitlines(), 1)]
    body = [(i, ln) for i, ln in lines if ln]
    if not body:
        raise AlignmentError("empty file", path)
    first = body[0][1]
    if first.startswith("#!MLF!#"):
        return "mlf"
    if "ooTextFile" in first or "ooBinaryFile" in first or first.startswith('File type'):
        return "textgrid"
    # xlabel: a line that is just '#' ends the header
    for i, ln in body[:40]:
        if ln == "#":
            return "xlabel"
    sample = [(i, ln) for i, ln in body if not ln.startswith(";")][:5]
    if not sample:
        raise AlignmentError("only comment lines", path)
    if looks_like_seconds([ln.split() for i, ln in body if not ln.startswith(";")][:200]):
        return "seconds"
    first_fit = None
    for fmt, fits in _LINE_TESTS:
        bad = next(((i, ln) for i, ln in sample if not fits(ln.split())), None)
        if bad is None:
            return fmt
        if first_fit is None and fits(sample[0][1].split()):
            first_fit = fmt
    if first_fit is not None:  # the parser of that format will say which line is wrong
        return first_fit
    raise AlignmentError(
        f"cannot tell the alignment format from the first line {first[:60]!r}; "
        f"it fits none of the formats {', '.join(FORMATS)}",
        path,
        body[0][0],
    )


def looks_like_seconds(rows) -> bool:
    """True when token rows read as ``start end label`` in seconds: every row has two numbers
    and a label, each row a decimal point in one of its times (HTK's 100 ns units are integers), each end is
    after its start and each start at or after the previous end.  Header-less xlabel
    (``end colour label``) fails the last test as soon as it has two lines: its second column
    is a colour code (e.g. 125), not an end time."""
    if not rows or not all(len(t) >= 3 and _NUM_RE.match(t[0]) and _NUM_RE.match(t[1]) for t in rows):
        return False
    if not all("." in t[0] or "." in t[1] for t in rows):
        return False
    try:
        times = [(Decimal(t[0]), Decimal(t[1])) for t in rows]
    except InvalidOperation:
        return False
    if any(not (e > s >= 0) for s, e in times):
        return False
    return all(s1 >= e0 for (_, e0), (s1, _) in zip(times, times[1:]))


def _fits_htk(t) -> bool:
    return len(t) >= 2 and bool(_INT_RE.match(t[0]))


def _fits_xlabel(t) -> bool:  # header-less xlabel: "end colour label"
    return len(t) >= 3 and bool(_NUM_RE.match(t[0])) and "." in t[0] and bool(_NUM_RE.match(t[1]))


def _fits_pho(t) -> bool:
    return (len(t) >= 2 and not _NUM_RE.match(t[0]) and bool(_NUM_RE.match(t[1])) and (len(t) - 2) % 2 == 0
            and all(_NUM_RE.match(x) for x in t[2:]))


#: Line-shape tests of the formats without a signature, tried in order on the first five lines.
_LINE_TESTS = (("htk", _fits_htk), ("xlabel", _fits_xlabel), ("pho", _fits_pho))


def read_alignment(path, format: str | None = None, tier: str | None = None, utterance: str | None = None,
                   encoding: str | None = None) -> Alignment:
    """Read a phone alignment from ``path``, detecting the format by content.

    Parameters
    ----------
    path : str or Path
    format : {"htk", "mlf", "xlabel", "seconds", "textgrid", "pho"} or None
        Explicit override of the detection (aliases: lab, hts, festival,
        segs, esps, praat, mbrola, wavesurfer, audacity).
    tier : str, optional
        TextGrid tier name (default: the first of :data:`PHONE_TIER_NAMES`).
    utterance : str, optional
        MLF entry to return (its pattern or label-file stem).
    encoding : str, optional
        Force a text encoding instead of detecting UTF-8 / UTF-16.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise AlignmentError("no such file", path) from None
    except OSError as exc:
        raise AlignmentError(f"cannot read ({exc.strerror})", path) from None
    text = decode_text(data, path, encoding)
    if format is None:
        fmt = detect_format(text, path)
    else:
        fmt = _ALIASES.get(format.lower(), format.lower())
        if fmt not in FORMATS:
            raise AlignmentError(f"unknown alignment format {format!r}; known: {', '.join(FORMATS)}", path)
    log.debug("reading %s as %s", path, fmt)
    if fmt == "htk":
        return parse_htk(text, path)
    if fmt == "mlf":
        entries = parse_mlf(text, path)
        return _pick_mlf(entries, utterance, path)
    if fmt == "xlabel":
        return parse_xlabel(text, path)
    if fmt == "seconds":
        return parse_seconds(text, path)
    if fmt == "textgrid":
        return parse_textgrid(text, path, tier=tier)
    return parse_pho(text, path)


# ---------------------------------------------------------------- HTK / HTS
def current_phone(label: str) -> str:
    """The current phone of an HTK/HTS label: ``a^b-c+d=e@...`` -> ``c``,
    triphone ``b-c+d`` -> ``c``, monophone ``c`` -> ``c``."""
    m = _FULL_CONTEXT_RE.match(label)
    if m:
        return m.group(1)
    return label


def _split_state(label: str, path, line) -> tuple[str, int | None]:
    m = _STATE_RE.match(label)
    if not m:
        return label, None
    state = int(m.group(2))
    if not 1 <= state <= 99:
        raise AlignmentError(f"state index [{state}] out of range", path, line)
    return m.group(1), state


def _htk_segments(lines, path) -> list[Segment]:
    """Parse ``(line_number, text)`` pairs of one HTK transcription."""
    rows = []
    for no, raw in lines:
        ln = raw.strip()
        if not ln:
            continue
        if ln == "///":
            raise AlignmentError("multiple-level HTK labels ('///') are not supported; split the levels", path, no)
        toks = ln.split()
        if len(toks) == 1:
            raise AlignmentError(
                f"label {toks[0]!r} has no times: HTK labels without start/end times carry no alignment", path, no
            )
        if not _INT_RE.match(toks[0]):
            raise AlignmentError(f"start time {toks[0]!r} is not an integer (100 ns units)", path, no)
        if len(toks) >= 3 and _INT_RE.match(toks[1]):
            start, end, label = int(toks[0]), int(toks[1]), toks[2]
        elif len(toks) >= 3 and _NUM_RE.match(toks[1]):
            raise AlignmentError(f"end time {toks[1]!r} is not an integer (100 ns units)", path, no)
        else:  # "start label": the end is the next label's start
            start, end, label = int(toks[0]), None, toks[1]
        rows.append((no, start, end, label))
    segs = []
    for k, (no, start, end, label) in enumerate(rows):
        if end is None:
            if k + 1 == len(rows):
                raise AlignmentError(f"last label {label!r} has a start time but no end time", path, no)
            end = rows[k + 1][1]
        name, state = _split_state(label, path, no)
        segs.append(Segment(start, end, current_phone(name), state, no))
    return segs


def parse_htk(text: str, path=None) -> Alignment:
    """Parse an HTK/HTS ``.lab`` transcription (see :func:`read_alignment`).

    Columns: ``start end label [score] [aux ...]`` with times in 100 ns; a
    two-column ``start label`` form takes each end from the next start.
    State suffixes ``[k]`` give state-level labels."""
    lines = list(enumerate(text.splitlines(), 1))
    segs = _htk_segments(lines, path)
    if not segs:
        raise AlignmentError("no labels in file", path)
    return Alignment(tuple(segs), path=path)


def parse_mlf(text: str, path=None) -> dict[str, Alignment]:
    """Parse an HTK master label file into ``{pattern: Alignment}``.

    Supports immediate transcriptions (``"pattern"`` then labels then ``.``);
    references to other files (``->`` / ``=>``) are refused."""
    lines = list(enumerate(text.splitlines(), 1))
    if not lines or not lines[0][1].strip().startswith("#!MLF!#"):
        raise AlignmentError("not an MLF file (first line must be #!MLF!#)", path, 1)
    out: dict[str, Alignment] = {}
    k = 1
    while k < len(lines):
        no, ln = lines[k]
        ln = ln.strip()
        k += 1
        if not ln:
            continue
        if not ln.startswith('"'):
            raise AlignmentError(f"expected a quoted file pattern, found {ln[:40]!r}", path, no)
        if "->" in ln or "=>" in ln:
            raise AlignmentError("MLF sub-directory search ('->' / '=>') is not supported", path, no)
        pattern = ln.strip('"')
        body = []
        while k < len(lines) and lines[k][1].strip() != ".":
            body.append(lines[k])
            k += 1
        if k >= len(lines):
            raise AlignmentError(f"entry {pattern!r} is not terminated by a '.' line (truncated file?)", path, no)
        k += 1
        segs = _htk_segments(body, path)
        if not segs:
            raise AlignmentError(f"entry {pattern!r} has no labels", path, no)
        out[pattern] = Alignment(tuple(segs), path=path)
    if not out:
        raise AlignmentError("MLF file has no entries", path)
    return out


def read_mlf(path, encoding: str | None = None) -> dict[str, Alignment]:
    """Read every utterance of an HTK MLF file: ``{pattern: Alignment}``."""
    path = Path(path)
    if not path.exists():
        raise AlignmentError("no such file", path)
    return parse_mlf(decode_text(path.read_bytes(), path, encoding), path)


def _pick_mlf(entries: dict, utterance, path) -> Alignment:
    if utterance is None:
        if len(entries) == 1:
            return next(iter(entries.values()))
        raise AlignmentError(
            f"MLF file holds {len(entries)} utterances; pass utterance= (one of {list(entries)[:5]} ...) "
            "or use read_mlf()",
            path,
        )
    for pattern, al in entries.items():
        stem = Path(pattern.replace("*", "").lstrip("/")).stem
        if utterance in (pattern, stem):
            return al
    raise AlignmentError(f"utterance {utterance!r} is not in the MLF file", path)


# ---------------------------------------------------------------- xlabel / segs
def parse_xlabel(text: str, path=None) -> Alignment:
    """Parse a Festival / ESPS xlabel file (also Festival ``.segs``/``.words``).

    Header lines up to a ``#`` line (``separator ;`` gives the field
    separator of the label column), then ``end_time colour label`` lines with
    end times in seconds; each segment starts where the previous ended
    (the first at 0)."""
    lines = text.splitlines()
    sep = None
    start_line = 0
    if any(ln.strip() == "#" for ln in lines):
        for i, ln in enumerate(lines):
            s = ln.strip()
            if s == "#":
                start_line = i + 1
                break
            if s.startswith("separator"):
                parts = s.split(None, 1)
                sep = parts[1].strip() if len(parts) > 1 else None
    segs = []
    prev_end = 0
    prev_end_str = "0"
    for i in range(start_line, len(lines)):
        no = i + 1
        s = lines[i].strip()
        if not s:
            continue
        toks = s.split(None, 2)
        if not _NUM_RE.match(toks[0]):
            raise AlignmentError(f"end time {toks[0]!r} is not a number", path, no)
        if len(toks) < 2:
            raise AlignmentError("line has an end time but no colour and label", path, no)
        label = toks[2].strip() if len(toks) > 2 else ""
        if sep and sep in label:
            label = label.split(sep)[0].strip()
        if not label:
            raise AlignmentError("line has no label", path, no)
        end = seconds_to_units(toks[0], path, no)
        if end == prev_end and segs:
            log.warning("%s:%d: zero-length segment %r (ends at %s s, as the previous one) dropped",
                        path, no, label, prev_end_str)
            continue
        if end < prev_end:
            raise AlignmentError(
                f"end time {toks[0]} s of {label!r} is before the previous end {prev_end_str} s "
                "(negative or overlapping segment)", path, no)
        segs.append(Segment(prev_end, end, label, None, no))
        prev_end, prev_end_str = end, toks[0]
    if not segs:
        raise AlignmentError("no segments after the header (truncated file?)", path)
    return Alignment(tuple(segs), path=path)


# ---------------------------------------------------------------- seconds (wavesurfer, Audacity)
def parse_seconds(text: str, path=None) -> Alignment:
    """Parse ``start end label`` lines with times in seconds (wavesurfer ``.lab``, Audacity label
    tracks; whitespace or tab separated; ``;`` or ``#`` comment lines skipped).  The label may
    be an HTS context label (its current phone is taken); gaps between segments are kept."""
    segs = []
    for no, raw in enumerate(text.splitlines(), 1):
        s = raw.strip()
        if not s or s.startswith((";", "#")):
            continue
        toks = s.split(None, 2)
        if len(toks) < 3:
            raise AlignmentError("expected 'start end label' (times in seconds)", path, no)
        for tok, what in ((toks[0], "start"), (toks[1], "end")):
            if not _NUM_RE.match(tok):
                raise AlignmentError(f"{what} time {tok!r} is not a number of seconds", path, no)
        start, end = seconds_to_units(toks[0], path, no), seconds_to_units(toks[1], path, no)
        label = toks[2].split()[0]
        if end == start:
            log.warning("%s:%d: zero-length segment %r dropped", path, no, label)
            continue
        if end < start:
            raise AlignmentError(f"end {toks[1]} s is before the start {toks[0]} s", path, no)
        name, state = _split_state(label, path, no)
        segs.append(Segment(start, end, current_phone(name), state, no))
    if not segs:
        raise AlignmentError("no labels in file", path)
    return Alignment(tuple(segs), path=path)


# ---------------------------------------------------------------- MBROLA .pho
def parse_pho(text: str, path=None) -> Alignment:
    """Parse an MBROLA ``.pho`` file: ``phone duration_ms [position pitch ...]``.

    ``;`` starts a comment, blank lines and ``#`` (flush) lines are skipped;
    times accumulate exactly in decimal milliseconds.  Symbols are SAMPA
    (the alignment's ``alphabet`` hint is ``"sampa"``)."""
    segs = []
    t_ms = Decimal(0)
    for no, raw in enumerate(text.splitlines(), 1):
        s = raw.split(";", 1)[0].strip()
        if not s or s == "#":
            continue
        toks = s.split()
        if len(toks) < 2:
            raise AlignmentError(f"phone {toks[0]!r} has no duration", path, no)
        try:
            dur = Decimal(toks[1])
        except InvalidOperation:
            raise AlignmentError(f"duration {toks[1]!r} is not a number of milliseconds", path, no) from None
        if dur < 0:
            raise AlignmentError(f"negative duration {toks[1]} ms for {toks[0]!r}", path, no)
        if len(toks) > 2 and (len(toks) - 2) % 2:
            raise AlignmentError("pitch targets must come in (position %, Hz) pairs", path, no)
        start = seconds_to_units(t_ms / 1000, path, no)
        t_ms += dur
        end = seconds_to_units(t_ms / 1000, path, no)
        if end == start:
            log.warning("%s:%d: zero-length phone %r dropped", path, no, toks[0])
            continue
        segs.append(Segment(start, end, toks[0], None, no))
    if not segs:
        raise AlignmentError("no phones in file", path)
    return Alignment(tuple(segs), path=path, alphabet="sampa")


# ---------------------------------------------------------------- Praat TextGrid
_TG_TOKEN = re.compile(
    r'"((?:[^"]|"")*)"'  # string with "" escapes (may span lines)
    r"|(<exists>|<absent>)"  # flags
    r"|(\[[^\]\n]*\])"  # index groups of the long format: item [1]:, intervals [3]:
    r"|([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)(?![\w.])"  # numbers
    r"|(![^\n]*)"  # comments
    r"|([^\s\"\[<!]+)"  # words of the long format (xmin, =, intervals:, ...) — ignored
    r"|(\s+)"
)


def _tg_tokens(text: str, path):
    """Yield ``(kind, value, line)`` for the strings, numbers and flags of a
    TextGrid; labels of the long format are skipped, so the long and short
    formats give the same stream."""
    line = 1
    pos = 0
    n = len(text)
    while pos < n:
        m = _TG_TOKEN.match(text, pos)
        if m is None:
            if text[pos] == '"':
                raise AlignmentError("unterminated string (truncated file?)", path, line)
            raise AlignmentError(f"unexpected character {text[pos]!r}", path, line)
        s, flag, idx, num, comment, word, ws = m.groups()
        if s is not None:
            yield "str", s.replace('""', '"'), line
        elif flag is not None:
            yield "flag", flag, line
        elif num is not None:
            yield "num", num, line
        line += m.group(0).count("\n")
        pos = m.end()


class _TokenStream:
    def __init__(self, tokens, path):
        self.tokens = list(tokens)
        self.k = 0
        self.path = path

    def last_line(self):
        return self.tokens[-1][2] if self.tokens else None

    def take(self, kind, what):
        if self.k >= len(self.tokens):
            raise AlignmentError(f"file ends where {what} was expected (truncated file?)", self.path, self.last_line())
        tk, val, line = self.tokens[self.k]
        if tk != kind:
            raise AlignmentError(f"expected {what}, found {val!r}", self.path, line)
        self.k += 1
        return val, line


def parse_textgrid(text: str, path=None, tier: str | None = None) -> Alignment:
    """Parse a Praat TextGrid (long or short text format) and return the phone tier.

    The tier is ``tier`` if given, else the first whose lower-case name is in
    :data:`PHONE_TIER_NAMES`, else the only interval tier.  A tier named as in
    :data:`WORD_TIER_NAMES` becomes the word tier.  Intervals with empty text
    are gaps (silence for the encoder) and are not segments, except at the edges: the alignment
    spans the tier's ``xmin .. xmax``, so leading and trailing empty intervals (MFA writes ``""``
    for the silence up to the end of the file) become ``sil`` segments."""
    if "ooBinaryFile" in text[:100]:
        raise AlignmentError("binary TextGrid files are not supported; save as text from Praat", path, 1)
    ts = _TokenStream(_tg_tokens(text, path), path)
    ftype, line = ts.take("str", "'ooTextFile'")
    if ftype != "ooTextFile":
        raise AlignmentError(f"not a Praat text file (file type {ftype!r})", path, line)
    oclass, line = ts.take("str", "'TextGrid'")
    if oclass != "TextGrid":
        raise AlignmentError(f"object class is {oclass!r}, not 'TextGrid'", path, line)
    ts.take("num", "xmin")
    ts.take("num", "xmax")
    flag, line = ts.take("flag", "<exists>")
    tiers = []
    if flag == "<exists>":
        n_tiers, line = ts.take("num", "number of tiers")
        for _ in range(int(n_tiers)):
            cls, cline = ts.take("str", "tier class")
            name, _ = ts.take("str", "tier name")
            t_min, _ = ts.take("num", "tier xmin")
            t_max, _ = ts.take("num", "tier xmax")
            n, nline = ts.take("num", "number of intervals")
            items = []
            if cls == "IntervalTier":
                for _ in range(int(n)):
                    a, aline = ts.take("num", "interval xmin")
                    b, _ = ts.take("num", "interval xmax")
                    t, _ = ts.take("str", "interval text")
                    items.append((a, b, t, aline))
            elif cls == "TextTier":
                for _ in range(int(n)):
                    ts.take("num", "point time")
                    ts.take("str", "point mark")
            else:
                raise AlignmentError(f"unknown tier class {cls!r}", path, cline)
            tiers.append((cls, name, items, cline, int(n), t_min, t_max))
    interval_tiers = [t for t in tiers if t[0] == "IntervalTier"]
    names = [t[1] for t in tiers]
    chosen = None
    if tier is not None:
        chosen = next((t for t in interval_tiers if t[1] == tier), None)
        if chosen is None:
            raise AlignmentError(f"no interval tier named {tier!r}; tiers are {names}", path)
    else:
        for want in PHONE_TIER_NAMES:
            chosen = next((t for t in interval_tiers if t[1].strip().lower() == want), None)
            if chosen is not None:
                break
        if chosen is None and len(interval_tiers) == 1:
            chosen = interval_tiers[0]
        if chosen is None:
            raise AlignmentError(
                f"no phone tier (looked for {', '.join(PHONE_TIER_NAMES[:4])} ...); tiers are {names}; "
                "choose one with --tier NAME",
                path,
            )
    segs = _tier_segments(chosen, path)
    if not segs:
        raise AlignmentError(f"tier {chosen[1]!r} is empty (no labelled intervals)", path, chosen[3])
    segs = _tier_span(segs, chosen, path)
    words = None
    for want in WORD_TIER_NAMES:
        wt = next((t for t in interval_tiers if t[1].strip().lower() == want and t is not chosen), None)
        if wt is not None:
            words = tuple(_tier_segments(wt, path))
            break
    return Alignment(tuple(segs), words=words, path=path)


def _tier_span(segs: list[Segment], tier, path) -> list[Segment]:
    """``segs`` with ``sil`` segments from the tier's ``xmin`` to the first and from the last to
    its ``xmax``, where the tier's edges are not labelled (its span is the alignment's)."""
    t_min, t_max, line = tier[5], tier[6], tier[3]
    start, end = seconds_to_units(t_min, path, line), seconds_to_units(t_max, path, line)
    out = list(segs)
    if 0 <= start < out[0].start:
        out.insert(0, Segment(start, out[0].start, "sil", None, line))
    if end > out[-1].end:
        out.append(Segment(out[-1].end, end, "sil", None, line))
    return out


def _tier_segments(tier, path) -> list[Segment]:
    segs = []
    for a, b, t, line in tier[2]:
        if not t.strip():
            continue
        start, end = seconds_to_units(a, path, line), seconds_to_units(b, path, line)
        if end == start:
            log.warning("%s:%d: zero-length interval %r dropped", path, line, t)
            continue
        segs.append(Segment(start, end, t.strip(), None, line))
    return segs
