"""Corpus manifest, validation and the stored split (talkinghead.corpus.format)."""

import json
import shutil

import numpy as np
import pytest

from talkinghead.corpus.format import MANIFEST_NAME, Corpus, make_split, read_manifest, write_manifest
from talkinghead.errors import CorpusError


# ----------------------------------------------------------------------------- split

def test_split_sizes_and_disjoint():
    ids = [f"u{i:03d}" for i in range(593)]
    s = make_split(ids, seed=3)
    assert [len(s[k]) for k in ("train", "valid", "test")] == [474, 60, 59]  # round(.8n), round(.9n) - round(.8n), rest
    allids = s["train"] + s["valid"] + s["test"]
    assert sorted(allids) == ids and len(set(allids)) == len(ids)


def test_split_deterministic_and_order_free():
    ids = [f"u{i}" for i in range(50)]
    a = make_split(ids, seed=11)
    b = make_split(list(reversed(ids)), seed=11)
    assert a == b
    c = make_split(ids, seed=12)
    assert c != a


def test_split_rejects_bad_fractions_and_duplicates():
    with pytest.raises(ValueError):
        make_split(["a", "b"], 0, (0.5, 0.5, 0.5))
    with pytest.raises(ValueError):
        make_split(["a", "a"], 0)


# ----------------------------------------------------------------------------- open / validate

def test_open_generated_corpus(tiny_corpus):
    c = Corpus.open(tiny_corpus, validate="full")
    assert len(c) == 3 and c.fps == 25.0 and c.frame_size == (360, 288)
    sizes = {k: len(c.split(k)) for k in ("train", "valid", "test")}
    assert sum(sizes.values()) == 3
    for u in c:
        lm = u.load_landmarks()
        assert lm.shape == (u.n_frames, 68, 2)
        assert u.audio is None
    assert c.n_frames == sum(u.n_frames for u in c)
    d = c.describe()
    assert d["utterances"] == 3 and d["source"]["kind"] == "synthetic"


def _copy(tiny_corpus, tmp_path):
    dst = tmp_path / "c"
    shutil.copytree(tiny_corpus, dst, ignore=shutil.ignore_patterns("cache"))
    return dst


def test_landmark_count_mismatch_is_named(tiny_corpus, tmp_path):
    root = _copy(tiny_corpus, tmp_path)
    m = read_manifest(root)
    u = m["utterances"][0]
    lm = np.load(root / u["landmarks"])
    np.save(root / u["landmarks"], lm[:-3])
    with pytest.raises(CorpusError) as e:
        Corpus.open(root)
    assert u["id"] in str(e.value) and "landmarks" in str(e.value)


def test_alignment_outside_tolerance(tiny_corpus, tmp_path):
    root = _copy(tiny_corpus, tmp_path)
    m = read_manifest(root)
    u = m["utterances"][1]
    path = root / u["alignment"]
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-3]) + "\n")  # drop the last phones: ends frames too early
    with pytest.raises(CorpusError, match="alignment ends at frame"):
        Corpus.open(root)
    # the manifest-only level still opens
    assert len(Corpus.open(root, validate="none")) == 3


def test_missing_video(tiny_corpus, tmp_path):
    root = _copy(tiny_corpus, tmp_path)
    m = read_manifest(root)
    (root / m["utterances"][2]["video"]).unlink()
    with pytest.raises(CorpusError, match="video is missing"):
        Corpus.open(root)


def test_split_must_match_utterances(tiny_corpus, tmp_path):
    root = _copy(tiny_corpus, tmp_path)
    m = json.loads((root / MANIFEST_NAME).read_text())
    dropped = m["utterances"].pop()
    (root / MANIFEST_NAME).write_text(json.dumps(m))
    with pytest.raises(CorpusError, match="stored split does not match"):
        Corpus.open(root, validate="none")
    c = Corpus.__new__(Corpus)
    Corpus.__init__(c, root, m)
    c.resplit(seed=5)
    c2 = Corpus.open(root, validate="none")
    assert dropped["id"] not in sum((c2.manifest["split"][k] for k in ("train", "valid", "test")), [])
    assert c2.split_seed == 5


def test_bad_manifest_messages(tmp_path):
    (tmp_path / MANIFEST_NAME).write_text('{"format": "talkinghead-corpus",\n "version": 1,\n oops}')
    with pytest.raises(CorpusError) as e:
        Corpus.open(tmp_path)
    assert str(tmp_path / MANIFEST_NAME) in str(e.value) and ":3" in str(e.value)
    (tmp_path / MANIFEST_NAME).write_text(json.dumps({"format": "talkinghead-corpus", "version": 99}))
    with pytest.raises(CorpusError, match="version 99 is not supported"):
        Corpus.open(tmp_path)
    with pytest.raises(CorpusError, match="not a corpus directory"):
        Corpus.open(tmp_path / "does-not-exist")
    (tmp_path / "empty").mkdir()
    with pytest.raises(CorpusError, match="no corpus.json"):
        Corpus.open(tmp_path / "empty")


def test_write_manifest_sorts_and_stores_split(tmp_path):
    entries = [{"id": i, "video": f"v/{i}.mp4", "landmarks": f"l/{i}.npy", "alignment": f"a/{i}.lab",
                "n_frames": 10} for i in ("c", "a", "b")]
    m = write_manifest(tmp_path, "x", 25, (10, 8), "arpabet", entries, seed=1)
    assert [u["id"] for u in m["utterances"]] == ["a", "b", "c"]
    assert read_manifest(tmp_path)["split"] == m["split"]


def test_split_properties_hypothesis():
    hyp = pytest.importorskip("hypothesis")
    st = pytest.importorskip("hypothesis.strategies")

    @hyp.settings(max_examples=60, deadline=None)
    @hyp.given(st.sets(st.text(min_size=1, max_size=6), min_size=1, max_size=80), st.integers(0, 2**31 - 1))
    def check(ids, seed):
        ids = list(ids)
        s = make_split(ids, seed)
        parts = s["train"] + s["valid"] + s["test"]
        assert sorted(parts) == sorted(ids)
        assert len(s["train"]) == round(0.8 * len(ids))
        assert make_split(list(reversed(ids)), seed) == s

    check()


# ----------------------------------------------------------------------------- ids and paths (issue 13.4)

@pytest.mark.parametrize("bad", ["../escape", "/tmp/abs", "a/b", ".hidden", "..", "", "a b", "x\\y", "é", "x" * 129])
def test_unsafe_utterance_ids_are_refused_naming_them(tiny_corpus, tmp_path, bad):
    root = _copy(tiny_corpus, tmp_path)
    m = json.loads((root / MANIFEST_NAME).read_text())
    old = m["utterances"][0]["id"]
    m["utterances"][0]["id"] = bad
    for k in ("train", "valid", "test"):
        m["split"][k] = [bad if i == old else i for i in m["split"][k]]
    (root / MANIFEST_NAME).write_text(json.dumps(m))
    with pytest.raises(CorpusError, match="utterance id .* is not allowed") as e:
        Corpus.open(root, validate="none")
    assert repr(bad) in str(e.value)


@pytest.mark.parametrize("key", ["video", "landmarks", "alignment", "audio"])
@pytest.mark.parametrize("where", ["../outside.npy", "/etc/hostname", "video/../../outside.npy"])
def test_manifest_paths_must_stay_inside_the_corpus(tiny_corpus, tmp_path, key, where):
    root = _copy(tiny_corpus, tmp_path)
    m = json.loads((root / MANIFEST_NAME).read_text())
    m["utterances"][1][key] = where
    (root / MANIFEST_NAME).write_text(json.dumps(m))
    with pytest.raises(CorpusError, match="outside the corpus directory") as e:
        Corpus.open(root, validate="none")
    assert m["utterances"][1]["id"] in str(e.value) and key in str(e.value)


def test_safe_ids_and_inner_dotdot_paths_still_open(tiny_corpus, tmp_path):
    root = _copy(tiny_corpus, tmp_path)
    m = json.loads((root / MANIFEST_NAME).read_text())
    u = m["utterances"][0]
    u["video"] = "landmarks/../" + u["video"]  # stays inside: fine
    (root / MANIFEST_NAME).write_text(json.dumps(m))
    assert len(Corpus.open(root)) == 3


def test_cli_train_on_a_corpus_with_a_traversing_id_exits_2_and_writes_nothing_outside(tiny_corpus, tmp_path, capsys):
    from talkinghead.cli import main

    root = _copy(tiny_corpus, tmp_path)
    m = json.loads((root / MANIFEST_NAME).read_text())
    old = m["utterances"][0]["id"]
    bad = "../../../victim"
    m["utterances"][0]["id"] = bad
    for k in ("train", "valid", "test"):
        m["split"][k] = [bad if i == old else i for i in m["split"][k]]
    (root / MANIFEST_NAME).write_text(json.dumps(m))
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["train", str(root), "-o", str(tmp_path / "run"), "--epochs", "1", "--hidden", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and repr(bad) in err and "not allowed" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("key, value, message", [
    ("fps", True, r"'fps' has the wrong type \(bool: true\)"),          # JSON true is 1 to Python
    ("fps", 1e308, "fps must be at most 1000 frames per second"),        # alignments ending at frame inf
    ("frame_size", [True, True], r"frame_size must be \[width, height\] in pixels, found \[true, true\]"),
    ("tolerance_frames", -3, "tolerance_frames must be a whole number of frames >= 0, found -3"),
    ("tolerance_frames", "two", 'tolerance_frames must be a whole number of frames >= 0, found "two"'),
    ("tolerance_frames", True, "tolerance_frames must be a whole number of frames >= 0, found true"),
])
def test_manifest_numbers_of_the_wrong_kind_are_one_line_naming_the_entry(tiny_corpus, tmp_path, capsys, key, value,
                                                                           message):
    from talkinghead.cli import main

    root = _copy(tiny_corpus, tmp_path)
    m = json.loads((root / MANIFEST_NAME).read_text())
    m[key] = value
    (root / MANIFEST_NAME).write_text(json.dumps(m))
    with pytest.raises(CorpusError, match=message):
        Corpus.open(root, validate="none")
    assert main(["corpus", "info", str(root)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and str(root / MANIFEST_NAME) in err
