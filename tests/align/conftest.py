"""Fixtures of the alignment tests: the GRID clips in tests/data/faces/grid and one aligner."""

from pathlib import Path

import pytest

GRID = Path(__file__).resolve().parents[1] / "data" / "faces" / "grid"


@pytest.fixture(scope="session")
def grid_dir():
    if not GRID.exists():
        pytest.skip("GRID fixtures (tests/data/faces/grid) are missing")
    return GRID


@pytest.fixture(scope="session")
def aligner():
    from talkinghead.align import PocketsphinxAligner

    return PocketsphinxAligner()
