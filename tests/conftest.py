"""Fixtures shared across test areas."""

import pytest

from talkinghead.cli import main


@pytest.fixture(scope="session")
def hmm_runs(tmp_path_factory):
    """A six-utterance corpus of the built-in speaker (no audio), an FB-4 network trained for one
    epoch on a small AAM (``net/``) and the HMM baseline trained ``--like`` it (``hmm/``, 3 ML
    passes, 2 MGE epochs).  Used by tests/hmm and tests/experiments."""
    from talkinghead.corpus.build import synthesize_corpus
    from talkinghead.pipeline import train

    root = tmp_path_factory.mktemp("hmmrun")
    synthesize_corpus(root / "corpus", n_utterances=6, seed=3, use_festival=False, jobs=1, progress=False)
    train(root / "corpus", root / "net", topology="FB", n_hidden=4, epochs=1, aam_sample=200,
          aam_params={"n_shape": 0.95, "n_texture": 6, "n_appearance": 0.95}, progress=False)
    assert main(["baseline", "train", str(root / "corpus"), "-o", str(root / "hmm"), "--like", str(root / "net"),
                 "--mge-epochs", "2", "--max-iter", "3"]) == 0
    return root
