"""Training recipes: the named sets of choices that turn a topology into a trained network.

Two recipes, chosen with ``recipe=`` in :func:`talkinghead.system.train` (``--recipe`` on the CLI):

=========  ==========================================================================================
``fast``   the library's default, for the small corpora of the demo: Adam (Kingma & Ba 2015,
           lr 1e-3) on **z-scored** inputs and targets (mean and standard deviation of the training
           split, stored with the model), Gaussian initial weights ``N(0, 1/fan_in)``.
``paper``  Section 5.1 of Fan et al. (2015) as printed: momentum SGD of Eq. 11 with
           ``α = 1e-6``, ``m = 0.9``, on the SSE of Eq. 10 of the **raw** appearance vectors
           (no z-scoring of inputs or targets), Gaussian initial weights ``N(0, 1/fan_in)``
           (the paper gives no σ; 1/sqrt(fan_in) per weight matrix is ours).
=========  ==========================================================================================

Both recipes share what the paper leaves open, and say so: gradients are **summed** over the
frames of a minibatch (Eq. 10 is a sum, which is why the paper's rate is as small as 1e-6), a
minibatch is ``batch_size`` whole utterances (default 8; the paper does not state one), and
training stops when the validation error has shown "no obvious change" for ``patience`` (R)
epochs: an epoch counts as an improvement only when it lowers the best validation error so far
by more than the *relative* ``min_delta`` (default 0: any decrease counts).

Nodes per BLSTM layer: the paper says "128 nodes" per layer without saying whether a
bidirectional layer counts one direction or both.  ``blstm_nodes="per-direction"`` (default,
what :class:`talkinghead.nn.Network` does with ``n_hidden``) gives each direction 128 cells;
``"total"`` splits the 128 as 64 forward + 64 backward, the counting of toolkits of the paper's
time (e.g. CURRENNT's layer size), so a B layer has as many outputs as an F layer.
"""

from __future__ import annotations

from typing import Mapping

from talkinghead.errors import NetworkError

__all__ = ["RECIPES", "BLSTM_NODES", "resolve_recipe", "hidden_sizes"]

#: What each recipe implies (the values :func:`resolve_recipe` fills in when not given).
RECIPES: dict[str, dict] = {
    "fast": {"optimizer": "adam", "normalise_inputs": True, "normalise_targets": True,
             "init": "gaussian", "init_std": None},
    "paper": {"optimizer": "sgd", "normalise_inputs": False, "normalise_targets": False,
              "init": "gaussian", "init_std": None},
}

#: Readings of "nodes per BLSTM layer".
BLSTM_NODES = ("per-direction", "total")


def resolve_recipe(recipe: str = "fast", optimizer: str | None = None, lr: float | None = None,
                   momentum: float | None = None) -> dict:
    """Every value a recipe implies, with explicit ``optimizer`` / ``lr`` / ``momentum`` overriding it.

    Returns ``{"recipe", "optimizer", "lr", "momentum", "normalise_inputs", "normalise_targets",
    "init", "init_std", "loss", "gradients"}`` (JSON-ready; ``init_std`` None means
    σ = 1/sqrt(fan_in) per weight matrix).  ``lr`` None takes the optimiser's default of the
    recipe (1e-3 for Adam, 1e-6 for SGD); ``momentum`` only applies to SGD (default 0.9).
    """
    if recipe not in RECIPES:
        raise NetworkError(f"unknown recipe {recipe!r}; known: {sorted(RECIPES)}")
    r = dict(RECIPES[recipe])
    opt = str(optimizer if optimizer is not None else r["optimizer"]).lower()
    if opt in ("momentum", "momentum_sgd"):
        opt = "sgd"
    if opt not in ("sgd", "adam"):
        raise NetworkError(f"unknown optimizer {optimizer!r} (use 'sgd' or 'adam')")
    if lr is None:
        lr = 1e-6 if opt == "sgd" else 1e-3
    if opt == "sgd":
        momentum = 0.9 if momentum is None else float(momentum)
    else:
        momentum = None
    r.update(recipe=recipe, optimizer=opt, lr=float(lr), momentum=momentum,
             loss="SSE of Eq. 10: ½ Σ ||v̂ − v||² over real frames" +
                  (" (z-scored targets)" if r["normalise_targets"] else " (raw appearance vectors)"),
             gradients="summed over the frames of a minibatch")
    return r


def hidden_sizes(topology: str, n_hidden, blstm_nodes: str = "per-direction") -> list[int]:
    """Cells per layer ``[h_1, ..., h_L]`` for :class:`talkinghead.nn.Network` (``n_hidden`` is per
    direction for B layers there) from the paper's "nodes per layer" ``n_hidden`` (an int, or one
    per layer).  ``"per-direction"``: unchanged; ``"total"``: a B layer gets ``n_hidden // 2`` per
    direction (``n_hidden`` must then be even); F and L layers keep ``n_hidden``."""
    if blstm_nodes not in BLSTM_NODES:
        raise NetworkError(f"blstm_nodes must be one of {BLSTM_NODES}, got {blstm_nodes!r}")
    if isinstance(n_hidden, Mapping) or isinstance(n_hidden, str):
        raise NetworkError(f"n_hidden must be an int or a list of ints, got {n_hidden!r}")
    sizes = [int(n_hidden)] * len(topology) if not hasattr(n_hidden, "__len__") else [int(h) for h in n_hidden]
    if len(sizes) != len(topology):
        raise NetworkError(f"n_hidden has {len(sizes)} entries but topology {topology!r} has {len(topology)} layers")
    if blstm_nodes == "per-direction":
        return sizes
    out = []
    for letter, h in zip(topology, sizes):
        if letter == "B":
            if h % 2 or h < 2:
                raise NetworkError(f"blstm_nodes='total' splits {h} nodes over two directions: give an even "
                                   "number of at least 2")
            h //= 2
        out.append(h)
    return out


def count_params(topology: str, n_hidden, n_in: int = 1, n_out: int = 1) -> int:
    """Parameters of a network, counted without building it (Section 4): an F layer of ``H`` cells
    on ``D`` inputs has ``H (D + 1)``, a B layer two LSTM directions of ``4H (D + H + 1)`` each
    (PyTorch's ``weight_ih`` / ``weight_hh`` / one bias per gate) and outputs ``2H``, and the linear
    output layer ``n_out (D + 1)``.  ``n_hidden`` is cells per layer (per direction for B layers),
    an int or one per layer; equals :attr:`talkinghead.nn.Network.n_params` of the same network."""
    sizes = [int(n_hidden)] * len(topology) if not hasattr(n_hidden, "__len__") else [int(h) for h in n_hidden]
    total, d = 0, n_in
    for letter, h in zip(topology.upper(), sizes):
        if letter == "B":
            total, d = total + 2 * 4 * h * (d + h + 1), 2 * h
        else:
            total, d = total + h * (d + 1), h
    return total + n_out * (d + 1)
