"""Tests of the speed paths of talkinghead.nn: the cache-free synthesis kernel (Network.infer,
functional.stacked_lstm_infer) against the caching forward pass, and the work spaces that let
repeated training steps allocate nothing (results must not alias, nor depend on history)."""

import numpy as np
import pytest

from talkinghead.nn import Network, pad_batch
from talkinghead.nn import functional as Fn


def _seqs(rng, lengths, n):
    return [rng.standard_normal((t, n)) for t in lengths]


@pytest.mark.parametrize("topology", ["B", "L", "FBB", "BFL", "LB"])
@pytest.mark.parametrize("peepholes", [False, True])
def test_infer_equals_reference_forward(topology, peepholes):
    """Same function as the caching forward pass: padded batches (masked steps, frozen states,
    zero output on padding) and single unpadded sequences (the B = 1 matmul form)."""
    rng = np.random.default_rng(3)
    net = Network.from_topology(topology, 9, 6, 4, seed=1, dtype=np.float64, peepholes=peepholes, init_std=0.6)
    if peepholes:
        net.flat[...] += 0.3 * rng.standard_normal(net.n_params)   # non-zero peepholes too
    X, m = pad_batch(_seqs(rng, [7, 3, 1, 7, 5], 9))
    ref = net.forward(X, m)
    got = net.infer(X, m)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    assert np.all(got[~m] == 0)
    X1 = X[:, :1]
    np.testing.assert_allclose(net.infer(X1), net.forward(X1), rtol=0, atol=1e-12)
    X1, m1 = X[:, 2:3], m[:, 2:3]                   # B = 1 with padding: the wide product, masked
    assert not m1.all()
    np.testing.assert_allclose(net.infer(X1, m1), net.forward(X1, m1), rtol=0, atol=1e-12)


def test_infer_float32_matches_float64():
    rng = np.random.default_rng(4)
    net64 = Network.from_topology("FBB", 11, 16, 5, seed=2, dtype=np.float64)
    net32 = net64.astype(np.float32)
    xs = _seqs(rng, [40, 25], 11)
    for a, b in zip(net32.predict(xs), net64.predict(xs)):
        np.testing.assert_allclose(a, b, rtol=0, atol=2e-5)


def test_blstm_infer_matches_per_sequence():
    """Each sequence of a padded batch gives what it gives alone (the masking rule)."""
    rng = np.random.default_rng(5)
    net = Network.from_topology("BB", 6, 5, 3, seed=0, dtype=np.float64)
    xs = _seqs(rng, [8, 2, 5], 6)
    batched = net.predict(xs, batch_size=3)
    for x, y in zip(xs, batched):
        np.testing.assert_allclose(net.predict([x])[0], y, rtol=0, atol=1e-13)


def test_outputs_do_not_alias_work_space():
    """Results handed to the caller survive later calls (the work spaces are internal)."""
    rng = np.random.default_rng(6)
    net = Network.from_topology("FB", 5, 4, 3, seed=0, dtype=np.float64)
    x1, x2 = _seqs(rng, [6, 6], 5)
    p1 = net.predict([x1])[0]
    p1_copy = p1.copy()
    net.predict([x2])
    net.loss_and_grad([x2], [rng.standard_normal((6, 3))])
    np.testing.assert_array_equal(p1, p1_copy)

    X1, X2 = x1[:, None], x2[:, None]
    y1 = net.forward(X1)
    y1_copy = y1.copy()
    d1 = net.backward(np.ones_like(y1))
    d1_copy = d1.copy()
    net.forward(X2)
    net.backward(np.ones_like(y1))
    np.testing.assert_array_equal(y1, y1_copy)
    np.testing.assert_array_equal(d1, d1_copy)


def test_repeated_steps_do_not_depend_on_history():
    """A network that has run minibatches of other shapes (its work spaces grown and reused)
    gives exactly the loss and gradient of a fresh network."""
    rng = np.random.default_rng(7)
    used = Network.from_topology("FBL", 7, 6, 4, seed=3, dtype=np.float64)
    fresh = used.copy()
    for lengths in ([12, 9], [3], [15, 15, 4], [5, 2]):
        used.loss_and_grad(_seqs(rng, lengths, 7), _seqs(rng, lengths, 4))
    xs, ys = _seqs(rng, [10, 6, 8], 7), _seqs(rng, [10, 6, 8], 4)
    E_used, _ = used.loss_and_grad(xs, ys)
    E_fresh, _ = fresh.loss_and_grad(xs, ys)
    assert E_used == E_fresh
    np.testing.assert_array_equal(used.grad, fresh.grad)


def test_workspace_reuses_and_grows():
    ws = Fn.Workspace()
    a = ws.get("x", (3, 4), np.float32)
    b = ws.get("x", (2, 5), np.float32)
    assert b.shape == (2, 5) and np.shares_memory(a, b)          # same buffer, new shape
    c = ws.get("x", (10, 10), np.float32)
    assert c.shape == (10, 10) and not np.shares_memory(a, c)    # grown
    d = ws.get("x", (2, 2), np.float64)
    assert d.dtype == np.float64                                 # new dtype, new buffer
    assert not np.shares_memory(ws.get("y", (2, 2), np.float64), d)
    assert ws.nbytes == 4 * 8 + 4 * 8
    ws.clear()
    assert ws.nbytes == 0


def test_training_step_reuses_memory():
    """After a first step, a second step of the same shape gets the same buffers back."""
    rng = np.random.default_rng(8)
    net = Network.from_topology("FB", 5, 4, 3, seed=0, dtype=np.float32)
    xs, ys = _seqs(rng, [9, 7], 5), _seqs(rng, [9, 7], 3)
    net.loss_and_grad(xs, ys)
    held = [layer._ws.nbytes for layer in net.layers]
    assert all(n > 0 for n in held)
    net.loss_and_grad(xs, ys)
    assert [layer._ws.nbytes for layer in net.layers] == held


def test_infer_weights_follow_parameter_changes():
    """The synthesis kernel keeps its re-laid-out weights between calls; changing the parameters
    in place (what an optimiser does) must be seen by the next call."""
    rng = np.random.default_rng(9)
    net = Network.from_topology("BB", 6, 5, 3, seed=0, dtype=np.float64)
    x = rng.standard_normal((7, 6))
    before = net.predict([x])[0]
    np.testing.assert_array_equal(net.predict([x])[0], before)     # kept weights: same result
    net.flat[...] += 0.01 * rng.standard_normal(net.n_params)
    after = net.predict([x])[0]
    assert np.abs(after - before).max() > 1e-4
    np.testing.assert_allclose(after, net.forward(x[:, None])[:, 0], rtol=0, atol=1e-12)
    X, m = pad_batch([x, x[:4]])                                    # the B > 1 layout as well
    np.testing.assert_allclose(net.infer(X, m), net.forward(X, m), rtol=0, atol=1e-12)
