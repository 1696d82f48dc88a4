# %% [markdown]
# # Gradient-check walkthrough: LSTM, BPTT and how to trust a hand-written backward pass
#
# A script in Jupytext "percent" format: `python examples/gradcheck_walkthrough.py` runs it,
# Jupyter (with jupytext) or VS Code open it as a notebook.  Equations (L1)-(L7), (B1)-(B9) are
# those of `docs/nn.md`.  Every line ending in `[key]` is a number `tests/test_examples.py` checks.

# %%
import inspect

import numpy as np

from talkinghead.nn import Network, pad_batch
from talkinghead.nn import functional as Fn
from talkinghead.nn import reference as R
from talkinghead.learn.mutations import REFERENCE_MUTATIONS, module_from_source, plant, reference_source
from talkinghead.nn.gradcheck import check_network, randomize_parameters, relative_error

rng = np.random.default_rng(0)


def show(label, key, value):
    """One result line: label, value, [key] (the key is what the test looks for)."""
    print(f"{label:<62} {value:.3e}  [{key}]")


# %% [markdown]
# ## 1. One LSTM step, the readable way
# `talkinghead.nn.reference` is the LSTM written to be read, one equation of `docs/nn.md` a line:
# gates in torch's order i, f, g, o from one matrix product z, then i, f = σ(z) (L1, L2),
# g = tanh(z) (L3), c = f ⊙ c_prev + i ⊙ g (L4), o = σ(z) (L5), h = o ⊙ tanh(c) (L6), and the
# masking rule (L7).  The library's fast kernels (what `functional.lstm_forward` and the layers
# run) must give the same numbers.

# %%
print(inspect.getsource(R.lstm_step_forward).split('"""')[2])     # the step, as written
D, H = 3, 4
params = {"weight_ih_l0": rng.standard_normal((4 * H, D)) * 0.5,    # the layers' (torch's) names
          "weight_hh_l0": rng.standard_normal((4 * H, H)) * 0.5,
          "bias_l0": rng.standard_normal(4 * H) * 0.5}
W = (params["weight_ih_l0"], params["weight_hh_l0"], params["bias_l0"])

x = rng.standard_normal((1, D))                                     # a batch of one frame (B=1, D)
y1, h1, c1, _ = R.lstm_step_forward(x, np.zeros((1, H)), np.zeros((1, H)), None, *W)   # h_0 = c_0 = 0
Y1, _ = Fn.lstm_forward(x[None], None, params)                      # X is time-major (T=1, B=1, D)
print("h_1 by the reference step:", np.round(h1[0], 6))
show("one step, max |reference - lstm_forward|", "step_diff", np.abs(h1 - Y1[0]).max())

# The recursion is this step in a loop (now W_hh matters, through h_{t-1}):
Xs = rng.standard_normal((5, 1, D))
h, c, hs = np.zeros((1, H)), np.zeros((1, H)), []
for t in range(5):
    _, h, c, _ = R.lstm_step_forward(Xs[t], h, c, None, *W)
    hs.append(h)
show("5 steps, max |reference loop - lstm_forward|", "loop_diff",
     np.abs(np.array(hs) - Fn.lstm_forward(Xs, None, params)[0]).max())

# %% [markdown]
# ## 2. The loss the checks use: E = Σ Y ⊙ R with a random R
# A gradient check needs a scalar.  With E = Σ Y every output has the same weight, ∂E/∂Y = 1, and
# a backward pass that mixes up output units (say it sends unit 0's error to unit 1 and back)
# gets exactly the same ones and so exactly the right answer: the bug is invisible.  With R
# random, ∂E/∂Y = R differs per unit, per frame and per sequence, so such mix-ups show.

# %%
Y, cache = Fn.lstm_forward(Xs, None, params)
Rw = rng.standard_normal(Y.shape)
swap = [1, 0] + list(range(2, H))                                   # "bug": units 0 and 1 swapped
for name, dY in [("plain sum", np.ones_like(Y)), ("random R", Rw)]:
    good = Fn.lstm_backward(dY, cache)[1]["weight_ih_l0"]
    bad = Fn.lstm_backward(dY[..., swap], cache)[1]["weight_ih_l0"]
    show(f"{name}: max |grad - grad with units 0,1 swapped|",
         "swap_" + name.split()[-1], np.abs(good - bad).max())

# %% [markdown]
# ## 3. Central differences, in float64
# ∂E/∂w ≈ (E(w + ε) − E(w − ε)) / 2ε has truncation error O(ε²) and round-off ≈ 1e-16·|E|/ε:
# too large an ε is inaccurate, too small drowns in round-off.  Compare with `lstm_backward`
# (BPTT, Eqs. B1-B9) on one recurrent weight, via the relative error |a − n| / (|a| + |n|).

# %%
def loss(p):
    return float(np.sum(Fn.lstm_forward(Xs, None, p)[0] * Rw))


j, k = 6, 2                                                         # a forget-gate row of W_hh
analytic = Fn.lstm_backward(Rw, Fn.lstm_forward(Xs, None, params)[1])[1]["weight_hh_l0"][j, k]
w = params["weight_hh_l0"]
for eps in (1e-1, 1e-3, 1e-5, 1e-7, 1e-9):
    old = w[j, k]
    w[j, k] = old + eps
    e_plus = loss(params)
    w[j, k] = old - eps
    e_minus = loss(params)
    w[j, k] = old                                                   # always restore the weight
    numeric = (e_plus - e_minus) / (2 * eps)
    print(f"  eps={eps:.0e}: numeric {numeric: .12f}   analytic {analytic: .12f}   "
          f"rel.err {float(relative_error(analytic, numeric)):.1e}")
    if eps == 1e-5:
        fd_err = float(relative_error(analytic, numeric))
show(f"W_hh[{j},{k}] by hand (eps=1e-5), relative error", "fd_relerr", fd_err)

# %% [markdown]
# The library does this for every element of every tensor and of the input:
# `check_network` takes a float64 copy of a network, a list of sequences of unequal lengths (so
# the batch is padded and masked), uses E = Σ_real Y ⊙ R, and a fourth-order stencil.  The
# default initialisation leaves biases at zero, which hides bias bugs: `randomize_parameters`.

# %%
net = Network.from_topology("FBB", n_in=3, n_hidden=3, n_out=2, dtype=np.float64)
randomize_parameters(net, seed=1, scale=0.5)                        # non-zero random biases
seqs = [rng.standard_normal((n, 3)) for n in (5, 2, 4)]
report = check_network(net, seqs, seed=2)
print(report)
show("check_network, FBB, lengths (5, 2, 4): worst relative error", "lib_worst", report.worst)

# %% [markdown]
# ## 4. BPTT, and a broken backward caught
# Back-propagation through time is `reference.lstm_step_backward`, Eqs. (B1)-(B9) and (G1)-(G5)
# of `docs/nn.md`, one a line, called by `reference.lstm_backward` for the steps in reverse order,
# carrying δh and δc from step t+1 to step t.  It must give the library's fast `lstm_backward`
# and the central differences of section 3 on every weight.  Then we plant two classic bugs in
# it, each a one-line edit of the reference's source (mutation testing):
#
# * **forget term dropped** (B8): δc_{t-1} loses δc̃_t ⊙ f_t, so the cell error no longer flows
#   back through time — the outputs are still right, only the gradient is wrong;
# * **gates swapped**: the errors of gates i and f exchanged when δz is assembled.

# %%
print(inspect.getsource(R.lstm_step_backward).split('"""')[2])    # BPTT through one step, as written
BUGS = {"forget": "forget_path", "swap": "gate_swap"}     # two of the bug hunt's mutations


def planted(bug):
    """reference.lstm_backward, from a copy of reference.py with one line edited (the bug):
    ``talkinghead.learn.mutations`` holds the edits the bug hunt (``talkinghead learn hunt``) plants."""
    if bug is None:
        return R.lstm_backward
    mutation = next(m for m in REFERENCE_MUTATIONS if m.name == BUGS[bug])
    print(f"planted ({mutation.label}): {mutation.good.strip()!r} -> {mutation.bad.strip()!r}")
    return module_from_source(plant(reference_source(), mutation), "planted_reference").lstm_backward


def worst_error_against_differences(T, bug=None, eps=1e-5):
    """Every weight of the reference LSTM on a T-step sequence: worst |a - n| / (|a| + |n|)."""
    X_ = rng.standard_normal((T, 1, D))
    R_ = rng.standard_normal((T, 1, H))
    grads = planted(bug)(R_, R.lstm_forward(X_, None, params)[1])[1]
    worst = 0.0
    for name, w_ in params.items():
        for idx in np.ndindex(w_.shape):
            old = w_[idx]
            w_[idx] = old + eps
            e_plus = np.sum(R.lstm_forward(X_, None, params)[0] * R_)
            w_[idx] = old - eps
            e_minus = np.sum(R.lstm_forward(X_, None, params)[0] * R_)
            w_[idx] = old
            worst = max(worst, float(relative_error(grads[name][idx], (e_plus - e_minus) / (2 * eps))))
    return worst


ref = R.lstm_backward(Rw, R.lstm_forward(Xs, None, params)[1])[1]
lib = Fn.lstm_backward(Rw, Fn.lstm_forward(Xs, None, params)[1])[1]
show("BPTT: reference vs fast lstm_backward, max |difference|", "hand_vs_lib",
     max(np.abs(ref[name] - lib[name]).max() for name in ref))
show("reference BPTT vs central differences, T=5: worst", "hand_fd", worst_error_against_differences(5))
show("forget term dropped, T=5: worst rel. error", "broken_forget", worst_error_against_differences(5, "forget"))
show("gates i, f swapped, T=5: worst rel. error", "broken_swap", worst_error_against_differences(5, "swap"))

# %% [markdown]
# **A check only tests the code it runs.**  With T = 1 there is no step t+1: δh and δc from the
# future are zero, and h_0 = c_0 = 0, so a bug in what flows back through time is invisible.
# The same check on one frame passes the broken (B8):

# %%
show("forget term dropped, T=1: worst rel. error", "hidden_T1", worst_error_against_differences(1, "forget"))

# %% [markdown]
# The library's own tests (`tests/nn/test_nn_gradcheck.py`) therefore check T = 1 *and* longer
# sequences, and masked batches of unequal lengths *and* equal lengths, because its fused kernel
# has separate branches for padded and unpadded steps.

# %% [markdown]
# ## 5. Masking: a padded batch = each sequence alone
# A padded step freezes h and c, outputs 0 and carries no error (L7, B1, B8, B9); the reverse
# direction starts at each sequence's own last frame.  So outputs and (summed) gradients of the
# padded batch equal those of the sequences run one by one, and dE/dX is exactly 0 on padding.

# %%
X, mask = pad_batch(seqs)                                           # (5, 3, 3), (5, 3) bool
Rw = rng.standard_normal(X.shape[:2] + (net.n_out,)) * mask[..., None]
Yb = net.forward(X, mask)
dXb = net.backward(Rw)
grad_batch = net.grad.copy()
out_diff = dx_diff = 0.0
grad_sum = np.zeros_like(grad_batch)
for b, s in enumerate(seqs):
    n = len(s)
    Ya = net.forward(s[:, None, :])                                 # (n, 1, 3): no padding
    dXa = net.backward(Rw[:n, b : b + 1])
    grad_sum += net.grad
    out_diff = max(out_diff, np.abs(Ya[:, 0] - Yb[:n, b]).max())
    dx_diff = max(dx_diff, np.abs(dXa[:, 0] - dXb[:n, b]).max())
show("max |output: batch - alone|", "mask_out_diff", out_diff)
show("max |input gradient: batch - alone|", "mask_dx_diff", dx_diff)
show("max |parameter gradient: batch - sum of alone|", "mask_grad_diff", np.abs(grad_batch - grad_sum).max())
show("max |input gradient on padded frames|", "pad_dx_max", np.abs(dXb[~mask]).max())

# %% [markdown]
# ## 6. Optional: the same gradients from torch autograd
# `interop.to_torch` builds a `torch.nn.Module` with the same weights (our one bias per direction
# goes to `bias_ih_l0`, zeros to `bias_hh_l0`; both get our bias gradient).  Autograd on the same
# loss must reproduce our hand-written BPTT to float64 round-off.

# %%
try:
    import torch
except ImportError:
    torch = None
    print("torch is not installed: skipping the torch comparison (pip install torch)")
if torch is not None:
    from talkinghead.nn import interop

    module = interop.to_torch(net)                                  # float64, like net
    Xt = torch.tensor(X, requires_grad=True)
    Yt = module(Xt, lengths=mask.sum(0))                            # packed sequences per LSTM
    (Yt * torch.from_numpy(Rw)).sum().backward()
    net.forward(X, mask)
    net.backward(Rw)                                                # net.grads: the batch again
    tgrad = {name: p.grad.numpy() for name, p in module.named_parameters()}
    worst = 0.0
    for name, g in net.grads.items():
        for tname in [name] if "bias_l0" not in name else [name.replace("bias_l0", "bias_ih_l0"),
                                                           name.replace("bias_l0", "bias_hh_l0")]:
            worst = max(worst, np.abs(g - tgrad[tname]).max())
    show("torch: max |output difference|", "torch_out_diff", np.abs(Yt.detach().numpy() - Yb).max())
    show("torch: max |input gradient difference|", "torch_dx_diff", np.abs(Xt.grad.numpy() - dXb).max())
    show("torch: max |parameter gradient difference|", "torch_grad_diff", worst)
