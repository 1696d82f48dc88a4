"""The :class:`Alignment` type: an ordered list of timed phone segments.

Times are integers in HTK units of 100 ns (``10_000_000`` per second), as in
HTK/HTS label files.  Every reader converts seconds to these units with
:func:`seconds_to_units`, which *rounds* the exact decimal value (never
truncates), so ``0.1750`` s is exactly ``1_750_000``.

An alignment may be *phone level* (one segment per phone, ``state is None``)
or *state level* (HTS five-state labels: consecutive segments of one phone
carry state indices 2..6).  :meth:`Alignment.phone_level` merges the states
into phones.  An optional word tier holds :class:`Segment` objects whose
``phone`` field is the word.

Validation (done on construction): at least one segment, ``0 <= start < end``
for each, segments in time order and not overlapping.  Gaps are allowed (the
frame encoder treats them as silence).
"""

from __future__ import annotations

import dataclasses
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from typing import Iterable, Sequence

from talkinghead.errors import AlignmentError

#: HTK time units per second (one unit is 100 ns).
UNITS_PER_SECOND = 10_000_000


def seconds_to_units(seconds, path=None, line: int | None = None) -> int:
    """Convert a time in seconds (a decimal string or a number) to 100 ns units.

    The decimal string is converted exactly (``decimal.Decimal``) and then
    rounded to the nearest unit (ties to even), so no value is truncated by
    binary floating point: ``"0.1750" -> 1750000``.  Raises
    :class:`AlignmentError` naming ``path``/``line`` for a non-number.
    """
    try:
        d = Decimal(str(seconds).strip()) if not isinstance(seconds, Decimal) else seconds
        if not d.is_finite():
            raise InvalidOperation
        return int((d * UNITS_PER_SECOND).to_integral_value(rounding=ROUND_HALF_EVEN))
    except (InvalidOperation, ValueError):
        raise AlignmentError(f"not a time in seconds: {seconds!r}", path, line) from None


def units_to_seconds_str(units: int) -> str:
    """Write 100 ns units as an exact decimal string of seconds (7 decimals),
    e.g. ``1750000 -> "0.1750000"``; :func:`seconds_to_units` inverts it exactly."""
    units = int(units)
    sign = "-" if units < 0 else ""
    q, r = divmod(abs(units), UNITS_PER_SECOND)
    return f"{sign}{q}.{r:07d}"


@dataclasses.dataclass(frozen=True)
class Segment:
    """One labelled interval ``[start, end)`` in 100 ns units.

    ``phone`` is the symbol as read (or, for a word tier, the word);
    ``state`` is the HTS state index (2..6) for state-level labels, else None;
    ``line`` is the 1-based line of the source file it came from (for error
    messages), or None.  ``line`` does not take part in equality.
    """

    start: int
    end: int
    phone: str
    state: int | None = None
    line: int | None = dataclasses.field(default=None, compare=False)

    @property
    def duration(self) -> int:
        """Length in 100 ns units."""
        return self.end - self.start


def validate_segments(segments: Sequence[Segment], path=None, what: str = "segment") -> None:
    """Check that ``segments`` is non-empty, each has ``0 <= start < end``, and they
    are in time order without overlap.  Raises :class:`AlignmentError` naming the
    file and the line of the offending segment."""
    if len(segments) == 0:
        raise AlignmentError(f"no {what}s (empty alignment)", path)
    prev = None
    for seg in segments:
        if seg.start < 0:
            raise AlignmentError(f"{what} {seg.phone!r} starts at a negative time ({seg.start})", path, seg.line)
        if seg.end <= seg.start:
            raise AlignmentError(
                f"{what} {seg.phone!r} has end {seg.end} <= start {seg.start} (empty or negative length)",
                path,
                seg.line,
            )
        if prev is not None and seg.start < prev.end:
            raise AlignmentError(
                f"{what} {seg.phone!r} starts at {seg.start}, before the previous {what} "
                f"{prev.phone!r} ends ({prev.end}): overlapping or out of order",
                path,
                seg.line,
            )
        prev = seg


@dataclasses.dataclass(frozen=True)
class Alignment:
    """A validated, time-ordered sequence of phone :class:`Segment` s.

    Attributes
    ----------
    segments : tuple of Segment
        Phone (or HTS state) segments, time ordered, non-overlapping.
    words : tuple of Segment or None
        Optional word tier (``Segment.phone`` holds the word).
    path : str or None
        The file it was read from (used in error messages).
    alphabet : str or None
        A hint from the reader about the phone symbols ("sampa" for MBROLA
        ``.pho``); None lets the phone set detect it.
    """

    segments: tuple
    words: tuple | None = None
    path: str | None = None
    alphabet: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "segments", tuple(self.segments))
        if self.words is not None:
            object.__setattr__(self, "words", tuple(self.words))
        if self.path is not None:
            object.__setattr__(self, "path", str(self.path))
        validate_segments(self.segments, self.path)
        if self.words is not None and len(self.words) > 0:
            validate_segments(self.words, self.path, what="word")
        self._check_states()

    def _check_states(self) -> None:
        """State-level labels: every run of one phone has increasing state indices."""
        states = [s.state for s in self.segments]
        if all(s is None for s in states):
            return
        if any(s is None for s in states):
            bad = next(s for s in self.segments if s.state is None)
            raise AlignmentError(
                f"mixed phone-level and state-level labels (segment {bad.phone!r} has no [state] suffix)",
                self.path,
                bad.line,
            )

    # ------------------------------------------------------------------ views
    @classmethod
    def from_phones(cls, phones: Iterable[tuple], path=None, words=None) -> "Alignment":
        """Build from ``(start, end, phone)`` tuples in 100 ns units."""
        return cls(tuple(Segment(int(a), int(b), str(p)) for a, b, p in phones), words=words, path=path)

    @property
    def start(self) -> int:
        """Start of the first segment (100 ns units)."""
        return self.segments[0].start

    @property
    def end(self) -> int:
        """End of the last segment (100 ns units)."""
        return self.segments[-1].end

    @property
    def duration_seconds(self) -> float:
        """End time in seconds (alignments are measured from time 0)."""
        return self.end / UNITS_PER_SECOND

    @property
    def is_state_level(self) -> bool:
        """True for HTS state-level labels (segments carry ``state``)."""
        return self.segments[0].state is not None

    @property
    def phones(self) -> list[str]:
        """The phone symbols of :meth:`phone_level`, in order."""
        return [s.phone for s in self.phone_level().segments]

    def __len__(self) -> int:
        return len(self.segments)

    def phone_level(self) -> "Alignment":
        """Merge HTS state segments into phone segments.

        A new phone starts when the symbol changes or the state index does not
        increase (so two adjacent identical phones stay two phones).  Returns
        ``self`` for a phone-level alignment.
        """
        if not self.is_state_level:
            return self
        merged: list[Segment] = []
        cur, last_state = None, -1
        for seg in self.segments:
            if cur is not None and seg.phone == cur.phone and seg.state > last_state and seg.start == cur.end:
                cur = dataclasses.replace(cur, end=seg.end)
            else:
                if cur is not None:
                    merged.append(cur)
                cur = Segment(seg.start, seg.end, seg.phone, None, seg.line)
            last_state = seg.state
        merged.append(cur)
        return Alignment(tuple(merged), self.words, self.path, self.alphabet)

    def with_phones(self, phones: Sequence[str]) -> "Alignment":
        """A copy with the segment symbols replaced by ``phones`` (same length)."""
        if len(phones) != len(self.segments):
            raise AlignmentError(f"{len(phones)} phones given for {len(self.segments)} segments", self.path)
        segs = tuple(dataclasses.replace(s, phone=p) for s, p in zip(self.segments, phones))
        return Alignment(segs, self.words, self.path, self.alphabet)

    def summary(self) -> str:
        """One line: number of phones, duration and first few symbols."""
        ph = self.phones
        head = " ".join(ph[:12]) + (" ..." if len(ph) > 12 else "")
        kind = "state-level" if self.is_state_level else "phone-level"
        return f"{len(ph)} phones ({kind}), {self.duration_seconds:.3f} s: {head}"


def scale_alignment(alignment: Alignment, factor: float, offset_units: int = 0, clip: bool = False) -> Alignment:
    """A copy of ``alignment`` with every time ``t`` replaced by ``round(t · factor) - offset_units``
    (``clip``: negative times become 0).  ``factor`` converts a file's time unit to 100 ns
    (GRID ``.align``: 400; the CLI's ``--time-scale``)."""
    lo = 0 if clip else -(1 << 62)

    def seg(s):
        return Segment(max(int(round(s.start * factor)) - offset_units, lo),
                       max(int(round(s.end * factor)) - offset_units, lo), s.phone, s.state, s.line)

    words = None if alignment.words is None else tuple(seg(w) for w in alignment.words)
    return Alignment(tuple(seg(s) for s in alignment.segments), words=words, path=alignment.path,
                     alphabet=alignment.alphabet)


#: The shortest mean phone of real speech this package accepts, in seconds: fast speech runs at
#: ~15 phones a second (~67 ms each); a mean under 10 ms means the file's time unit was misread.
MIN_MEAN_SEGMENT_S = 0.010


def check_time_unit(alignment: Alignment, what: str = "alignment") -> None:
    """Refuse an alignment too fast to be speech (mean phone under :data:`MIN_MEAN_SEGMENT_S`):
    an :class:`AlignmentError` naming the file and suggesting ``--time-scale`` (GRID ``.align``:
    400), instead of a video of one frame.  States of a state-level alignment count as one phone."""
    if alignment.is_state_level:
        alignment = alignment.phone_level()
    n = len(alignment.segments)
    mean_s = (alignment.end - alignment.start) / max(n, 1) / UNITS_PER_SECOND
    if n and mean_s < MIN_MEAN_SEGMENT_S:
        raise AlignmentError(
            f"{what} lasts {alignment.duration_seconds:.4f} s for {n} segments ({1000 * mean_s:.2f} ms each): "
            "its times are not in 100 ns units; pass --time-scale (multiplier to 100 ns, GRID .align: 400)",
            alignment.path)
