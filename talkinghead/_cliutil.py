"""Small helpers shared by the subcommand modules of the ``talkinghead`` command line."""

from __future__ import annotations

import argparse
import contextlib


def count_or_fraction(text: str) -> int | float | None:
    """argparse type for a number of model components: ``"66"`` -> 66 (a count >= 1),
    ``"0.99"`` -> 0.99 (a fraction of the energy, 0 < f <= 1), ``"all"`` / ``"none"`` -> None (keep all).

    Anything else (``-3``, ``0``, ``1.5``, ``nan``) is a one-line argparse usage error."""
    import math

    if text.lower() in ("all", "none"):
        return None
    try:
        n = int(text)
    except ValueError:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a count, a fraction or 'all', got {text!r}") from None
        if not (math.isfinite(x) and 0 < x <= 1):
            raise argparse.ArgumentTypeError(f"a fraction of the energy must be in (0, 1], got {text}")
        return x
    if n < 1:
        raise argparse.ArgumentTypeError(f"a count of components must be >= 1, got {n}")
    return n


count_or_fraction.__name__ = "count or fraction"


def int_range(low: int, high: int | None = None):
    """argparse type factory: an integer ``low <= n`` (``<= high`` when given), else a one-line
    usage error naming the bounds, e.g. ``type=int_range(1)`` for a count, ``int_range(0, 51)`` for x264's crf."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if n < low or (high is not None and n > high):
            bounds = f"between {low} and {high}" if high is not None else f">= {low}"
            raise argparse.ArgumentTypeError(f"must be {bounds}, got {n}")
        return n

    parse.__name__ = "int"
    return parse


def float_range(low: float | None = None, high: float | None = None, low_inclusive: bool = False,
                high_inclusive: bool = True):
    """argparse type factory: a finite number in the interval from ``low`` to ``high`` (open or
    closed at each end as told; None = unbounded), else a one-line usage error naming the bounds,
    e.g. ``float_range(0, 1000)`` for a frame rate, ``float_range(0, low_inclusive=True)`` for a width."""
    import math

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        ok = math.isfinite(x)
        if ok and low is not None:
            ok = x >= low if low_inclusive else x > low
        if ok and high is not None:
            ok = x <= high if high_inclusive else x < high
        if not ok:
            lo = "" if low is None else f"{'>=' if low_inclusive else '>'} {low:g}"
            hi = "" if high is None else f"{'<=' if high_inclusive else '<'} {high:g}"
            raise argparse.ArgumentTypeError(f"must be a finite number {' and '.join(b for b in (lo, hi) if b)}, "
                                             f"got {text}")
        return x

    parse.__name__ = "number"
    return parse


def positive_float(text: str) -> float:
    """argparse type for a scale that must be > 0 and finite (``--time-scale``, ``--sd``)."""
    return _POSITIVE(text)


_POSITIVE = float_range(0)
positive_float.__name__ = "float"


def shape_weight(text: str):
    """argparse type for the AAM's shape weight of Eq. 6 (``--shape-weight``): ``"cootes"``,
    ``"none"`` or a positive number; anything else is a one-line usage error."""
    import argparse

    if text.lower() in ("cootes", "none"):
        return text.lower()
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'cootes', 'none' or a positive number, got {text!r}") from None
    if not x > 0 or x == float("inf"):
        raise argparse.ArgumentTypeError(f"must be 'cootes', 'none' or a positive number, got {text}")
    return x


shape_weight.__name__ = "shape weight"


#: argparse type of a tolerance that may be 0 (``--min-delta``).
non_negative_float = float_range(0, low_inclusive=True)
non_negative_float.__name__ = "float"


#: argparse type of a frame rate: 0 < fps <= 1000 (a larger rate would only exhaust memory).
frame_rate = float_range(0, 1000)
frame_rate.__name__ = "fps"


def examples(*lines: str) -> str:
    """An argparse ``epilog`` of example command lines, shown as written at the end of ``--help``
    (see :class:`HelpFormatter`): ``examples("talkinghead labels a.lab --npy L.npy")``."""
    return ("example:" if len(lines) == 1 else "examples:") + "".join(f"\n  {ln}" for ln in lines)


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, except that lines of a description or epilog starting with a space
    (example commands, :func:`examples`) are kept as written; other lines are wrapped as usual."""

    def _fill_text(self, text, width, indent):
        wrap = super()._fill_text
        return "\n".join(indent + line if line.startswith(" ") else wrap(line, width, indent)
                         for line in text.splitlines())


def apply_formatter(parser) -> None:
    """Give ``parser`` and all its subcommand parsers :class:`HelpFormatter` (called once on
    the whole ``talkinghead`` parser, so each module's ``epilog=examples(...)`` shows as written)."""
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                apply_formatter(sub)


@contextlib.contextmanager
def max_seconds_hint():
    """Re-raise a :class:`~talkinghead.errors.DurationError` (an alignment beyond the one-hour cap)
    with the option that raises the cap, for commands that have ``--max-seconds``."""
    from talkinghead.errors import DurationError

    try:
        yield
    except DurationError as exc:
        raise DurationError(f"{exc.reason}; --max-seconds allows more", exc.path, exc.line) from None
