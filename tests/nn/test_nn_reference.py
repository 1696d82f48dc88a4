"""talkinghead.nn.reference, the readable LSTM / BLSTM / dense / SSE, and every fast path held to it.

1. The reference itself against central differences (float64, every element, a loss that weights
   every output differently, non-zero random biases and peepholes, masked variable-length batches,
   both directions).
2. The fast kernels against the reference at 1e-12 in float64, without torch: the training kernel
   (layer forward + backward, ``consume`` False and True), the synthesis kernel (``infer``), the
   functional entry points, masked and unmasked, forward and reverse, peepholes on and off,
   T = 1, B = 1, networks of 1-3 hidden layers (``Network.forward/backward/loss_and_grad``).
"""

import numpy as np
import pytest

from talkinghead.nn import Network, pad_batch
from talkinghead.nn import functional as Fn
from talkinghead.nn import loss as L
from talkinghead.nn import optim
from talkinghead.nn import reference as R
from talkinghead.nn.gradcheck import numeric_gradient, randomize_parameters, relative_error
from talkinghead.nn.layers import BLSTM, LSTM

TOL = 1e-12


def _layer(kind, D, H, peep, rng):
    layer = {"L": lambda: LSTM(D, H, peepholes=peep), "Lr": lambda: LSTM(D, H, peepholes=peep, reverse=True),
             "B": lambda: BLSTM(D, H, peepholes=peep)}[kind]()
    layer.bind(dtype=np.float64)
    layer.flat[...] = 0.5 * rng.standard_normal(layer.n_params)     # random biases and peepholes too
    return layer


def _ref_forward(layer, X, mask):
    if isinstance(layer, BLSTM):
        return R.blstm_forward(X, mask, layer.params)
    if isinstance(layer, LSTM):
        return R.lstm_forward(X, mask, layer.params, reverse=layer._reverse[0])
    return R.dense_forward(X, layer.params, layer.activation)


def _ref_backward(layer, dY, cache):
    if isinstance(layer, BLSTM):
        return R.blstm_backward(dY, cache)
    if isinstance(layer, LSTM):
        return R.lstm_backward(dY, cache)
    return R.dense_backward(dY, cache)


def _batch(rng, lengths, D, masked):
    X, m = pad_batch([rng.standard_normal((t, D)) for t in lengths])
    return X, (m if masked else None)


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL)


# --------------------------------------------------------------------------- 1. reference vs differences

@pytest.mark.parametrize("kind", ["L", "Lr", "B"])
@pytest.mark.parametrize("peep", [False, True])
def test_reference_lstm_gradients_are_central_differences(kind, peep):
    rng = np.random.default_rng(1)
    layer = _layer(kind, 3, 2, peep, rng)
    X, m = _batch(rng, [4, 1, 3], 3, masked=True)
    Y, cache = _ref_forward(layer, X, m)
    Rw = rng.standard_normal(Y.shape)                       # every output weighted differently
    dX, grads = _ref_backward(layer, Rw, cache)
    assert sorted(grads) == sorted(layer.params)
    assert np.all(Y[~m] == 0) and np.all(dX[~m] == 0)       # zero output and no error on padding

    def loss():
        return float(np.sum(_ref_forward(layer, X, m)[0] * Rw))

    worst = 0.0
    for name, p in list(layer.params.items()) + [("X", X)]:
        a = dX if name == "X" else grads[name]
        n = numeric_gradient(loss, p, range(p.size)).reshape(p.shape)
        worst = max(worst, float(relative_error(a, n).max()))
    assert worst < 1e-7


def test_reference_dense_and_loss_gradients():
    rng = np.random.default_rng(2)
    X = rng.standard_normal((4, 2, 3))
    target = rng.standard_normal((4, 2, 2))
    m = np.array([[1, 1], [1, 1], [1, 0], [1, 0]], dtype=bool)
    for act in R.ACTIVATIONS:
        p = {"weight": rng.standard_normal((2, 3)), "bias": rng.standard_normal(2)}
        Y, cache = R.dense_forward(X, p, act)
        delta = R.sse_grad(Y, target, m)                    # Eq. 13
        dX, g = R.dense_backward(delta, cache)              # Eqs. 14-15

        def loss():
            return R.sse(R.dense_forward(X, p, act)[0], target, m)   # Eq. 10

        for name, arr, a in [("weight", p["weight"], g["weight"]), ("bias", p["bias"], g["bias"]), ("X", X, dX)]:
            n = numeric_gradient(loss, arr, range(arr.size)).reshape(arr.shape)
            assert float(np.max(relative_error(a, n))) < 1e-7, (act, name)


def test_reference_step_is_one_column_of_the_loop():
    """lstm_forward is lstm_step_forward in a loop over time (h_0 = c_0 = 0)."""
    rng = np.random.default_rng(3)
    layer = _layer("L", 3, 4, False, rng)
    X = rng.standard_normal((5, 2, 3))
    p = layer.params
    h = c = np.zeros((2, 4))
    for t in range(5):
        y, h, c, _ = R.lstm_step_forward(X[t], h, c, None, p["weight_ih_l0"], p["weight_hh_l0"], p["bias_l0"])
        _close(y, R.lstm_forward(X, None, p)[0][t])


@pytest.mark.parametrize("kind", ["L", "Lr", "B"])
@pytest.mark.parametrize("peep", [False, True])
def test_reference_initial_state_gradients_are_central_differences(kind, peep):
    """h0, c0 as inputs: ∂E/∂h_0, ∂E/∂c_0 (and every other gradient) against central
    differences on a masked batch; a padded sequence's reverse state waits at its own end."""
    rng = np.random.default_rng(11)
    layer = _layer(kind, 3, 2, peep, rng)
    X, m = _batch(rng, [4, 1, 3], 3, masked=True)
    shape = (2, 3, 2) if kind == "B" else (3, 2)
    h0, c0 = rng.standard_normal(shape), rng.standard_normal(shape)

    def run():
        if kind == "B":
            return R.blstm_forward(X, m, layer.params, h0=h0, c0=c0)
        return R.lstm_forward(X, m, layer.params, reverse=kind == "Lr", h0=h0, c0=c0)

    Y, cache = run()
    Rw = rng.standard_normal(Y.shape)
    dX, grads = _ref_backward(layer, Rw, cache)
    names = ["_l0", "_l0_reverse"] if kind == "B" else ["_l0_reverse" if kind == "Lr" else "_l0"]
    assert sorted(grads) == sorted(list(layer.params) + [p + s for s in names for p in ("h0", "c0")])

    def loss():
        return float(np.sum(run()[0] * Rw))

    worst = 0.0
    for name, arr, a in [("h0", h0, None), ("c0", c0, None), ("X", X, dX)] + [
            (n, p, grads[n]) for n, p in layer.params.items()]:
        if a is None:
            a = np.stack([grads[name + s] for s in names]).reshape(arr.shape)
        n = numeric_gradient(loss, arr, range(arr.size)).reshape(arr.shape)
        worst = max(worst, float(relative_error(a, n).max()))
    assert worst < 1e-7
    for s in names:                                         # real gradients, not zeros
        assert np.abs(grads["h0" + s]).max() > 1e-3 and np.abs(grads["c0" + s]).max() > 1e-3


def test_reference_zero_initial_state_is_the_default():
    rng = np.random.default_rng(12)
    layer = _layer("B", 3, 2, True, rng)
    X, m = _batch(rng, [4, 2], 3, masked=True)
    Y, cache = R.blstm_forward(X, m, layer.params)
    Y0, cache0 = R.blstm_forward(X, m, layer.params, h0=np.zeros((2, 2, 2)), c0=np.zeros((2, 2, 2)))
    assert np.array_equal(Y, Y0)
    dY = rng.standard_normal(Y.shape)
    g, g0 = R.blstm_backward(dY, cache)[1], R.blstm_backward(dY, cache0)[1]
    assert sorted(g) == sorted(layer.params)                # no new keys unless a state was given
    assert all(np.array_equal(g[n], g0[n]) for n in g)


def test_reference_chunks_carrying_state_and_error_are_the_whole_sequence():
    """Forward chunk by chunk with h0, c0 = the previous chunk's final state, and backward
    chunk by chunk (last first) with dh_last, dc_last = the next chunk's ∂E/∂h_0, ∂E/∂c_0: the
    outputs and gradients of the whole sequence; with dh_last = dc_last = 0 (truncated BPTT)
    the weight gradient differs."""
    rng = np.random.default_rng(13)
    layer = _layer("L", 3, 4, True, rng)
    X, m = _batch(rng, [9, 6], 3, masked=True)
    Y, cache = R.lstm_forward(X, m, layer.params)
    dY = rng.standard_normal(Y.shape)
    dX, g = R.lstm_backward(dY, cache)
    bounds = [(0, 4), (4, 7), (7, 9)]
    h = c = np.zeros((2, 4))
    caches = []
    for a, b in bounds:
        Yk, ck = R.lstm_forward(X[a:b], m[a:b], layer.params, h0=h, c0=c)
        _close(Yk, Y[a:b])
        h, c = R.lstm_final_state(ck)
        caches.append(ck)
    for exact in (True, False):
        dh = dc = None
        total = 0.0
        for (a, b), ck in zip(reversed(bounds), reversed(caches)):
            dXk, gk = R.lstm_backward(dY[a:b], ck, dh_last=dh, dc_last=dc)
            if exact:
                _close(dXk, dX[a:b])
                dh, dc = gk["h0_l0"], gk["c0_l0"]
            total = total + gk["weight_hh_l0"]
        if exact:
            _close(total, g["weight_hh_l0"])
        else:
            assert np.abs(total - g["weight_hh_l0"]).max() > 1e-3


# --------------------------------------------------------------------------- 2. fast paths vs reference

CASES = [  # (lengths, masked): padded batches, unpadded ones, T = 1, B = 1
    ([5, 2, 4], True), ([4, 4, 4], False), ([1, 1], False), ([1], False), ([6], False), ([3, 1], True),
]


@pytest.mark.parametrize("kind", ["L", "Lr", "B"])
@pytest.mark.parametrize("peep", [False, True])
@pytest.mark.parametrize("lengths,masked", CASES)
def test_training_and_synthesis_kernels_equal_the_reference(kind, peep, lengths, masked):
    rng = np.random.default_rng(4)
    layer = _layer(kind, 3, 4, peep, rng)
    X, m = _batch(rng, lengths, 3, masked)
    Y_ref, cache = _ref_forward(layer, X, m)
    dY = rng.standard_normal(Y_ref.shape)
    dX_ref, g_ref = _ref_backward(layer, dY, cache)
    for consume in (False, True):                           # the training kernel, both modes
        for ws in (False, True):                            # fresh arrays / reused work space
            layer.use_workspace(ws)
            _close(layer.forward(X, m), Y_ref)
            layer.grad[...] = np.nan
            _close(layer.backward(dY, consume=consume), dX_ref)
            for name in layer.params:
                _close(layer.grads[name], g_ref[name])
    _close(layer.infer(X, m), Y_ref)                        # the synthesis kernel
    _close(layer.infer(X, m), Y_ref)                        # (second call: kept weights)


@pytest.mark.parametrize("peep", [False, True])
@pytest.mark.parametrize("masked", [False, True])
def test_functional_entry_points_equal_the_reference(peep, masked):
    rng = np.random.default_rng(5)
    X, m = _batch(rng, [5, 3, 5], 3, masked)
    for kind in ("L", "Lr", "B"):
        layer = _layer(kind, 3, 2, peep, rng)
        Y_ref, cache = _ref_forward(layer, X, m)
        dY = rng.standard_normal(Y_ref.shape)
        dX_ref, g_ref = _ref_backward(layer, dY, cache)
        if kind == "B":
            Y, c = Fn.blstm_forward(X, m, layer.params)
            dX, g = Fn.blstm_backward(dY, c)
        else:
            Y, c = Fn.lstm_forward(X, m, layer.params, reverse=(kind == "Lr"))
            dX, g = Fn.lstm_backward(dY, c)
        _close(Y, Y_ref)
        _close(dX, dX_ref)
        assert sorted(g) == sorted(g_ref)
        for name in g:
            _close(g[name], g_ref[name])
    p = {"weight": rng.standard_normal((4, 3)), "bias": rng.standard_normal(4)}
    for act in R.ACTIVATIONS:
        Y, c = Fn.dense_forward(X, p, act)
        Y_ref, c_ref = R.dense_forward(X, p, act)
        _close(Y, Y_ref)
        dY = rng.standard_normal(Y.shape)
        dX, g = Fn.dense_backward(dY, c)
        dX_ref, g_ref = R.dense_backward(dY, c_ref)
        _close(dX, dX_ref)
        _close(g["weight"], g_ref["weight"])
        _close(g["bias"], g_ref["bias"])


def _reference_network(net, X, m, dY):
    """Network.forward + backward written with the reference functions only."""
    H, caches = X, []
    for layer in net.layers:
        H, c = _ref_forward(layer, H, m)
        caches.append(c)
    Y = H * (1.0 if m is None else m[..., None])
    d, grads = dY * (1.0 if m is None else m[..., None]), {}
    for k in range(len(net.layers) - 1, -1, -1):
        d, g = _ref_backward(net.layers[k], d, caches[k])
        grads.update({f"layers.{k}.{name}": v for name, v in g.items()})
    return Y, d, grads


@pytest.mark.parametrize("topology", ["B", "L", "FB", "BL", "FBB", "LBF"])
@pytest.mark.parametrize("peep", [False, True])
@pytest.mark.parametrize("masked", [False, True])
def test_networks_of_one_to_three_layers_equal_the_reference(topology, peep, masked):
    rng = np.random.default_rng(6)
    net = Network.from_topology(topology, 3, 3, 2, dtype=np.float64, peepholes=peep)
    randomize_parameters(net, seed=7, scale=0.5)
    lengths = [5, 1, 3] if masked else [4, 4]
    X, m = _batch(rng, lengths, 3, masked)
    dY = rng.standard_normal((X.shape[0], X.shape[1], 2))
    Y_ref, dX_ref, g_ref = _reference_network(net, X, m, dY)
    _close(net.forward(X, m), Y_ref)
    _close(net.backward(dY), dX_ref)
    for name in net.grads:
        _close(net.grads[name], g_ref[name])
    _close(net.infer(X, m), Y_ref)
    # loss_and_grad: the training path with consume=True, on the SSE of Eq. 10
    xs = [X[:n, b] for b, n in enumerate(lengths)]
    ys = [rng.standard_normal((n, 2)) for n in lengths]
    Yt, _ = pad_batch(ys)
    E_ref = R.sse(Y_ref, Yt, m)
    _, _, g_ref = _reference_network(net, X, m, R.sse_grad(Y_ref, Yt, m))
    E, grads = net.loss_and_grad(xs, ys)
    assert abs(E - E_ref) <= TOL * max(1.0, abs(E_ref))
    for name in net.grads:
        _close(grads[name], g_ref[name])


def test_loss_and_optimiser_equal_the_reference():
    rng = np.random.default_rng(8)
    Yhat, Y = rng.standard_normal((4, 3, 2)), rng.standard_normal((4, 3, 2))
    m = rng.random((4, 3)) > 0.3
    assert abs(L.sse(Yhat, Y, m) - R.sse(Yhat, Y, m)) < TOL
    _close(L.sse_grad(Yhat, Y, m), R.sse_grad(Yhat, Y, m))
    w, v, g = rng.standard_normal(5), rng.standard_normal(5), rng.standard_normal(5)
    w_ref, v_ref = R.momentum_sgd_step(w, v, g, 0.1, 0.9)
    optim.momentum_sgd_update(w, g, v, 0.1, 0.9)
    _close(w, w_ref)
    _close(v, v_ref)


def test_reference_is_short_and_numpy_only():
    import ast
    import inspect

    src = inspect.getsource(R)
    assert len(src.splitlines()) <= 300
    imports = [n for n in ast.walk(ast.parse(src)) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [a.name for n in imports for a in n.names] == ["numpy"]
