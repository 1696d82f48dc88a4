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
    correlation_per_dim,
    evaluate_predictions,
    format_table,
    frame_correlations,
    rmse,
    shape_param_rmse,
    shape_rmse,
    texture_param_rmse,
    texture_rmse,
)

GRID = Path(__file__).resolve().parent / "data" / "faces" / "grid"


# ----------------------------------------------------------------------------- RMSE, per frame and pooled

def test_rmse_hand_computed_per_frame_and_pooled():
    pred = np.array([[1.0, 2.0], [3.0, 4.0]])
    true = np.array([[1.0, 0.0], [0.0, 4.0]])
    # frame errors ‖d‖² = 4 and 9 over n_a = 2: Eq. 18 averages sqrt(4/2) and sqrt(9/2)
    per_frame = (math.sqrt(2.0) + 3 / math.sqrt(2.0)) / 2
    assert appearance_rmse(pred, true) == pytest.approx(per_frame)
    assert rmse(pred, true, pooled=False) == pytest.approx(per_frame)
    # the pooled reading: root of the mean of 0, 4, 9, 0 over 4 elements (larger, by Jensen)
    assert rmse(pred, true) == pytest.approx(math.sqrt(13 / 4))
    assert appearance_rmse(pred, true, pooled=True) == pytest.approx(math.sqrt(13 / 4))
    assert math.sqrt(13 / 4) > per_frame
    assert appearance_rmse(true, true) == 0.0


def test_per_frame_rmse_averages_over_all_frames_of_all_utterances():
    a_p, a_t = np.zeros((1, 1)), np.full((1, 1), 3.0)  # one frame, error 3
    b_p, b_t = np.zeros((3, 1)), np.zeros((3, 1))      # three perfect frames
    # Σ_k Σ_t sqrt(‖d‖²/1) / Σ_k T_k = 3 / 4, not the mean of per-utterance values (1.5)
    assert appearance_rmse([a_p, b_p], [a_t, b_t]) == pytest.approx(3 / 4)
    assert rmse([a_p, b_p], [a_t, b_t]) == pytest.approx(math.sqrt(9 / 4))


def test_rmse_rejects_mismatched_input():
    with pytest.raises(NetworkError, match="sequence 1"):
        rmse([np.zeros((2, 3)), np.zeros((4, 3))], [np.zeros((2, 3)), np.zeros((5, 3))])
    with pytest.raises(NetworkError, match="2 predicted sequences but 1"):
        rmse([np.zeros((2, 3))] * 2, [np.zeros((2, 3))])
    with pytest.raises(NetworkError, match="NaN"):
        rmse(np.array([[np.nan]]), np.array([[0.0]]))


class TinyAAM:
    """A two-element appearance model small enough to do Eqs. 7-8 by hand: ``v = (v0, v1)``,
    ``b_s = v0 / r`` with r = 2 (one shape mode along (0.6, 0.8): one point, 2n = 2 coordinates),
    ``b_t = v1`` (one texture mode along (1, 0, 0): one pixel, 3P = 3 values)."""

    n_appearance_, n_shape_, n_texture_ = 2, 1, 1
    appearance_components_ = np.eye(2)
    shape_components_ = np.array([[0.6], [0.8]])
    texture_components_ = np.array([[1.0], [0.0], [0.0]], np.float32)

    def params_from_appearance(self, v):
        v = np.asarray(v, np.float64)
        return v[:, :1] / 2.0, v[:, 1:]


def test_shape_and_texture_rmse_hand_computed_on_a_tiny_aam():
    aam = TinyAAM()
    V = np.array([[1.0, 1.0], [0.0, 5.0]])
    V_hat = V + np.array([[2.0, 3.0], [4.0, 0.0]])
    # shape: Δs = (Δv0 / 2)·(0.6, 0.8), ‖Δs‖² = Δv0²/4 = 1, 4 -> sqrt(1/2), sqrt(4/2)
    assert shape_rmse(aam, V_hat, V) == pytest.approx((math.sqrt(0.5) + math.sqrt(2.0)) / 2)
    assert shape_rmse(aam, V_hat, V, pooled=True) == pytest.approx(math.sqrt(5 / 4))
    # texture: ‖Δt‖² = Δv1² = 9, 0 over 3P = 3 -> sqrt(3), 0
    assert texture_rmse(aam, V_hat, V) == pytest.approx(math.sqrt(3.0) / 2)
    assert texture_rmse(aam, V_hat, V, chunk=1, pooled=True) == pytest.approx(math.sqrt(9 / 6))
    # parameter space: |Δb_s| = 1, 2 over N_shape = 1; |Δb_t| = 3, 0 over N_texture = 1
    assert shape_param_rmse(aam, V_hat, V) == pytest.approx(1.5)
    assert texture_param_rmse(aam, V_hat, V) == pytest.approx(1.5)
    m = evaluate_predictions(aam, [V_hat[:1], V_hat[1:]], [V[:1], V[1:]], chunk=1)
    assert m["shape_rmse"] == pytest.approx((math.sqrt(0.5) + math.sqrt(2.0)) / 2)
    assert m["texture_rmse"] == pytest.approx(math.sqrt(3.0) / 2)
    assert m["appearance_rmse"] == pytest.approx((math.sqrt(13 / 2) + math.sqrt(16 / 2)) / 2)
    assert m["pooled_appearance_rmse"] == pytest.approx(math.sqrt(29 / 4))
    assert m["pooled_shape_rmse"] == pytest.approx(math.sqrt(5 / 4))
    assert m["pooled_texture_rmse"] == pytest.approx(math.sqrt(9 / 6))
    assert m["shape_param_rmse"] == m["texture_param_rmse"] == pytest.approx(1.5)
    assert m["n_frames"] == 2 and m["n_utterances"] == 2


# ----------------------------------------------------------------------------- correlation

def test_correlation_is_the_mean_of_per_frame_correlations_across_dimensions():
    t = np.array([1.0, 2.0, 3.0])
    V = np.stack([t, t, t])                            # three frames, three dimensions each
    V_hat = np.stack([[1.0, 3.0, 2.0],                 # r = (−1·−1 + 0 + 1·0) / sqrt(2 · 2) = 0.5
                      [7.0, 7.0, 7.0],                 # constant prediction: the frame counts 0
                      2 * t + 5])                      # an affine map of the truth: r = 1
    np.testing.assert_allclose(frame_correlations(V_hat, V), [0.5, 0.0, 1.0])
    assert correlation(V_hat, V) == pytest.approx(0.5)
    assert correlation(-V, V) == pytest.approx(-1.0)
    # a constant true frame also counts 0; frames of several utterances are pooled
    assert correlation([V_hat[:1], np.ones((1, 3))], [V[:1], np.ones((1, 3))]) == pytest.approx(0.25)


def test_a_constant_predictor_scores_zero_per_frame_but_is_undefined_per_dimension():
    rng = np.random.default_rng(0)
    V = rng.normal(size=(50, 6))
    const = np.zeros_like(V)                           # each frame's prediction constant across dims
    assert correlation(const, V) == 0.0
    assert math.isnan(correlation_per_dim(const, V))


def test_correlation_per_dim_pools_frames_and_skips_constant_dimensions():
    rng = np.random.default_rng(0)
    T = [rng.normal(size=(5, 3)), rng.normal(size=(7, 3))]
    P = [t + 0.3 * rng.normal(size=t.shape) for t in T]
    Pc, Tc = np.vstack(P), np.vstack(T)
    want = np.mean([np.corrcoef(Pc[:, d], Tc[:, d])[0, 1] for d in range(3)])
    assert correlation_per_dim(P, T) == pytest.approx(want, rel=1e-12)
    # per frame: np.corrcoef of each row pair, averaged over the 12 frames
    want_frame = np.mean([np.corrcoef(p, t)[0, 1] for p, t in zip(Pc, Tc)])
    assert correlation(P, T) == pytest.approx(want_frame, rel=1e-12)
    t = np.array([1.0, 2.0, 3.0, 5.0])
    Pd = np.stack([t, np.full(4, 7.0)], axis=1)        # second dimension constant in the prediction
    assert correlation_per_dim(Pd, np.stack([t, t ** 2], axis=1)) == pytest.approx(1.0)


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
    # Eqs. 16-17: the root per frame of the reconstructed landmarks / textures, then the mean
    want_s = np.mean([math.sqrt(np.mean((a - b) ** 2)) for a, b in shapes])
    want_t = np.mean([math.sqrt(np.mean((a - b) ** 2)) for a, b in texs])
    assert shape_rmse(aam, V_hat, V) == pytest.approx(want_s, rel=1e-5)
    assert texture_rmse(aam, V_hat, V, chunk=16) == pytest.approx(want_t, rel=1e-5)
    pooled_s = math.sqrt(np.mean([np.mean((a - b) ** 2) for a, b in shapes]))
    assert shape_rmse(aam, V_hat, V, pooled=True) == pytest.approx(pooled_s, rel=1e-5)
    # parameter space: b_s, b_t of Eq. 6 inverted, per frame
    bs = [(aam.params_from_appearance(a[None])[0], aam.params_from_appearance(b[None])[0]) for a, b in zip(V_hat, V)]
    want_bs = np.mean([math.sqrt(np.mean((a - b) ** 2)) for a, b in bs])
    assert shape_param_rmse(aam, V_hat, V) == pytest.approx(want_bs, rel=1e-9)
    # split into utterances: the same frame average
    parts = [slice(0, 30), slice(30, 75)]
    assert shape_rmse(aam, [V_hat[p] for p in parts], [V[p] for p in parts]) == pytest.approx(want_s, rel=1e-5)
    assert shape_rmse(aam, V, V) == 0.0 and texture_rmse(aam, V, V) == 0.0


def test_metrics_refuse_the_wrong_aam(grid_aam):
    aam, V = grid_aam
    with pytest.raises(AAMError, match="appearance vectors have 5 entries"):
        shape_rmse(aam, V[:, :5], V[:, :5])
    with pytest.raises(AAMError, match="appearance vectors have 5 entries"):
        evaluate_predictions(aam, V[:, :5], V[:, :5])


def test_evaluate_predictions_and_table(grid_aam):
    aam, V = grid_aam
    m = evaluate_predictions(aam, [V + 1.0], [V])
    assert set(METRICS) <= set(m) and m["n_frames"] == 75 and m["n_utterances"] == 1
    assert m["appearance_rmse"] == pytest.approx(1.0) == m["pooled_appearance_rmse"]
    # a shifted prediction: each frame's vector is the truth plus a constant, r = 1 per frame
    assert m["correlation"] == pytest.approx(1.0) and m["correlation_per_dim"] == pytest.approx(1.0)
    const = evaluate_predictions(aam, [np.tile(V.mean(0), (75, 1))], [V])
    assert const["correlation_per_dim"] is None and -1 <= const["correlation"] <= 1
    assert const["pooled_shape_rmse"] >= const["shape_rmse"] > 0
    table = format_table({"shifted": m, "mean": const, "undefined": {"correlation": None}})
    lines = table.splitlines()
    assert lines[0].split()[0] == "system" and len(lines) == 5
    assert lines[2].startswith("shifted") and "1.000" in lines[2]
    assert lines[4].rstrip().endswith("-")  # an undefined value
    pooled = format_table({"mean": const}, metrics=("pooled_shape_rmse", "correlation_per_dim"))
    assert "pooled shape" in pooled and pooled.splitlines()[2].rstrip().endswith("-")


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


def test_paired_bootstrap_against_a_hand_computed_case():
    from talkinghead.evaluate import paired_bootstrap

    # two utterances of 10 frames; per-frame means of A - B: 0.1 and 0.3.  Resampling two
    # utterances gives {1,1} (p 1/4): 0.1, {1,2} (1/2): 0.2, {2,2} (1/4): 0.3, so the 2.5 and
    # 97.5 percentiles are exactly 0.1 and 0.3, and the difference on both is 0.2
    a, b, n = [5.0, 7.0], [4.0, 4.0], [10, 10]
    diff, lo, hi = paired_bootstrap(a, b, n, n_boot=4000, seed=3)
    assert diff == pytest.approx(0.2) and lo == pytest.approx(0.1) and hi == pytest.approx(0.3)
    # frame-weighted: 10 and 30 frames with means -1 and +1: the whole is (−10 + 30) / 40 = 0.5
    diff, lo, hi = paired_bootstrap([-10.0, 30.0], [0.0, 0.0], [10, 30], n_boot=4000, seed=0)
    assert diff == pytest.approx(0.5) and lo == pytest.approx(-1.0) and hi == pytest.approx(1.0)
    # seeded, and pairing cancels what both systems share: a common per-utterance offset changes nothing
    again = paired_bootstrap([-10.0 + 100, 30.0 - 50], [100.0, -50.0], [10, 30], n_boot=4000, seed=0)
    assert again == pytest.approx((diff, lo, hi))
    with pytest.raises(Exception, match="equal-length"):
        paired_bootstrap([1.0], [1.0, 2.0], [1, 1])


def test_per_utterance_sums_give_the_metrics(grid_aam):
    aam, V = grid_aam
    rng = np.random.default_rng(0)
    parts = [V[:30], V[30:]]
    pred = [p + rng.normal(0, 3, p.shape) for p in parts]
    m = evaluate_predictions(aam, pred, parts, per_utterance=True)
    pu = m["per_utterance"]
    assert pu["n_frames"] == [30, 45]
    for k in METRICS:  # Σ S_k / Σ T_k is the metric; one utterance alone is its own metric
        assert sum(pu[k]) / 75 == pytest.approx(m[k])
        assert pu[k][0] / 30 == pytest.approx(evaluate_predictions(aam, pred[:1], parts[:1])[k])
