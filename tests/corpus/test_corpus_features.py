"""Streaming L/V features with the cache (talkinghead.corpus.features)."""

import os

import numpy as np
import pytest

from talkinghead.corpus.features import FeatureExtractor, LabelSettings, aam_fingerprint, build_aam
from talkinghead.corpus.format import Corpus
from talkinghead.labels import label_dim


@pytest.fixture(scope="module")
def corpus(tiny_corpus):
    return Corpus.open(tiny_corpus)


@pytest.fixture(scope="module")
def small_aam(corpus):
    return build_aam(corpus, "train", sample=60, n_shape=8, n_texture=12, n_appearance=10, seed=0)


def test_labels_only(corpus, tmp_path):
    fx = FeatureExtractor(None, cache_dir=tmp_path)
    ids, Ls, Vs = fx.load(corpus)
    assert ids == [u.id for u in corpus]
    for u, L, V in zip(corpus, Ls, Vs):
        assert L.shape == (u.n_frames, label_dim()) and V is None
        # exactly one current phone and one state per frame
        K = (label_dim() - 3) // 3
        assert np.all(L[:, K:2 * K].sum(1) == 1) and np.all(L[:, 3 * K:].sum(1) == 1)


def test_features_with_aam_and_cache(corpus, small_aam, tmp_path):
    fx = FeatureExtractor(small_aam, cache_dir=tmp_path)
    u = corpus.split("train")[0]
    L, V = fx.utterance(corpus, u)
    assert V.shape == (u.n_frames, small_aam.n_appearance_)
    assert np.all(np.isfinite(V)) and V.std(axis=0).min() > 0
    path = fx.directory(corpus) / f"{u.id}.npz"
    assert path.exists()
    mtime = path.stat().st_mtime_ns
    L2, V2 = fx.utterance(corpus, u)
    assert path.stat().st_mtime_ns == mtime  # served from the cache
    assert np.array_equal(L, L2) and np.array_equal(V, V2)
    # the cache gives what a fresh computation gives
    L3, V3 = FeatureExtractor(small_aam, cache=False).utterance(corpus, u)
    assert np.allclose(V, V3) and np.array_equal(L, L3)


def test_cache_key_follows_model_and_settings(corpus, small_aam, tmp_path):
    a = FeatureExtractor(small_aam, cache_dir=tmp_path)
    b = FeatureExtractor(small_aam, labels=LabelSettings(keep_short_phones=True), cache_dir=tmp_path)
    c = FeatureExtractor(None, cache_dir=tmp_path)
    assert len({a.key(corpus), b.key(corpus), c.key(corpus)}) == 3
    other = build_aam(corpus, "train", sample=40, n_shape=8, n_texture=12, n_appearance=10, seed=1)
    assert aam_fingerprint(other) != aam_fingerprint(small_aam)


def test_changed_source_file_is_recomputed(tiny_corpus, tmp_path):
    import shutil

    root = tmp_path / "c"
    shutil.copytree(tiny_corpus, root, ignore=shutil.ignore_patterns("cache"))
    corpus = Corpus.open(root)
    fx = FeatureExtractor(None)
    u = corpus.utterances[0]
    L, _ = fx.utterance(corpus, u)
    path = fx.directory(corpus) / f"{u.id}.npz"
    assert path.parent.parent == root / "cache" / "features"
    # rewrite the alignment with every phone replaced by silence: the cached L must not be reused
    lines = u.alignment.read_text().splitlines()
    u.alignment.write_text("\n".join(" ".join(ln.split()[:2] + ["pau"]) for ln in lines) + "\n")
    st = u.alignment.stat()
    os.utime(u.alignment, ns=(st.st_atime_ns, st.st_mtime_ns + 10_000_000))
    L2, _ = fx.utterance(corpus, u)
    assert not np.array_equal(L, L2)
