"""talkinghead.hmm.tree / questions / tree_train: the MDL gain by hand, the first question on two
synthetic context classes, unseen contexts reach a leaf, the tree file."""

import math

import numpy as np
import pytest

from hmm_data import PHONES, make_utterance
from talkinghead.errors import ModelFileError
from talkinghead.fileio import save_npz
from talkinghead.hmm.model import PhoneHMMs, PhoneSegment, load_hmms
from talkinghead.hmm.questions import PHONE_CLASSES, questions_for
from talkinghead.hmm.tree import Question, build_tree, split_gains
from talkinghead.labels.phoneset import ARPABET_PHONES


def _stats(occ, means, variances):
    occ, means, variances = (np.asarray(x, float) for x in (occ, means, variances))
    return occ, occ[:, None] * means, occ[:, None] * (variances + means ** 2)


def test_mdl_split_gain_by_hand():
    """Four items of 10 frames, E = 1: means 0, 0, 4, 4, each variance 1.  Pooled: mean 2,
    variance 1 + 4 = 5; split in two: variance 1 each side.  The log-likelihood gain is
    ½·40·log 5 − ½·20·log 1 · 2 = 20 log 5, and the MDL penalty α·(2E/2)·log Γ = α log 40."""
    occ, first, second = _stats([10, 10, 10, 10], [[0], [0], [4], [4]], [[1], [1], [1], [1]])
    masks = np.array([[True, True, False, False], [True, False, True, False]])
    floor = np.array([1e-6])
    g = split_gains(occ, first, second, masks, floor, penalty=math.log(40), min_occupancy=0)
    assert g[0] == pytest.approx(20 * math.log(5) - math.log(40), rel=1e-12)
    # the other split: each side has means 0 and 4 (variance 5), no gain at all
    assert g[1] == pytest.approx(-math.log(40), rel=1e-12)
    contexts = np.array([[0, 0, 0], [0, 0, 1], [0, 0, 2], [0, 0, 3]])
    qs = [Question("R-01", 2, frozenset({0, 1})), Question("R-02", 2, frozenset({0, 2}))]
    tree, leaf = build_tree(contexts, occ, first, second, qs, floor)
    assert tree.n_leaves == 2 and tree.question[0] == 0 and leaf.tolist() == [0, 0, 1, 1]
    # a scale factor above 20 log 5 / log 40 (= 8.72) makes the split too dear
    alpha = 20 * math.log(5) / math.log(40)
    assert build_tree(contexts, occ, first, second, qs, floor, mdl_factor=alpha * 0.99)[0].n_leaves == 2
    assert build_tree(contexts, occ, first, second, qs, floor, mdl_factor=alpha * 1.01)[0].n_leaves == 1
    assert build_tree(contexts, occ, first, second, qs, floor, min_occupancy=21)[0].n_leaves == 1


def test_the_question_that_separates_two_context_classes_is_asked_first():
    """Triphone states whose mean depends on whether the right phone is bilabial (p, b, m), plus a
    smaller effect of the current phone: the root asks R-Bilabial."""
    rng = np.random.default_rng(0)
    K = len(ARPABET_PHONES)
    contexts = rng.integers(0, K, size=(600, 3))
    bilabial = np.isin(contexts[:, 2], [ARPABET_PHONES.index(p) for p in ("p", "b", "m")])
    means = (5.0 * bilabial + 0.3 * rng.normal(size=K)[contexts[:, 1]])[:, None] + np.zeros((1, 2))
    occ, first, second = _stats(rng.integers(5, 30, size=600), means, np.ones((600, 2)))
    qs = questions_for(list(ARPABET_PHONES))
    tree, leaf = build_tree(contexts, occ, first, second, qs, np.full(2, 1e-3))
    assert qs[tree.question[0]].name == "R-Bilabial"
    assert tree.n_leaves >= 3  # and it goes on to the current phone's effect


def test_question_table_covers_the_phone_set():
    K = list(ARPABET_PHONES) + ["sil"]
    sets = {n: set(m.split()) for n, m in PHONE_CLASSES.items()}
    assert set().union(*sets.values()) == set(K)
    for p in K:  # every phone is exactly one of silence, vowel, consonant
        assert sum(p in sets[n] for n in ("Silence", "Vowel", "Consonant")) == 1, p
    assert sets["Voiced_Consonant"] | sets["Unvoiced_Consonant"] == sets["Consonant"]
    assert sets["Front_Vowel"] | sets["Central_Vowel"] | sets["Back_Vowel"] == sets["Vowel"]
    qs = questions_for(K)
    assert {q.name for q in qs} >= {"L-Vowel", "C-Bilabial", "R-Rounded", "C-aa", "R-sil"}
    assert len({q.name for q in qs}) == len(qs)


@pytest.fixture(scope="module")
def tree_model():
    rng = np.random.default_rng(5)
    data = [make_utterance(rng) for _ in range(12)]
    Ls, Vs = [d[0] for d in data], [d[1] for d in data]
    return PhoneHMMs(context="tree", training="baum-welch", min_occupancy=5, bw_iter=2, embedded_iter=2,
                     max_iter=3).fit(Ls, Vs, PHONES), Ls


def test_an_unseen_triphone_reaches_a_leaf(tree_model, recwarn):
    h, Ls = tree_model
    seen = set()
    for L in Ls:
        from talkinghead.hmm.model import phone_segments

        seen |= {(s.left, s.current, s.right) for s in phone_segments(L, len(PHONES))}
    unseen = next((l, c, r) for l in range(5) for c in range(1, 5) for r in range(5) if (l, c, r) not in seen)
    states, dur = h.segment_states([PhoneSegment(0, 3, *unseen)])
    assert states.shape == (1, 5) and 0 <= dur[0] < len(h.dur_mean_)
    assert np.all((states >= 0) & (states < len(h.means_)))
    # every state position's tree gives a state of its own position
    for j in range(5):
        assert h.names_[states[0, j]].startswith(f"s{j + 1}.")
    (V,) = h.predict([Ls[0]])
    assert np.isfinite(V).all() and not [w for w in recwarn if "never seen" in str(w.message)]
    info = h.describe()
    assert [t["tree"] for t in info["trees"]] == ["state 1", "state 2", "state 3", "state 4", "state 5", "duration"]
    assert sum(t["leaves"] for t in info["trees"][:5]) == len(h.means_)


def test_tree_file_round_trip_and_corrupt_trees(tree_model, tmp_path):
    h, Ls = tree_model
    h.save(tmp_path / "tree.npz")
    g = load_hmms(tmp_path / "tree.npz")
    assert g.context == "tree" and g.training == "baum-welch" and len(g.trees_) == 6
    assert [q.name for q in g.questions_] == [q.name for q in h.questions_]
    np.testing.assert_allclose(g.predict([Ls[1]])[0], h.predict([Ls[1]])[0], atol=1e-12)
    arrays = dict(np.load(tmp_path / "tree.npz"))
    import json

    meta = json.loads(arrays.pop("__meta__").tobytes())
    bad = dict(arrays, tree_yes=arrays["tree_yes"] + 10_000)
    save_npz(tmp_path / "bad.npz", bad, meta)
    with pytest.raises(ModelFileError, match="bad.npz.*outside"):
        load_hmms(tmp_path / "bad.npz")
    save_npz(tmp_path / "noq.npz", arrays, {k: v for k, v in meta.items() if k != "questions"})
    with pytest.raises(ModelFileError, match="noq.npz.*questions"):
        load_hmms(tmp_path / "noq.npz")


def test_version_1_files_still_load():
    """A file written by the version-1 writer (tests/data/hmm/README.md) loads as Viterbi-trained
    triphones and synthesises what it did when it was written."""
    from pathlib import Path

    d = Path(__file__).resolve().parents[1] / "data" / "hmm"
    h = load_hmms(d / "v1_tri.npz")
    assert h.context == "tri" and h.training == "viterbi" and h.meta == {"pipeline": {"name": "HMM-tri"}}
    want = np.load(d / "v1_tri_expected.npz")
    np.testing.assert_allclose(h.predict([want["L"]])[0], want["V_hat"], atol=1e-10)
