"""Optimisers: Eq. 11 by hand, Adam against its published formula, clipping, exact state round trip."""

import math

import numpy as np
import pytest

from talkinghead.errors import NetworkError
from talkinghead.nn.optim import (
    Adam,
    MomentumSGD,
    clip_by_global_norm,
    global_norm,
    make_optimizer,
)


def test_momentum_sgd_matches_eq11_by_hand():
    # w0 = 1, α = 0.1, m = 0.9, gradients 1, 2, -1:
    #   Δw1 = -0.1·1                 = -0.1    w1 = 0.9
    #   Δw2 = 0.9·(-0.1) - 0.1·2     = -0.29   w2 = 0.61
    #   Δw3 = 0.9·(-0.29) - 0.1·(-1) = -0.161  w3 = 0.449
    w = np.array([1.0])
    opt = MomentumSGD(lr=0.1, momentum=0.9)
    expected_w = [0.9, 0.61, 0.449]
    expected_dw = [-0.1, -0.29, -0.161]
    for g, ew, edw in zip([1.0, 2.0, -1.0], expected_w, expected_dw):
        opt.step(w, np.array([g]))
        assert w[0] == pytest.approx(ew, abs=1e-15)
        assert opt.state["velocity"][0] == pytest.approx(edw, abs=1e-15)
    assert opt.t == 3


def test_momentum_sgd_vector_recurrence_and_in_place_views():
    rng = np.random.default_rng(1)
    flat = rng.normal(size=12)
    view = flat[4:8]                       # like net.params[...] : a view into net.flat
    w_ref, v_ref = flat.copy(), np.zeros(12)
    opt = MomentumSGD(lr=0.05, momentum=0.7)
    for _ in range(5):
        g = rng.normal(size=12)
        v_ref = 0.7 * v_ref - 0.05 * g
        w_ref = w_ref + v_ref
        opt.step(flat, g.copy())
    np.testing.assert_allclose(flat, w_ref, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(view, flat[4:8])  # the view saw the in-place update


def test_momentum_sgd_minimises_a_quadratic_float32():
    a = np.array([1.0, 10.0, 0.1], dtype=np.float32)   # E = ½ Σ a_i w_i²
    w = np.ones(3, dtype=np.float32)
    opt = MomentumSGD(lr=0.05, momentum=0.9)
    for _ in range(400):
        opt.step(w, (a * w).astype(np.float32))
    assert w.dtype == np.float32
    assert np.all(np.abs(w) < 0.1)


def _adam_reference(w, grads, lr, b1, b2, eps):
    """Kingma & Ba (2015), Algorithm 1, element by element in plain Python floats."""
    w = [float(x) for x in w]
    m = [0.0] * len(w)
    v = [0.0] * len(w)
    for t, g in enumerate(grads, start=1):
        for i, gi in enumerate(g):
            m[i] = b1 * m[i] + (1 - b1) * gi
            v[i] = b2 * v[i] + (1 - b2) * gi * gi
            m_hat = m[i] / (1 - b1 ** t)
            v_hat = v[i] / (1 - b2 ** t)
            w[i] = w[i] - lr * m_hat / (math.sqrt(v_hat) + eps)
    return np.array(w)


def test_adam_matches_reference_formula():
    rng = np.random.default_rng(2)
    w0 = rng.normal(size=7)
    grads = [rng.normal(size=7) * s for s in (1.0, 0.1, 3.0, 1e-3, 1.0, 0.5)]
    w = w0.copy()
    opt = Adam(lr=0.01, beta1=0.8, beta2=0.99, eps=1e-7)
    for g in grads:
        opt.step(w, g.copy())
    np.testing.assert_allclose(w, _adam_reference(w0, grads, 0.01, 0.8, 0.99, 1e-7), rtol=0, atol=1e-13)
    assert opt.t == len(grads)


def test_first_adam_step_has_size_lr_in_every_coordinate():
    # with bias correction, step 1 is lr * g / (|g| + eps) ≈ lr * sign(g)
    w = np.zeros(4)
    g = np.array([5.0, -0.01, 200.0, -3.0])
    Adam(lr=0.1, eps=1e-12).step(w, g)
    np.testing.assert_allclose(w, -0.1 * np.sign(g), rtol=1e-9)


def test_clip_by_global_norm_rescales_only_above_threshold():
    g = np.array([3.0, 4.0])                      # norm 5
    assert clip_by_global_norm(g, 10.0) == pytest.approx(5.0)
    np.testing.assert_array_equal(g, [3.0, 4.0])
    assert clip_by_global_norm(g, 1.0) == pytest.approx(5.0)
    np.testing.assert_allclose(g, [0.6, 0.8])
    assert global_norm(g) == pytest.approx(1.0)


def test_optimiser_clipping_limits_the_step():
    w = np.zeros(2)
    opt = MomentumSGD(lr=1.0, momentum=0.0, clip_norm=0.5)
    norm = opt.step(w, np.array([30.0, 40.0]))
    assert norm == pytest.approx(50.0)
    assert opt.last_grad_norm_ == pytest.approx(50.0)
    np.testing.assert_allclose(w, [-0.3, -0.4])


@pytest.mark.parametrize("make", [lambda: MomentumSGD(0.01, 0.9, clip_norm=2.0), lambda: Adam(0.01)])
def test_state_dict_round_trip_continues_bit_for_bit(make):
    rng = np.random.default_rng(3)
    grads = [rng.normal(size=9).astype(np.float32) for _ in range(6)]
    w_a = rng.normal(size=9).astype(np.float32)
    a = make()
    for g in grads[:3]:
        a.step(w_a, g.copy())
    state = a.state_dict()
    w_b = w_a.copy()
    b = make_optimizer(state)                      # rebuilt purely from the state dict
    assert type(b) is type(a) and b.t == 3
    for g in grads[3:]:
        a.step(w_a, g.copy())
        b.step(w_b, g.copy())
    assert w_a.tobytes() == w_b.tobytes()
    # the state dict holds copies, not the live arrays
    assert all(state[k] is not a.state[k[6:]] for k in state if k.startswith("state."))


def test_load_state_dict_refuses_another_kind():
    s = Adam().state_dict()
    with pytest.raises(NetworkError, match="Adam"):
        MomentumSGD().load_state_dict(s)
    with pytest.raises(NetworkError, match="unknown optimiser"):
        make_optimizer({"kind": "RMSprop"})


def test_bad_arguments_are_reported():
    with pytest.raises(NetworkError, match="learning rate"):
        MomentumSGD(lr=0.0)
    with pytest.raises(NetworkError, match="momentum"):
        MomentumSGD(momentum=1.0)
    with pytest.raises(NetworkError, match="clip_norm"):
        Adam(clip_norm=-1.0)
    opt = MomentumSGD()
    with pytest.raises(NetworkError, match="equal shape"):
        opt.step(np.zeros(3), np.zeros(4))
    with pytest.raises(NetworkError, match="dtype"):
        opt.step(np.zeros(3, np.float32), np.zeros(3, np.float64))
    opt.step(np.zeros(3), np.zeros(3))
    with pytest.raises(NetworkError, match="one optimiser per network"):
        opt.step(np.zeros(5), np.zeros(5))
