"""talkinghead.evaluate: the Table 3 metrics on hand-computed cases and against a real AAM's
reconstructions (built from the GRID fixture clip in tests/data/faces), and the frame-wise baseline."""

import math
from pathlib import Path

import numpy as np
import pytest

from talkinghead.errors import AAMError, NetworkError
from talkinghead.evaluate import (
    METRICS,
    PhoneMeanBaseline,
    appearance_rmse,
    correlation,
    evaluate_predictions,
    format_table,
    rmse,
    shape_rmse,
    texture_rmse,
)

GRID = Path(__file__).resolve().parent / "data" / "faces" / "grid"


# ----------------------------------------------------------------------------- plain RMSE

def test_rmse_hand_computed():
    pred = np.array([[1.0, 2.0], [3.0, 4.0]])
    true = np.array([[1.0, 0.0], [0.0, 4.0]])
    # squared errors 0, 4, 9, 0 over 4 elements
    assert rmse(pred, true) == pytest.approx(math.sqrt(13 / 4))
    assert appearance_rmse(pred, true) == rmse(pred, true)
    assert rmse(true, true) == 0.0


def test_rmse_pools_frames_over_utterances():
    a_p, a_t = np.zeros((1, 1)), np.full((1, 1), 3.0)  # one frame, error 3
    b_p, b_t = np.zeros((3, 1)), np.zeros((3, 1))      # three perfect frames
    pooled = rmse([a_p, b_p], [a_t, b_t])
    assert pooled == pytest.approx(math.sqrt(9 / 4))   # not the mean of per-utterance RMSEs (1.5)
    assert pooled == pytest.approx(rmse(np.vstack([a_p, b_p]), np.vstack([a_t, b_t])))


def test_rmse_rejects_mismatched_input():
    with pytest.raises(NetworkError, match="sequence 1"):
        rmse([np.zeros((2, 3)), np.zeros((4, 3))], [np.zeros((2, 3)), np.zeros((5, 3))])
    with pytest.raises(NetworkError, match="2 predicted sequences but 1"):
        rmse([np.zeros((2, 3))] * 2, [np.zeros((2, 3))])
    with pytest.raises(NetworkError, match="NaN"):
        rmse(np.array([[np.nan]]), np.array([[0.0]]))


# ----------------------------------------------------------------------------- correlation

def test_correlation_hand_cases():
    t = np.array([1.0, 2.0, 3.0])
    # r([1,2,3], [1,3,2]) = (−1·−1 + 0 + 1·0) / sqrt(2 · 2) = 0.5
    assert correlation(np.array([[1.0], [3.0], [2.0]]), t[:, None]) == pytest.approx(0.5)
    # an affine map of the truth has r = 1 in that dimension, a negated one r = −1: mean 0
    P = np.stack([2 * t + 5, -t], axis=1)
    T = np.stack([t, t], axis=1)
    assert correlation(P, T) == pytest.approx(0.0)
    assert correlation(P[:, :1], T[:, :1]) == pytest.approx(1.0)


def test_correlation_skips_constant_dimensions_and_constant_predictor_is_undefined():
    t = np.array([1.0, 2.0, 3.0, 5.0])
    P = np.stack([t, np.full(4, 7.0)], axis=1)           # second dimension constant in the prediction
    T = np.stack([t, t ** 2], axis=1)
    assert correlation(P, T) == pytest.approx(1.0)
    assert math.isnan(correlation(np.full((4, 2), 3.0), T))


def test_correlation_pools_frames():
    rng = np.random.default_rng(0)
    T = [rng.normal(size=(5, 3)), rng.normal(size=(7, 3))]
    P = [t + 0.3 * rng.normal(size=t.shape) for t in T]
    Pc, Tc = np.vstack(P), np.vstack(T)
    want = np.mean([np.corrcoef(Pc[:, d], Tc[:, d])[0, 1] for d in range(3)])
    assert correlation(P, T) == pytest.approx(want, rel=1e-12)


# ----------------------------------------------------------------------------- with a real AAM

@pytest.fixture(scope="module")
def grid_aam():
    """A small AAM of the real GRID clip bbaf2n (frames 0..39) and the V of all its 75 frames."""
    from talkinghead.aam import AAM, read_landmark_sequence
    from talkinghead.video import read_frames

    if not (GRID / "bbaf2n.mpg").exists():
        pytest.skip("GRID fixture bbaf2n missing")
    frames, lm = read_frames(GRID / "bbaf2n.mpg"), read_landmark_sequence(GRID / "bbaf2n")
    aam = AAM.build(iter(frames[:40]), lm[:40], n_shape=6, n_texture=12, n_appearance=8)
    V = aam.project_sequence(iter(frames), lm)
    return aam, V


def test_shape_and_texture_rmse_equal_explicit_reconstructions(grid_aam):
    aam, V = grid_aam
    rng = np.random.default_rng(3)
    V_hat = V + rng.normal(scale=V.std(axis=0), size=V.shape) * 0.5
    shapes = [(aam.reconstruct(a)[0], aam.reconstruct(b)[0]) for a, b in zip(V_hat, V)]
    texs = [(aam.reconstruct(a)[1], aam.reconstruct(b)[1]) for a, b in zip(V_hat, V)]
    want_s = math.sqrt(np.mean([np.mean((a - b) ** 2) for a, b in shapes]))
    want_t = math.sqrt(np.mean([np.mean((a - b) ** 2) for a, b in texs]))
    assert shape_rmse(aam, V_hat, V) == pytest.approx(want_s, rel=1e-5)
    assert texture_rmse(aam, V_hat, V, chunk=16) == pytest.approx(want_t, rel=1e-5)
    # split into utterances: same pooled numbers
    parts = [slice(0, 30), slice(30, 75)]
    assert shape_rmse(aam, [V_hat[p] for p in parts], [V[p] for p in parts]) == pytest.approx(want_s, rel=1e-5)
    assert shape_rmse(aam, V, V) == 0.0 and texture_rmse(aam, V, V) == 0.0


def test_metrics_refuse_the_wrong_aam(grid_aam):
    aam, V = grid_aam
    with pytest.raises(AAMError, match="appearance vectors have 5 entries"):
        shape_rmse(aam, V[:, :5], V[:, :5])


def test_evaluate_predictions_and_table(grid_aam):
    aam, V = grid_aam
    m = evaluate_predictions(aam, [V + 1.0], [V])
    assert set(METRICS) <= set(m) and m["n_frames"] == 75 and m["n_utterances"] == 1
    assert m["appearance_rmse"] == pytest.approx(1.0)
    assert m["correlation"] == pytest.approx(1.0)
    const = evaluate_predictions(aam, [np.tile(V.mean(0), (75, 1))], [V])
    assert const["correlation"] is None
    table = format_table({"shifted": m, "mean": const})
    lines = table.splitlines()
    assert lines[0].split()[0] == "system" and len(lines) == 4
    assert lines[2].startswith("shifted") and "1.000" in lines[2]
    assert lines[3].rstrip().endswith("-")  # undefined correlation


# ----------------------------------------------------------------------------- baseline

def _labels(cur, state, K=2):
    """Default-layout labels [left K | current K | right K | state 3] for given current phones / states."""
    L = np.zeros((len(cur), 3 * K + 3), np.float32)
    L[np.arange(len(cur)), K + np.asarray(cur)] = 1
    L[np.arange(len(cur)), 3 * K + np.asarray(state)] = 1
    L[:, 0] = 1  # left phone: irrelevant to the baseline
    L[:, 2 * K] = 1
    return L


def test_phone_mean_baseline_hand_computed_means_and_backoff():
    # phone 0: state 0 frames V = 1, 3 (mean 2); state 1 frame V = 10; phone 1 never seen
    L = _labels([0, 0, 0], [0, 0, 1])
    V = np.array([[1.0], [3.0], [10.0]])
    b = PhoneMeanBaseline().fit([L], [V])
    assert b.n_phones_ == 2
    assert b.state_means_[0, 0, 0] == 2.0 and b.state_means_[0, 1, 0] == 10.0
    assert b.phone_means_[0, 0] == pytest.approx(14 / 3)
    assert b.global_mean_[0] == pytest.approx(14 / 3)
    test = _labels([0, 0, 0, 1], [0, 1, 2, 0])
    (pred,) = b.predict([test])
    # (0, 0) and (0, 1) seen; (0, 2) backs off to phone 0's mean; phone 1 to the global mean
    np.testing.assert_allclose(pred[:, 0], [2.0, 10.0, 14 / 3, 14 / 3])
    (pred_phone,) = PhoneMeanBaseline(use_state=False).fit([L], [V]).predict([test])
    np.testing.assert_allclose(pred_phone[:, 0], [14 / 3] * 4)


def test_phone_mean_baseline_beats_global_mean_on_phone_dependent_data():
    rng = np.random.default_rng(5)
    K = 4
    means = rng.normal(scale=5, size=(K, 3, 2))
    cur, state = rng.integers(0, K, 400), rng.integers(0, 3, 400)
    V = means[cur, state] + rng.normal(size=(400, 2))
    L = _labels(cur, state, K)
    b = PhoneMeanBaseline(n_phones=K).fit([L[:300]], [V[:300]])
    pred = b.predict([L[300:]])
    assert rmse(pred, [V[300:]]) < 0.5 * rmse([np.tile(b.global_mean_, (100, 1))], [V[300:]])


def test_phone_mean_baseline_errors():
    with pytest.raises(NetworkError, match="not fitted"):
        PhoneMeanBaseline().predict([np.zeros((2, 9))])
    with pytest.raises(NetworkError, match="cannot infer K"):
        PhoneMeanBaseline().fit([np.zeros((2, 10))], [np.zeros((2, 1))])
    b = PhoneMeanBaseline().fit([_labels([0], [0])], [np.zeros((1, 1))])
    with pytest.raises(NetworkError, match="expected"):
        b.predict([np.zeros((3, 5))])
