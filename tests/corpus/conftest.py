"""Shared fixtures of the corpus tests: one tiny synthetic corpus, generated once per test session."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
GRID = REPO / "tests" / "data" / "faces" / "grid"


@pytest.fixture(scope="session")
def tiny_corpus(tmp_path_factory):
    """Three ARCTIC utterances of the built-in speaker, no audio, one worker (the shipped timings)."""
    from talkinghead.corpus.build import synthesize_corpus

    root = tmp_path_factory.mktemp("corpus") / "synth3"
    synthesize_corpus(root, n_utterances=3, seed=7, use_festival=False, jobs=1, progress=False)
    return root


@pytest.fixture(scope="session")
def grid_dir():
    if not GRID.exists():
        pytest.skip("GRID fixtures (tests/data/faces/grid) are missing")
    return GRID
