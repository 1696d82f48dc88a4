"""talkinghead.hmm.features: the window matrix, Δ/ΔΔ with replicated edges, the HMM frame rate."""

import numpy as np
import pytest

from talkinghead.hmm.features import delta_features, readout_matrix, split_blocks, upsample, window_matrix


def test_delta_features_match_the_written_windows_with_replicated_edges():
    rng = np.random.default_rng(0)
    C = rng.normal(size=(6, 2))
    O = delta_features(C)
    assert O.shape == (6, 6)
    P = np.vstack([C[:1], C, C[-1:]])  # c_{-1} = c_0, c_T = c_{T-1}
    np.testing.assert_allclose(O[:, :2], C)
    np.testing.assert_allclose(O[:, 2:4], 0.5 * (P[2:] - P[:-2]), atol=1e-15)
    np.testing.assert_allclose(O[:, 4:], P[2:] - 2 * P[1:-1] + P[:-2], atol=1e-15)


def test_training_features_are_the_window_matrix_used_by_generation():
    C = np.random.default_rng(1).normal(size=(9, 3))
    W = window_matrix(9)
    assert W.shape == (27, 9)
    np.testing.assert_allclose(split_blocks(delta_features(C)), W @ C)


def test_constant_trajectory_has_zero_dynamics_and_one_frame_works():
    O = delta_features(np.full((5, 2), 3.0))
    np.testing.assert_allclose(O[:, 2:], 0.0)
    np.testing.assert_allclose(delta_features(np.array([[1.0, 2.0]])), [[1.0, 2.0, 0, 0, 0, 0]])


def test_even_window_is_refused():
    with pytest.raises(ValueError, match="odd"):
        window_matrix(4, [(1.0,), (-1.0, 1.0)])


@pytest.mark.parametrize("r", [1, 3, 5])
def test_readout_inverts_upsampling_at_odd_rates(r):
    V = np.random.default_rng(2).normal(size=(7, 4))
    Vh = upsample(V, r)
    assert Vh.shape == (7 * r, 4)
    np.testing.assert_allclose(readout_matrix(7, r) @ Vh, V, atol=1e-12)


def test_upsample_interpolates_between_frame_centres():
    V = np.array([[0.0], [1.0]])
    # HMM frames of r = 2 sit at video positions -0.25, 0.25, 0.75, 1.25 (held at the edges)
    np.testing.assert_allclose(upsample(V, 2)[:, 0], [0.0, 0.25, 0.75, 1.0])
