"""Fixtures of the HMM tests (data: hmm_data.py)."""

import numpy as np
import pytest

from hmm_data import make_utterance


@pytest.fixture
def tiny_data():
    rng = np.random.default_rng(0)
    data = [make_utterance(rng) for _ in range(12)]
    return [d[0] for d in data], [d[1] for d in data]
