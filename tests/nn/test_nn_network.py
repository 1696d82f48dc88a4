"""Tests of talkinghead.nn.network.Network: the interface contract, masking, loss and gradients."""

import json

import numpy as np
import pytest

from talkinghead.errors import NetworkError
from talkinghead.nn import Network, pad_batch


def _data(rng, lengths, n_in, n_out):
    return ([rng.standard_normal((t, n_in)) for t in lengths], [rng.standard_normal((t, n_out)) for t in lengths])


def test_contract_fbb():
    net = Network.from_topology("FBB", n_in=12, n_hidden=8, n_out=5, seed=0, dtype=np.float32)
    assert net.dtype == np.float32 and net.flat.dtype == np.float32 and net.grad.shape == net.flat.shape
    assert net.n_params == net.flat.size == sum(v.size for v in net.params.values())
    names = list(net.params)
    assert names[:2] == ["layers.0.weight", "layers.0.bias"]
    assert "layers.1.weight_ih_l0" in names and "layers.2.weight_hh_l0_reverse" in names
    assert names[-2:] == ["layers.3.weight", "layers.3.bias"]
    assert net.params["layers.1.weight_ih_l0"].shape == (32, 8)
    assert net.params["layers.2.weight_ih_l0"].shape == (32, 16)
    assert net.params["layers.3.weight"].shape == (5, 16)
    for v in net.params.values():
        assert np.shares_memory(v, net.flat)
    net.params["layers.3.bias"][:] = 1.5
    assert np.all(net.flat[-5:] == 1.5)
    cfg = json.loads(json.dumps(net.config))
    assert cfg == {"topology": "FBB", "n_in": 12, "n_hidden": [8, 8, 8], "n_out": 5, "activation": "tanh",
                   "peepholes": False, "dtype": "float32", "init_std": None}
    again = Network.from_config(cfg, seed=0)
    np.testing.assert_array_equal(again.flat[:-5], net.flat[:-5])
    assert not np.array_equal(Network.from_config(cfg, seed=1).flat, again.flat)


def test_per_layer_hidden_sizes_and_l_letter():
    net = Network.from_topology("FLB", 6, [5, 4, 3], 2)
    assert net.params["layers.1.weight_hh_l0"].shape == (16, 4)
    assert "layers.1.weight_hh_l0_reverse" not in net.params
    assert net.params["layers.3.weight"].shape == (2, 6)


@pytest.mark.parametrize("kwargs, match", [
    (dict(topology="FXB"), "unknown letter"),
    (dict(topology=""), "non-empty"),
    (dict(n_hidden=[4, 4]), "entries"),
    (dict(n_in=0), "n_in"),
    (dict(activation="gelu"), "activation"),
    (dict(dtype=np.float16), "float32 or float64"),
])
def test_bad_construction_is_refused(kwargs, match):
    args = dict(topology="FBB", n_in=3, n_hidden=4, n_out=2)
    args.update(kwargs)
    with pytest.raises(NetworkError, match=match):
        Network.from_topology(**args)


def test_from_config_rejects_unknown_and_missing_keys():
    with pytest.raises(NetworkError, match="unknown"):
        Network.from_config({"topology": "F", "n_in": 2, "n_hidden": [2], "n_out": 1, "colour": 1})
    with pytest.raises(NetworkError, match="lacks"):
        Network.from_config({"topology": "F"})


def test_astype_copies_weights():
    net = Network.from_topology("BF", 4, 3, 2, seed=3)
    n64 = net.astype(np.float64)
    assert n64.dtype == np.float64 and n64.config["dtype"] == "float64"
    np.testing.assert_array_equal(n64.flat, net.flat.astype(np.float64))
    n64.flat[0] += 1
    assert n64.flat[0] != net.flat[0]
    rng = np.random.default_rng(0)
    xs, _ = _data(rng, [7], 4, 2)
    np.testing.assert_allclose(net.predict(xs)[0], net.astype(np.float64).predict(xs)[0], rtol=1e-4, atol=1e-5)


def test_loss_is_half_sse_over_real_frames_and_grads_are_summed():
    rng = np.random.default_rng(1)
    net = Network.from_topology("FB", 3, 4, 2, seed=2, dtype=np.float64)
    xs, ys = _data(rng, [5, 2, 4], 3, 2)
    preds = net.predict(xs)
    E, grads = net.loss_and_grad(xs, ys)
    assert E == pytest.approx(0.5 * sum(float(np.sum((p - y) ** 2)) for p, y in zip(preds, ys)), rel=1e-12)
    assert list(grads) == list(net.params)
    total = net.grad.copy()
    singles = np.zeros_like(total)
    for x, y in zip(xs, ys):
        net.loss_and_grad([x], [y])
        singles += net.grad
    np.testing.assert_allclose(total, singles, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("topology", ["B", "L", "FBB", "BLF"])
@pytest.mark.parametrize("peepholes", [False, True])
def test_loss_and_grad_equals_forward_then_backward(topology, peepholes):
    """loss_and_grad lets BPTT write its errors over the gate cache (consume=True); its gradient
    is exactly that of forward + backward, which keeps the cache, on a padded batch."""
    rng = np.random.default_rng(11)
    net = Network.from_topology(topology, 3, 4, 2, seed=5, dtype=np.float64, peepholes=peepholes)
    net.flat[:] += 0.3 * rng.standard_normal(net.n_params)
    xs, ys = _data(rng, [6, 2, 5], 3, 2)
    E, _ = net.loss_and_grad(xs, ys)
    g_consumed = net.grad.copy()
    X, mask = pad_batch(xs)
    Yt, _ = pad_batch(ys)
    Y = net.forward(X, mask)
    net.backward((Y - Yt) * mask[..., None])
    np.testing.assert_array_equal(g_consumed, net.grad)
    assert E == pytest.approx(0.5 * float(np.sum(((Y - Yt) * mask[..., None]) ** 2)), rel=1e-12)


@pytest.mark.parametrize("topology", ["B", "L", "FBB", "BLF"])
@pytest.mark.parametrize("peepholes", [False, True])
def test_padded_batch_equals_each_sequence_alone(topology, peepholes):
    """The masking rule: outputs and gradients of a padded batch are those of the sequences run
    one by one (forward AND reverse directions start at each sequence's own ends)."""
    rng = np.random.default_rng(4)
    net = Network.from_topology(topology, 3, 4, 2, seed=5, dtype=np.float64, peepholes=peepholes)
    net.flat[:] = rng.standard_normal(net.n_params) * 0.5
    lengths = [6, 1, 3, 6]
    xs, ys = _data(rng, lengths, 3, 2)
    X, mask = pad_batch(xs)
    R = rng.standard_normal(X.shape[:2] + (2,))
    Y = net.forward(X, mask)
    dX = net.backward(R)
    g_batch = net.grad.copy()
    g_sum = np.zeros_like(g_batch)
    for b, x in enumerate(xs):
        T = len(x)
        Yb = net.forward(x[:, None, :], None)
        np.testing.assert_allclose(Y[:T, b], Yb[:, 0], rtol=1e-12, atol=1e-13)
        dXb = net.backward(R[:T, b : b + 1])
        np.testing.assert_allclose(dX[:T, b], dXb[:, 0], rtol=1e-11, atol=1e-13)
        g_sum += net.grad
    np.testing.assert_allclose(g_batch, g_sum, rtol=1e-10, atol=1e-12)
    assert np.all(Y[~mask] == 0) and np.all(dX[~mask] == 0)


def test_predict_does_not_depend_on_batching():
    rng = np.random.default_rng(6)
    net = Network.from_topology("FBB", 5, 6, 3, seed=1, dtype=np.float64)
    xs, _ = _data(rng, [9, 3, 12, 1, 5], 5, 3)
    a = net.predict(xs, batch_size=2)
    b = net.predict(xs)
    assert [y.shape for y in a] == [(9, 3), (3, 3), (12, 3), (1, 3), (5, 3)]
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-13)


def test_float32_training_gradients_close_to_float64():
    rng = np.random.default_rng(7)
    net = Network.from_topology("FBB", 6, 8, 3, seed=1)
    xs, ys = _data(rng, [20, 13], 6, 3)
    E32, _ = net.loss_and_grad(xs, ys)
    g32 = net.grad.astype(np.float64)
    n64 = net.astype(np.float64)
    E64, _ = n64.loss_and_grad(xs, ys)
    assert net.grad.dtype == np.float32
    assert E32 == pytest.approx(E64, rel=1e-5)
    assert np.linalg.norm(g32 - n64.grad) < 1e-4 * np.linalg.norm(n64.grad)


def test_shape_errors_name_the_problem():
    net = Network.from_topology("B", 3, 2, 2)
    with pytest.raises(NetworkError, match=r"\(T, B, 3\)"):
        net.forward(np.zeros((4, 2, 5)))
    with pytest.raises(NetworkError, match="sequence 1"):
        net.predict([np.zeros((4, 3)), np.zeros((4, 2))])
    with pytest.raises(NetworkError, match="frames"):
        net.loss_and_grad([np.zeros((4, 3))], [np.zeros((5, 2))])
    with pytest.raises(NetworkError, match="before forward"):
        Network.from_topology("F", 3, 2, 2).backward(np.zeros((1, 1, 2)))


def test_a_few_sgd_steps_reduce_the_loss():
    """A real use: plain gradient descent on summed gradients lowers E on a learnable mapping."""
    rng = np.random.default_rng(8)
    net = Network.from_topology("FB", 4, 8, 2, seed=0, dtype=np.float64)
    xs = [rng.standard_normal((15, 4)) for _ in range(4)]
    ys = [np.cumsum(x[:, :2], axis=0) * 0.1 for x in xs]   # needs memory: a running sum
    E0, _ = net.loss_and_grad(xs, ys)
    for _ in range(60):
        E, _ = net.loss_and_grad(xs, ys)
        net.flat -= 0.01 * net.grad
    assert E < 0.5 * E0


def test_backward_without_input_gradient_gives_the_same_parameter_gradients():
    rng = np.random.default_rng(9)
    for topology in ("FBB", "BF"):
        net = Network.from_topology(topology, 4, 5, 3, seed=2, dtype=np.float64)
        X, mask = pad_batch([rng.standard_normal((t, 4)) for t in (6, 3)])
        dY = rng.standard_normal((6, 2, 3))
        net.forward(X, mask)
        assert net.backward(dY).shape == X.shape
        g = net.grad.copy()
        net.forward(X, mask)
        assert net.backward(dY, need_input_grad=False) is None
        np.testing.assert_array_equal(net.grad, g)


@pytest.mark.parametrize("topology", ["B", "L"])
def test_a_masked_frame_freezes_the_state(topology):
    """A padded step freezes h and c (it does not reset them): masking frame 3 of a sequence gives,
    on the other frames, exactly the outputs of the sequence with frame 3 deleted — in both
    directions — and zero output at the masked frame."""
    rng = np.random.default_rng(10)
    net = Network.from_topology(topology, 3, 4, 2, seed=1, dtype=np.float64, peepholes=True)
    net.flat[:] = rng.standard_normal(net.n_params) * 0.5
    x = rng.standard_normal((7, 3))
    mask = np.ones((7, 1), dtype=bool)
    mask[3] = False
    y_masked = net.forward(x[:, None], mask)[:, 0]
    y_deleted = net.forward(np.delete(x, 3, axis=0)[:, None])[:, 0]
    np.testing.assert_allclose(np.delete(y_masked, 3, axis=0), y_deleted, rtol=1e-12, atol=1e-13)
    assert np.all(y_masked[3] == 0)


def test_predict_one_array_returns_one_array_and_a_list_a_list():
    rng = np.random.default_rng(11)
    net = Network.from_topology("FB", 4, 3, 2, seed=0, dtype=np.float64)
    x = rng.standard_normal((7, 4))
    y = net.predict(x)
    assert isinstance(y, np.ndarray) and y.shape == (7, 2)
    ys = net.predict([x, x[:3]])
    assert isinstance(ys, list) and [a.shape for a in ys] == [(7, 2), (3, 2)]
    np.testing.assert_allclose(y, ys[0], rtol=0, atol=1e-13)     # B = 1 vs a batch: rounding only
    with pytest.raises(NetworkError, match=r"\(T, 4\)"):
        net.predict(rng.standard_normal((7, 5)))
    with pytest.raises(NetworkError, match="sequence 1"):
        net.predict([x, rng.standard_normal((3, 5))])


def test_loss_and_grad_gradients_belong_to_the_caller():
    """A second call must not change the gradients the first returned (they were views of
    net.grad, which the next call overwrites); they equal net.grads at the time of the call."""
    rng = np.random.default_rng(12)
    net = Network.from_topology("FB", 4, 3, 2, seed=0, dtype=np.float64)
    xs, ys = [rng.standard_normal((5, 4))], [rng.standard_normal((5, 2))]
    _, g1 = net.loss_and_grad(xs, ys)
    assert list(g1) == list(net.grads)
    for name in g1:
        np.testing.assert_array_equal(g1[name], net.grads[name])
        assert not np.shares_memory(g1[name], net.grad)
    kept = {k: v.copy() for k, v in g1.items()}
    _, g2 = net.loss_and_grad([rng.standard_normal((6, 4))], [rng.standard_normal((6, 2))])
    for name in g1:
        np.testing.assert_array_equal(g1[name], kept[name])
    assert any(not np.array_equal(g1[k], g2[k]) for k in g1)
