"""Small helpers shared by the subcommand modules of the ``talkinghead`` command line."""

from __future__ import annotations


def count_or_fraction(text: str) -> int | float | None:
    """argparse type for a number of model components: ``"66"`` -> 66 (a count),
    ``"0.99"`` -> 0.99 (a fraction of the energy), ``"all"`` / ``"none"`` -> None (keep all).

    Anything else raises ``ValueError``, which argparse reports as a one-line usage error."""
    if text.lower() in ("all", "none"):
        return None
    try:
        return int(text)
    except ValueError:
        return float(text)


def int_range(low: int, high: int | None = None):
    """argparse type factory: an integer ``low <= n`` (``<= high`` when given), else a one-line
    usage error naming the bounds, e.g. ``type=int_range(1)`` for a count, ``int_range(0, 51)`` for x264's crf."""
    import argparse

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


def positive_float(text: str) -> float:
    """argparse type for a rate or scale that must be > 0 (``--fps``, ``--time-scale``)."""
    import argparse

    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not x > 0 or x == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return x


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


def non_negative_float(text: str) -> float:
    """argparse type for a tolerance that may be 0 (``--min-delta``)."""
    import argparse

    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not x >= 0 or x == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text}")
    return x


non_negative_float.__name__ = "float"
