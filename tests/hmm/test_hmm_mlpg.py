"""talkinghead.hmm.mlpg: banded MLPG against a dense solve, and its two limiting cases."""

import numpy as np
import pytest

from talkinghead.hmm.features import split_blocks, window_matrix
from talkinghead.hmm.mlpg import generate, mlpg


def _dense(mean, var):
    T = len(mean)
    W = window_matrix(T).toarray()
    M, lam = split_blocks(mean), 1.0 / split_blocks(var)
    return np.stack([np.linalg.solve(W.T @ np.diag(lam[:, d]) @ W, W.T @ (lam[:, d] * M[:, d]))
                     for d in range(M.shape[1])], axis=1)


@pytest.mark.parametrize("T", [1, 2, 3, 10, 57])
def test_banded_solution_equals_a_dense_solve(T):
    rng = np.random.default_rng(T)
    mean = rng.normal(size=(T, 12))
    var = rng.uniform(0.05, 3.0, size=(T, 12))
    np.testing.assert_allclose(mlpg(mean, var), _dense(mean, var), rtol=0, atol=1e-10)


def test_constant_static_mean_gives_a_constant_trajectory_edges_included():
    T, D = 20, 3
    rng = np.random.default_rng(0)
    mean = np.zeros((T, 3 * D))
    mean[:, :D] = [1.5, -2.0, 0.25]
    var = rng.uniform(0.1, 2.0, size=(T, 3 * D))
    c = mlpg(mean, var)
    np.testing.assert_allclose(c, np.tile([1.5, -2.0, 0.25], (T, 1)), atol=1e-12)


def test_zero_dynamic_precision_gives_the_static_means():
    T, D = 15, 2
    rng = np.random.default_rng(1)
    mean = rng.normal(size=(T, 3 * D))
    var = rng.uniform(0.1, 2.0, size=(T, 3 * D))
    var[:, D:] = np.inf
    np.testing.assert_allclose(mlpg(mean, var), mean[:, :D], atol=1e-12)


def test_dynamics_smooth_a_step():
    T = 12
    mean = np.zeros((T, 3))
    mean[T // 2:, 0] = 1.0
    c = mlpg(mean, np.ones((T, 3)))[:, 0]
    assert np.abs(np.diff(c)).max() < 0.4  # the unit jump of the means is spread over several frames
    np.testing.assert_allclose(c + c[::-1], 1.0, atol=1e-12)  # and the solution is antisymmetric


def test_factor_solve_reuses_the_cholesky_factor():
    rng = np.random.default_rng(2)
    mean, var = rng.normal(size=(9, 6)), rng.uniform(0.5, 2, size=(9, 6))
    gen = generate(mean, var)
    rhs = rng.normal(size=(9, 2))
    W = window_matrix(9).toarray()
    for d in range(2):
        P = W.T @ np.diag(gen.precision_rows[:, d]) @ W
        np.testing.assert_allclose(gen.solve(rhs)[:, d], np.linalg.solve(P, rhs[:, d]), atol=1e-10)


def test_bad_shapes_and_variances_are_refused():
    with pytest.raises(ValueError, match="blocks"):
        mlpg(np.zeros((4, 4)), np.ones((4, 4)))
    with pytest.raises(ValueError, match="positive"):
        mlpg(np.zeros((4, 3)), np.zeros((4, 3)))
