"""The latency-controlled (chunked) BLSTM of Zhang et al. (2016): reference, fast path, network.

torch has no equivalent, so :mod:`talkinghead.nn.reference_lc` (built on
:mod:`talkinghead.nn.reference`) is the only oracle:

1. the reference against central differences (float64, every element of every tensor, a loss
   ``sum(Y * R)`` with R random, non-zero random biases and peepholes, masked variable-length
   batches, lookahead 0 and > 0, chunks that do and do not divide T);
2. one chunk is the plain BLSTM exactly (reference, and the network's training path);
3. the fast path (:mod:`talkinghead.nn._lstm_chunked`) against the reference at 1e-12, and the
   network's backward against central differences;
4. the lookahead is a bound: an output never depends on an input more than L frames after the
   end of its chunk; streaming one segment at a time gives the whole-utterance outputs;
5. model files keep chunk and lookahead, and files without them still load.
"""

import numpy as np
import pytest

from talkinghead.errors import NetworkError
from talkinghead.nn import Network, pad_batch
from talkinghead.nn import functional as Fn
from talkinghead.nn import reference as Ref
from talkinghead.nn import reference_lc as R
from talkinghead.nn.gradcheck import check_network, numeric_gradient, randomize_parameters, relative_error
from talkinghead.nn.modelio import load_model, save_model

D, H = 3, 4
LENGTHS = (7, 4, 9)          # B = 3, variable lengths: padding in every chunked layout below
FD_LENGTHS = (5, 3)          # the smaller batch of the central-difference checks


def _params(rng, peep):
    p = {}
    for s in ("_l0", "_l0_reverse"):
        p["weight_ih" + s] = 0.5 * rng.standard_normal((4 * H, D))
        p["weight_hh" + s] = 0.5 * rng.standard_normal((4 * H, H))
        p["bias" + s] = 0.5 * rng.standard_normal(4 * H)          # non-zero biases
        if peep:
            for g in "ifo":
                p[f"weight_c{g}" + s] = 0.5 * rng.standard_normal(H)
    return p


def _batch(rng):
    return pad_batch([rng.standard_normal((t, D)) for t in LENGTHS])


@pytest.mark.parametrize("chunk,lookahead,peep", [(2, 1, False), (2, 3, True)])
def test_reference_against_central_differences(chunk, lookahead, peep):
    rng = np.random.default_rng(chunk * 10 + lookahead)
    p = _params(rng, peep)
    X, m = pad_batch([rng.standard_normal((t, D)) for t in FD_LENGTHS])
    S, sm = R.chunk_segments(X, m, chunk, lookahead)
    Rw = rng.standard_normal(S.shape[:2] + (2 * H,)) * sm[..., None]     # every output weighs differently

    def loss():
        return float(np.sum(R.lc_blstm_forward(S, sm, p, chunk, len(FD_LENGTHS))[0] * Rw))

    _, cache = R.lc_blstm_forward(S, sm, p, chunk, len(FD_LENGTHS))
    dS, grads = R.lc_blstm_backward(Rw, cache)
    assert set(grads) == set(p)
    for name, arr in list(p.items()) + [("input", S)]:
        analytic = (dS if name == "input" else grads[name]).reshape(-1)
        num = numeric_gradient(loss, arr, np.arange(arr.size))
        assert relative_error(analytic, num).max() < 1e-7, name


def test_one_chunk_is_the_plain_blstm_exactly():
    rng = np.random.default_rng(1)
    p = _params(rng, True)
    X, m = _batch(rng)
    T, B = m.shape
    Y_plain, cache_plain = Ref.blstm_forward(X, m, p)
    S, sm = R.chunk_segments(X, m, T, 0)
    Y_lc, cache_lc = R.lc_blstm_forward(S, sm, p, T, B)
    assert np.array_equal(R.unchunk(Y_lc, T, T, B), Y_plain)
    dY = rng.standard_normal(Y_plain.shape) * m[..., None]
    dX_plain, g_plain = Ref.blstm_backward(dY, cache_plain)
    dS, g_lc = R.lc_blstm_backward(dY, cache_lc)
    assert np.array_equal(dS, dX_plain)
    for name in p:
        assert np.array_equal(g_lc[name], g_plain[name]), name
    # the network's training path too, bit for bit, in both dtypes
    xs = [rng.standard_normal((t, D)) for t in LENGTHS]
    Xb, mb = pad_batch(xs)
    for dtype in (np.float64, np.float32):
        net = Network.from_topology("FBB", D, H, 2, dtype=dtype)
        randomize_parameters(net, seed=2)
        lc = net.with_chunking(max(LENGTHS), 0)
        assert np.array_equal(lc.forward(Xb, mb), net.forward(Xb, mb))
        R_ = rng.standard_normal(mb.shape + (2,))
        assert np.array_equal(lc.backward(R_), net.backward(R_))
        assert np.array_equal(lc.grad, net.grad)


@pytest.mark.parametrize("chunk,lookahead", [(2, 1), (3, 2), (1, 0), (4, 4), (20, 3)])
@pytest.mark.parametrize("peep", [False, True])
def test_fast_path_is_the_reference(chunk, lookahead, peep):
    rng = np.random.default_rng(7)
    p = _params(rng, peep)
    X, m = _batch(rng)
    S, sm = R.chunk_segments(X, m, chunk, lookahead)
    S2, sm2 = Fn.chunk_segments(X, m, chunk, lookahead)
    assert np.array_equal(S, S2) and np.array_equal(sm, sm2)
    Y, cache = R.lc_blstm_forward(S, sm, p, chunk, len(LENGTHS))
    Y2, cache2 = Fn.lc_blstm_forward(S, sm, p, chunk, len(LENGTHS))
    np.testing.assert_allclose(Y2, Y, rtol=0, atol=1e-12)
    T, B = m.shape
    assert np.array_equal(Fn.unchunk(Y, chunk, T, B), R.unchunk(Y, chunk, T, B))
    dY = rng.standard_normal(Y.shape) * sm[..., None]
    dS, g = R.lc_blstm_backward(dY, cache)
    dS2, g2 = Fn.lc_blstm_backward(dY, cache2)
    np.testing.assert_allclose(dS2, dS, rtol=0, atol=1e-12)
    for name in p:
        np.testing.assert_allclose(g2[name], g[name], rtol=0, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("topology,chunk,lookahead", [("FBB", 2, 1), ("BL", 3, 2)])
def test_network_backward_against_central_differences(topology, chunk, lookahead):
    rng = np.random.default_rng(3)
    net = Network.from_topology(topology, D, H, 2, dtype=np.float64, chunk=chunk, lookahead=lookahead,
                                peepholes=topology == "BL")
    randomize_parameters(net, seed=1)
    report = check_network(net, [rng.standard_normal((t, D)) for t in FD_LENGTHS], max_per_tensor=12)
    assert report.worst < 1e-6, str(report)


def test_adjoints_of_the_segment_maps():
    """<chunk_segments(X), S'> = <X, adjoint(S')> and <unchunk(S), Y'> = <S, adjoint(Y')>."""
    rng = np.random.default_rng(4)
    X, m = _batch(rng)
    T, B = m.shape
    m = m.astype(float)
    for N, L in [(2, 3), (4, 0), (3, 1)]:
        S, sm = Fn.chunk_segments(X, m, N, L)
        Sp = rng.standard_normal(S.shape)
        assert np.isclose(np.sum(S * Sp), np.sum(X * Fn.chunk_segments_adjoint(Sp, sm, N, T, B)))
        Yp = rng.standard_normal((T, B, D))
        assert np.isclose(np.sum(Fn.unchunk(Sp, N, T, B) * Yp), np.sum(Sp * Fn.unchunk_adjoint(Yp, N, L)))


@pytest.mark.parametrize("chunk,lookahead", [(1, 2), (3, 1), (2, 0)])
def test_lookahead_bounds_what_an_output_sees(chunk, lookahead):
    rng = np.random.default_rng(5)
    net = Network.from_topology("FBB", D, H, 2, dtype=np.float64, chunk=chunk, lookahead=lookahead)
    randomize_parameters(net, seed=3)
    x = rng.standard_normal((11, D))
    y = net.predict(x)
    for t in (4, 8):
        x2 = x.copy()
        x2[t] += 1.0
        y2 = net.predict(x2)
        # frame s sees inputs up to the end of its chunk plus the lookahead, and no further
        sees = np.array([(s // chunk + 1) * chunk - 1 + lookahead for s in range(11)])
        assert np.array_equal(y2[sees < t], y[sees < t])
        assert np.all(np.abs(y2[sees >= t] - y[sees >= t]).max(axis=1) > 0)


@pytest.mark.parametrize("peepholes", [False, True])
def test_streaming_segments_give_the_whole_utterance_outputs(peepholes):
    rng = np.random.default_rng(6)
    net = Network.from_topology("FBB", D, H, 2, dtype=np.float64, chunk=2, lookahead=3, peepholes=peepholes)
    randomize_parameters(net, seed=4)
    x = rng.standard_normal((9, D))
    whole = net.predict(x)
    state, out = None, []
    for c in range(0, 9, 2):
        y, state = net.stream_segment(x[c:c + 2 + 3], min(2, 9 - c), state)
        out.append(y)
    np.testing.assert_allclose(np.concatenate(out), whole, rtol=0, atol=1e-12)
    with pytest.raises(NetworkError, match="latency-controlled"):
        Network.from_topology("FB", D, H, 2).stream_segment(x, 2)


def test_model_file_keeps_chunking_and_old_files_load(tmp_path):
    net = Network.from_topology("FBB", D, H, 2, chunk=4, lookahead=2, seed=1)
    back = load_model(save_model(tmp_path / "lc.npz", net)).net
    assert (back.chunk, back.lookahead) == (4, 2)
    assert np.array_equal(back.flat, net.flat)
    plain = Network.from_topology("FBB", D, H, 2, seed=1)
    assert "chunk" not in plain.config                      # whole-utterance configs are unchanged
    old = load_model(save_model(tmp_path / "plain.npz", plain)).net
    assert (old.chunk, old.lookahead) == (None, 0)


@pytest.mark.parametrize("chunk,lookahead,msg", [(0, 0, "chunk"), (2.5, 0, "chunk"), (2, -1, "lookahead"),
                                                 (None, 2, "needs a chunk")])
def test_bad_chunking_is_a_clear_error(chunk, lookahead, msg):
    with pytest.raises(NetworkError, match=msg):
        Network.from_topology("FB", D, H, 2, chunk=chunk, lookahead=lookahead)
