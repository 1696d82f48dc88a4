"""Tests of talkinghead.nn.functional: padding, validators, activations, dense, LSTM / fused BLSTM
and BPTT.

The LSTM forward of a padded batch is compared with the readable reference
(talkinghead.nn.reference) run on each sequence alone; backward passes with central differences.
tests/nn/test_nn_reference.py holds every fast path to the reference at 1e-12.
"""

import numpy as np
import pytest

from talkinghead.errors import NetworkError
from talkinghead.nn import functional as Fn
from talkinghead.nn import reference as R
from talkinghead.nn.gradcheck import numeric_gradient, relative_error


def _params(rng, D, H, peep=False, scale=0.6, suffix="_l0"):
    """One direction's tensors under the layers' names (suffix "_l0" or "_l0_reverse")."""
    p = {f"weight_ih{suffix}": rng.standard_normal((4 * H, D)) * scale,
         f"weight_hh{suffix}": rng.standard_normal((4 * H, H)) * scale,
         f"bias{suffix}": rng.standard_normal(4 * H) * scale}
    if peep:
        for k in "ifo":
            p[f"weight_c{k}{suffix}"] = rng.standard_normal(H) * scale
    return p


def _sfx(reverse):
    return "_l0_reverse" if reverse else "_l0"


def test_pad_batch_and_unpad_round_trip():
    rng = np.random.default_rng(0)
    seqs = [rng.standard_normal((t, 3)) for t in (4, 1, 6)]
    X, mask = Fn.pad_batch(seqs)
    assert X.shape == (6, 3, 3) and mask.shape == (6, 3) and mask.dtype == bool
    assert mask.sum(axis=0).tolist() == [4, 1, 6]
    assert np.all(X[~mask] == 0)
    for a, b in zip(Fn.unpad(X, mask), seqs):
        np.testing.assert_array_equal(a, b)
    assert Fn.pad_batch(seqs, dtype=np.float32)[0].dtype == np.float32


@pytest.mark.parametrize("bad", [[], [np.zeros((0, 3))], [np.zeros((2, 3)), np.zeros((2, 4))], [np.zeros(3)]])
def test_pad_batch_rejects_bad_input(bad):
    with pytest.raises(NetworkError):
        Fn.pad_batch(bad)


@pytest.mark.parametrize("name", ["sigmoid", "tanh", "relu", "identity"])
def test_activation_gradients_match_central_differences(name):
    rng = np.random.default_rng(1)
    a = rng.standard_normal(50) * 2
    a[np.abs(a) < 1e-2] = 0.5   # keep relu away from its kink
    dy = rng.standard_normal(50)
    y = Fn.ACTIVATIONS[name](a)
    analytic = Fn.activation_grad(name, y, dy)
    numeric = numeric_gradient(lambda: float(np.sum(Fn.ACTIVATIONS[name](a) * dy)), a, range(50))
    assert relative_error(analytic, numeric).max() < 1e-8


def test_sigmoid_is_the_logistic_function_and_does_not_overflow():
    x = np.array([-1000.0, -3.0, 0.0, 2.5, 1000.0])
    with np.errstate(over="raise"):
        y = Fn.sigmoid(x)
    np.testing.assert_allclose(y[1:4], 1 / (1 + np.exp(-x[1:4])), rtol=1e-14)
    assert y[0] == 0.0 and y[-1] == 1.0


def test_unknown_activation_is_refused():
    with pytest.raises(NetworkError, match="softsign"):
        Fn.dense_forward(np.zeros((2, 1, 3)), {"weight": np.zeros((2, 3)), "bias": np.zeros(2)}, "softsign")


@pytest.mark.parametrize("activation", ["tanh", "sigmoid", "relu", "identity"])
def test_dense_forward_backward(activation):
    rng = np.random.default_rng(2)
    X = rng.standard_normal((3, 2, 4))
    p = {"weight": rng.standard_normal((5, 4)), "bias": rng.standard_normal(5)}
    R = rng.standard_normal((3, 2, 5))
    Y, cache = Fn.dense_forward(X, p, activation)
    np.testing.assert_allclose(Y, Fn.ACTIVATIONS[activation](X @ p["weight"].T + p["bias"]), rtol=1e-13)
    dX, g = Fn.dense_backward(R, cache)

    def loss():
        return float(np.sum(Fn.dense_forward(X, p, activation)[0] * R))

    for name in ("weight", "bias"):
        num = numeric_gradient(loss, p[name], range(p[name].size))
        assert relative_error(g[name].ravel(), num).max() < 1e-7, name
    num = numeric_gradient(loss, X, range(X.size))
    assert relative_error(dX.ravel(), num).max() < 1e-7


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("peep", [False, True])
def test_lstm_forward_of_a_padded_batch_is_each_sequence_alone(reverse, peep):
    rng = np.random.default_rng(3)
    D, H = 3, 4
    p = _params(rng, D, H, peep, suffix=_sfx(reverse))
    seqs = [rng.standard_normal((t, D)) for t in (5, 2, 7, 1)]
    X, mask = Fn.pad_batch(seqs)
    Y, _ = Fn.lstm_forward(X, mask, p, reverse=reverse)
    for b, x in enumerate(seqs):
        alone = R.lstm_forward(x[:, None, :], None, p, reverse=reverse)[0][:, 0]
        np.testing.assert_allclose(Y[: len(x), b], alone, rtol=1e-12, atol=1e-13)
        assert np.all(Y[len(x):, b] == 0), "padded frames must output zeros"


def test_blstm_forward_is_concat_of_two_directions():
    rng = np.random.default_rng(4)
    D, H = 3, 2
    pf, pb = _params(rng, D, H, True), _params(rng, D, H, True, suffix="_l0_reverse")
    X, mask = Fn.pad_batch([rng.standard_normal((t, D)) for t in (4, 6)])
    Y, cache = Fn.blstm_forward(X, mask, {**pf, **pb})
    Yf, cf = Fn.lstm_forward(X, mask, pf)
    Yb, cb = Fn.lstm_forward(X, mask, pb, reverse=True)
    np.testing.assert_allclose(Y, np.concatenate([Yf, Yb], axis=-1), rtol=1e-13, atol=1e-14)
    dY = rng.standard_normal(Y.shape)
    dX, g = Fn.blstm_backward(dY, cache)
    dXf, gf = Fn.lstm_backward(dY[..., :H], cf)
    dXb, gb = Fn.lstm_backward(dY[..., H:], cb)
    np.testing.assert_allclose(dX, dXf + dXb, rtol=1e-12, atol=1e-14)
    assert sorted(g) == sorted({**gf, **gb}) == sorted({**pf, **pb})
    for name, v in {**gf, **gb}.items():
        np.testing.assert_allclose(g[name], v, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("peep", [False, True])
def test_lstm_backward_matches_central_differences_on_masked_batch(reverse, peep):
    rng = np.random.default_rng(5)
    D, H = 2, 3
    p = _params(rng, D, H, peep, suffix=_sfx(reverse))
    X, mask = Fn.pad_batch([rng.standard_normal((t, D)) for t in (4, 1, 3)])
    R = rng.standard_normal((4, 3, H)) * mask[..., None]
    Y, cache = Fn.lstm_forward(X, mask, p, reverse=reverse)
    dX, g = Fn.lstm_backward(R, cache)
    assert set(g) == set(p)

    def loss():
        return float(np.sum(Fn.lstm_forward(X, mask, p, reverse=reverse)[0] * R))

    for name in p:
        num = numeric_gradient(loss, p[name], range(p[name].size))
        assert relative_error(g[name].ravel(), num).max() < 1e-7, name
    num = numeric_gradient(loss, X, range(X.size))
    assert relative_error(dX.ravel(), num).max() < 1e-7
    assert np.all(dX[~mask] == 0), "padded frames carry no error"


def test_lstm_rejects_bad_shapes():
    rng = np.random.default_rng(6)
    p = _params(rng, 3, 2)
    with pytest.raises(NetworkError, match="time-major"):
        Fn.lstm_forward(np.zeros((4, 3)), None, p)
    with pytest.raises(NetworkError, match="input features"):
        Fn.lstm_forward(np.zeros((4, 1, 5)), None, p)
    with pytest.raises(NetworkError, match="mask"):
        Fn.lstm_forward(np.zeros((4, 2, 3)), np.ones((4, 3)), p)
    partial = dict(p, weight_ci_l0=np.zeros(2))
    with pytest.raises(NetworkError, match="peepholes"):
        Fn.lstm_forward(np.zeros((4, 2, 3)), None, partial)
