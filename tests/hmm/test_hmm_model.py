"""talkinghead.hmm.model: segments from L, hts_engine duration splitting, back-off, the file."""

import json
import zipfile

import numpy as np
import pytest

from hmm_data import PHONES, make_utterance
from talkinghead.errors import ModelFileError, NetworkError
from talkinghead.fileio import save_npz
from talkinghead.hmm.model import GLOBAL, HMMWarning, PhoneHMMs, load_hmms, phone_segments, state_durations


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(3)
    data = [make_utterance(rng) for _ in range(10)]
    return PhoneHMMs(max_iter=3).fit([d[0] for d in data], [d[1] for d in data], PHONES), data


def test_phone_segments_split_on_context_and_on_a_falling_state():
    K = 2
    L = np.zeros((5, 3 * K + 3), np.float32)
    # frames: phone 1 (states 0, 2), phone 1 again (state 0: a new phone), phone 0 (two frames)
    for t, (l, c, r, s) in enumerate([(0, 1, 1, 0), (0, 1, 1, 2), (0, 1, 1, 0), (1, 0, 0, 0), (1, 0, 0, 1)]):
        L[t, [l, K + c, 2 * K + r, 3 * K + s]] = 1
    segs = phone_segments(L, K)
    assert [(s.start, s.end, s.current) for s in segs] == [(0, 2, 1), (2, 3, 1), (3, 5, 0)]
    with pytest.raises(NetworkError, match="default layout"):
        phone_segments(L[:, :-1], K)


def test_state_durations_follow_hts_engine():
    mean, var = np.array([1.0, 2.0, 4.0, 2.0, 1.0]), np.array([1.0, 1.0, 2.0, 1.0, 1.0])
    d = state_durations(10, mean, var)  # rho = 0: the means themselves
    np.testing.assert_array_equal(d, [1, 2, 4, 2, 1])
    d = state_durations(16, mean, var)  # rho = 1: m + var
    np.testing.assert_array_equal(d, [2, 3, 6, 3, 2])
    for n in (5, 7, 23, 41):
        d = state_durations(n, mean, var)
        assert d.sum() == n and d.min() >= 1
    np.testing.assert_array_equal(state_durations(2, mean, var), [0, 1, 1, 0, 0])  # fewer frames than states


def test_predict_gives_one_vector_per_frame_and_backs_off_with_a_warning(trained):
    h, data = trained
    L = data[0][0]
    (V,) = h.predict([L])
    assert V.shape == (len(L), 3) and np.isfinite(V).all()
    # drop 'k' from the models: an utterance with 'k' now warns and uses the global model
    k = PHONES.index("k")
    h2 = load_hmms_copy(h)
    del h2.index_["k"]
    L_k = next(d[0] for d in data if (d[0][:, len(PHONES) + k] > 0).any())
    with pytest.warns(HMMWarning, match="'k'|: k"):
        (V2,) = h2.predict([L_k])
    assert np.isfinite(V2).all()


def load_hmms_copy(h):
    import copy

    return copy.deepcopy(h)


def test_file_round_trip(trained, tmp_path):
    h, data = trained
    h.meta = {"pipeline": {"name": "HMM-mono"}}
    h.save(tmp_path / "hmm.npz")
    g = load_hmms(tmp_path / "hmm.npz")
    assert g.names_ == h.names_ and g.phones_ == PHONES and GLOBAL in g.index_ and g.meta == h.meta
    np.testing.assert_array_equal(g.means_, h.means_)
    L = data[1][0]
    np.testing.assert_allclose(g.predict([L])[0], h.predict([L])[0], atol=1e-12)
    with zipfile.ZipFile(tmp_path / "hmm.npz") as z:
        assert all(n.endswith(".npy") for n in z.namelist())


def test_wrong_old_and_corrupt_files_are_clear_errors(trained, tmp_path):
    h, _ = trained
    h.save(tmp_path / "hmm.npz")
    arrays, meta = dict(np.load(tmp_path / "hmm.npz")), None
    meta = json.loads(arrays.pop("__meta__").tobytes())
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ModelFileError, match="text.npz.*not an .npz"):
        load_hmms(tmp_path / "text.npz")
    save_npz(tmp_path / "net.npz", {"x": np.zeros(1)}, {"format": "talkinghead.nn.model", "version": 1})
    with pytest.raises(ModelFileError, match="net.npz.*expected a 'talkinghead.hmm' file"):
        load_hmms(tmp_path / "net.npz")
    save_npz(tmp_path / "old.npz", arrays, dict(meta, version=0))
    with pytest.raises(ModelFileError, match="old.npz.*version 0 is not supported"):
        load_hmms(tmp_path / "old.npz")
    bad = dict(arrays, means=arrays["means"][:, :2])
    save_npz(tmp_path / "bad.npz", bad, meta)
    with pytest.raises(ModelFileError, match="bad.npz.*'means' has shape"):
        load_hmms(tmp_path / "bad.npz")
    save_npz(tmp_path / "nan.npz", dict(arrays, variances=-arrays["variances"]), meta)
    with pytest.raises(ModelFileError, match="nan.npz.*non-positive variances"):
        load_hmms(tmp_path / "nan.npz")


def test_untrained_model_is_a_clear_error():
    with pytest.raises(NetworkError, match="not trained"):
        PhoneHMMs().predict([np.zeros((3, 18))])
