"""Tests of talkinghead.nn.layers: parameter names/shapes (torch layout), views, initialisation."""

import numpy as np
import pytest

from talkinghead.errors import NetworkError
from talkinghead.nn.layers import BLSTM, LSTM, Dense, Linear


def test_dense_specs_and_views_share_memory():
    layer = Dense(4, 3)
    assert layer.param_specs() == [("weight", (3, 4)), ("bias", (3,))]
    flat, grad = np.zeros(layer.n_params), np.zeros(layer.n_params)
    layer.bind(flat, grad)
    layer.params["bias"][:] = 7
    assert np.all(flat[-3:] == 7)
    assert np.shares_memory(layer.grads["weight"], grad)


def test_blstm_names_follow_torch_and_directions_are_adjacent():
    layer = BLSTM(5, 2, peepholes=True)
    names = [n for n, _ in layer.param_specs()]
    assert names == ["weight_ih_l0", "weight_ih_l0_reverse", "weight_hh_l0", "weight_hh_l0_reverse",
                     "bias_l0", "bias_l0_reverse", "weight_ci_l0", "weight_cf_l0", "weight_co_l0",
                     "weight_ci_l0_reverse", "weight_cf_l0_reverse", "weight_co_l0_reverse"]
    shapes = dict(layer.param_specs())
    assert shapes["weight_ih_l0"] == (8, 5) and shapes["weight_hh_l0_reverse"] == (8, 2)
    assert shapes["bias_l0"] == (8,) and shapes["weight_co_l0"] == (2,)
    assert layer.n_out == 4
    layer.bind()
    # the stacked arrays used by the fused kernel are views of the named tensors
    layer.params["weight_hh_l0_reverse"][3, 1] = 5.0
    assert layer._p["weight_hh"][1, 3, 1] == 5.0
    layer.params["weight_cf_l0_reverse"][0] = -2.0
    assert layer._p["peephole"][1, 1, 0] == -2.0
    layer.params["bias_l0_reverse"][0] = 3.0
    assert layer._p["bias"][8] == 3.0


def test_lstm_layer_names_and_output_size():
    fwd = LSTM(3, 4)
    assert [n for n, _ in fwd.param_specs()] == ["weight_ih_l0", "weight_hh_l0", "bias_l0"]
    assert fwd.n_out == 4
    rev = LSTM(3, 4, reverse=True)
    assert [n for n, _ in rev.param_specs()][0] == "weight_ih_l0_reverse"


def test_linear_is_identity_dense():
    layer = Linear(3, 2)
    layer.bind()
    rng = np.random.default_rng(0)
    layer.init_params(rng)
    X = rng.standard_normal((4, 2, 3))
    np.testing.assert_allclose(layer.forward(X), X @ layer.params["weight"].T + layer.params["bias"], rtol=1e-13)


def test_gaussian_init_scale_is_one_over_sqrt_fan_in_and_seeded():
    layer = BLSTM(400, 50)
    layer.bind()
    layer.init_params(np.random.default_rng(3))
    w = layer.params["weight_ih_l0"]
    assert abs(w.std() - 1 / np.sqrt(400)) < 0.05 / np.sqrt(400)
    assert abs(layer.params["weight_hh_l0"].std() - 1 / np.sqrt(50)) < 0.05 / np.sqrt(50)
    assert np.all(layer.params["bias_l0"] == 0)
    other = BLSTM(400, 50)
    other.bind()
    other.init_params(np.random.default_rng(3))
    np.testing.assert_array_equal(other.flat, layer.flat)
    layer.init_params(np.random.default_rng(3), std=0.1)
    assert abs(layer.params["weight_hh_l0"].std() - 0.1) < 0.01


def test_layer_errors():
    with pytest.raises(NetworkError, match="activation"):
        Dense(3, 2, activation="swish")
    with pytest.raises(NetworkError, match="positive"):
        BLSTM(3, 0)
    layer = Dense(3, 2)
    layer.bind()
    with pytest.raises(NetworkError, match="before forward"):
        layer.backward(np.zeros((1, 1, 2)))
    with pytest.raises(NetworkError, match="length"):
        layer.bind(np.zeros(3), np.zeros(3))


def test_blstm_layer_backward_fills_every_gradient_and_overwrites():
    rng = np.random.default_rng(4)
    layer = BLSTM(3, 2, peepholes=True)
    layer.bind()
    layer.flat[:] = rng.standard_normal(layer.n_params) * 0.5
    layer.grad[:] = np.nan
    X = rng.standard_normal((5, 2, 3))
    layer.forward(X, np.array([[1, 1]] * 3 + [[1, 0]] * 2))
    layer.backward(rng.standard_normal((5, 2, 4)))
    assert np.all(np.isfinite(layer.grad))


def test_lstm_backward_consume_drops_the_cache():
    """backward(consume=True) writes BPTT's errors over the cache, so the cache is gone: a second
    backward without a new forward is refused instead of silently using overwritten gates."""
    rng = np.random.default_rng(5)
    layer = BLSTM(3, 2)
    layer.bind()
    layer.flat[:] = rng.standard_normal(layer.n_params) * 0.5
    X = rng.standard_normal((4, 2, 3))
    dY = rng.standard_normal((4, 2, 4))
    layer.forward(X)
    dX = layer.backward(dY)
    g = layer.grad.copy()
    layer.forward(X)
    np.testing.assert_array_equal(layer.backward(dY, consume=True), dX)
    np.testing.assert_array_equal(layer.grad, g)
    with pytest.raises(NetworkError, match="before forward"):
        layer.backward(dY)
