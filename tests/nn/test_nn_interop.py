"""Exact torch interop (talkinghead.nn.interop): same outputs and ALL parameter gradients as torch,
to 1e-10 in float64, including a masked batch of unequal lengths.  Skipped without torch."""

import sys

import numpy as np
import pytest

from talkinghead.errors import MissingDependencyError, NetworkError
from talkinghead.nn import Network, interop, pad_batch
from talkinghead.nn.gradcheck import randomize_parameters

try:
    import torch
except ImportError:  # the tests below that need torch skip
    torch = None

needs_torch = pytest.mark.skipif(torch is None, reason="torch is not installed")


def test_missing_torch_gives_an_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)      # makes `import torch` fail, as without torch
    with pytest.raises(MissingDependencyError, match="pip install"):
        interop.to_torch(Network.from_topology("F", 2, 2, 1))


def _net(topology, seed=0, **kw):
    net = Network.from_topology(topology, 5, 4, 3, dtype=np.float64, **kw)
    randomize_parameters(net, seed=seed, scale=0.5)
    return net


def _compare(net, lengths, seed=1):
    rng = np.random.default_rng(seed)
    xs = [rng.standard_normal((t, net.n_in)) for t in lengths]
    X, mask = pad_batch(xs)
    R = rng.standard_normal(X.shape[:2] + (net.n_out,)) * mask[..., None]
    Y = net.forward(X, mask)
    dX = net.backward(R)

    module = interop.to_torch(net)
    Xt = torch.from_numpy(X).requires_grad_(True)
    full = mask.all()
    Yt = module(Xt) if full else module(Xt, lengths=mask.sum(0))
    (Yt * torch.from_numpy(R)).sum().backward()
    np.testing.assert_allclose(Yt.detach().numpy(), Y, rtol=0, atol=1e-10)
    np.testing.assert_allclose(Xt.grad.numpy(), dX, rtol=0, atol=1e-10)
    tgrads = {k: p.grad.numpy() for k, p in module.named_parameters()}
    n_checked = 0
    for name, g in net.grads.items():
        if "bias_l0" in name:
            for tn in (name.replace("bias_l0", "bias_ih_l0"), name.replace("bias_l0", "bias_hh_l0")):
                np.testing.assert_allclose(tgrads[tn], g, rtol=0, atol=1e-10, err_msg=tn)
                n_checked += 1
        else:
            np.testing.assert_allclose(tgrads[name], g, rtol=0, atol=1e-10, err_msg=name)
            n_checked += 1
    assert n_checked == len(tgrads)


@needs_torch
@pytest.mark.parametrize("topology", ["FBB", "BF", "L", "FLB", "FF"])
def test_outputs_and_all_gradients_equal_torch_masked(topology):
    _compare(_net(topology), [6, 2, 4, 6])


@needs_torch
@pytest.mark.parametrize("topology", ["FBB", "B"])
def test_outputs_and_all_gradients_equal_torch_unpadded(topology):
    _compare(_net(topology, seed=3), [5, 5])


@needs_torch
def test_parameter_names_match_and_bias_split():
    net = _net("FBB")
    module = interop.to_torch(net)
    names = dict(module.named_parameters())
    assert "layers.1.weight_hh_l0_reverse" in names and "layers.3.weight" in names
    np.testing.assert_array_equal(names["layers.1.bias_ih_l0"].detach().numpy(), net.params["layers.1.bias_l0"])
    assert np.all(names["layers.2.bias_hh_l0_reverse"].detach().numpy() == 0)
    assert names["layers.0.weight"].dtype == torch.float64
    assert interop.to_torch(net.astype(np.float32))(torch.zeros(3, 1, 5)).dtype == torch.float32


@needs_torch
def test_round_trip_and_import_sums_the_two_torch_biases():
    net = _net("BLF", seed=4)
    module = interop.to_torch(net)
    back = interop.from_torch(module)
    assert back.config == net.config
    np.testing.assert_array_equal(back.flat, net.flat)
    with torch.no_grad():
        module.layers[1].bias_hh_l0.add_(0.25)
    again = interop.from_torch(module)
    np.testing.assert_allclose(again.params["layers.1.bias_l0"], net.params["layers.1.bias_l0"] + 0.25)
    rng = np.random.default_rng(0)
    x = rng.standard_normal((7, 1, 5))
    np.testing.assert_allclose(again.forward(x), module(torch.from_numpy(x)).detach().numpy(), atol=1e-12)


@needs_torch
def test_export_refuses_nonzero_peepholes_but_accepts_zero_ones():
    net = Network.from_topology("B", 5, 4, 3, dtype=np.float64, peepholes=True)   # peepholes start at 0
    interop.to_torch(net)
    net.params["layers.0.weight_co_l0_reverse"][1] = 0.3
    with pytest.raises(NetworkError, match="weight_co_l0_reverse"):
        interop.to_torch(net)


@needs_torch
def test_from_torch_refuses_foreign_modules():
    with pytest.raises(NetworkError, match="to_torch"):
        interop.from_torch(torch.nn.LSTM(3, 2))
