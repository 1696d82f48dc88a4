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
