"""Gradient checks of the whole network (talkinghead.nn.gradcheck): every topology of Table 2 of
the paper plus "L", peepholes on and off, T = 1, B = 1 and masked batches of unequal lengths.
Worst relative error must stay below 1e-6."""

import numpy as np
import pytest

from talkinghead.nn import Network
from talkinghead.nn.gradcheck import GradcheckReport, check_network, randomize_parameters, relative_error

TABLE2 = ["F", "B", "BB", "BF", "FB", "FF", "BBB", "BBF", "BFB", "BFF", "FBB", "FBF", "FFB", "FFF"]
TOL = 1e-6


def _xs(rng, lengths, n_in=3):
    return [rng.standard_normal((t, n_in)) for t in lengths]


def _net(topology, peepholes, seed=1, n_in=3, activation="tanh"):
    hidden = 2 if len(topology) == 3 else 3
    net = Network.from_topology(topology, n_in, hidden, 2, dtype=np.float64, peepholes=peepholes,
                                activation=activation)
    randomize_parameters(net, seed=seed)     # non-zero random biases and peepholes
    return net


@pytest.mark.parametrize("peep", [False, True], ids=["plain", "peepholes"])
@pytest.mark.parametrize("topology", TABLE2 + ["L", "LB"])
def test_every_topology_masked_unequal_lengths(topology, peep):
    rng = np.random.default_rng(0)
    report = check_network(_net(topology, peep), _xs(rng, [4, 1, 3]), seed=2)
    assert report.worst < TOL, str(report)
    assert [c.name for c in report.checks] == list(_net(topology, peep).params) + ["input"]
    assert report.checks[-1].name == "input" and all(c.n_checked == c.n_total for c in report.checks)


@pytest.mark.parametrize("topology", ["B", "L", "FBB"])
@pytest.mark.parametrize("peepholes", [False, True])
def test_peepholes_on_and_off(topology, peepholes):
    rng = np.random.default_rng(3)
    net = _net(topology, peepholes)
    report = check_network(net, _xs(rng, [3, 2]), seed=4)
    assert report.worst < TOL, str(report)
    names = {c.name for c in report.checks}
    assert any("weight_co" in n for n in names) == (peepholes and topology != "F")


@pytest.mark.parametrize("lengths", [[1], [1, 1, 1], [5], [2, 5]], ids=["T1B1", "T1B3", "B1", "B2"])
def test_single_frame_and_single_sequence(lengths):
    rng = np.random.default_rng(5)
    report = check_network(_net("BLF", True), _xs(rng, lengths), seed=6)
    assert report.worst < TOL, str(report)


@pytest.mark.parametrize("activation", ["sigmoid", "relu", "identity"])
def test_dense_activations(activation):
    rng = np.random.default_rng(7)
    report = check_network(_net("FB", False, activation=activation), _xs(rng, [3, 2]), seed=8)
    assert report.worst < TOL, str(report)


def test_random_subset_for_large_networks_is_stated_and_seeded():
    rng = np.random.default_rng(9)
    net = Network.from_topology("FB", 6, 10, 3, dtype=np.float64)
    randomize_parameters(net, seed=1, scale=0.3)
    xs = _xs(rng, [4, 2], n_in=6)
    r1 = check_network(net, xs, max_per_tensor=7, seed=11)
    r2 = check_network(net, xs, max_per_tensor=7, seed=11)
    big = r1["layers.1.weight_ih_l0"]
    assert big.n_checked == 7 and big.n_total == 40 * 10
    assert r1["layers.0.bias"].n_checked == 7
    assert r1["layers.2.bias"].n_checked == 3 == r1["layers.2.bias"].n_total
    assert [c.worst_index for c in r1.checks] == [c.worst_index for c in r2.checks]
    assert r1.worst < TOL
    text = str(r1)
    assert "7/400" in text and "worst relative error" in text and "layers.1.weight_hh_l0_reverse" in text


def test_float32_network_is_checked_in_float64():
    rng = np.random.default_rng(10)
    net = Network.from_topology("BF", 3, 3, 2, dtype=np.float32)
    randomize_parameters(net, seed=2)
    assert check_network(net, _xs(rng, [3, 2])).worst < TOL
    assert net.dtype == np.float32   # the caller's network is left as it was


class _WrongRecurrentGradient(Network):
    """A deliberately broken backward pass (recurrent-weight gradient off by 1 %)."""

    def backward(self, dY):
        dX = super().backward(dY)
        self.grads["layers.0.weight_hh_l0_reverse"][...] *= 1.01
        return dX


def test_the_check_catches_a_wrong_gradient():
    rng = np.random.default_rng(12)
    good = _net("BF", False)
    bad = _WrongRecurrentGradient.from_topology("BF", 3, 3, 2, dtype=np.float64)
    bad.flat[:] = good.flat
    report = check_network(bad, _xs(rng, [3, 2]))
    assert report["layers.0.weight_hh_l0_reverse"].worst > 1e-3
    assert report["layers.0.weight_hh_l0"].worst < TOL
    assert not report.ok()


def test_relative_error_definition():
    np.testing.assert_allclose(relative_error([1.0, 0.0, 1e-12], [1.1, 0.0, 0.0]), [0.1 / 2.1, 0.0, 1e-4])
    assert isinstance(GradcheckReport().worst, float)
