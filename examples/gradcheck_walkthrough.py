# %% [markdown]
# # Gradient-check walkthrough: LSTM, BPTT and how to trust a hand-written backward pass
#
# A script in Jupytext "percent" format: `python examples/gradcheck_walkthrough.py` runs it,
# Jupyter (with jupytext) or VS Code open it as a notebook.  Equations (L1)-(L7), (B1)-(B9) are
# those of `docs/nn.md`.  Every line ending in `[key]` is a number `tests/test_examples.py` checks.

# %%
import numpy as np

from talkinghead.nn import Network, pad_batch
from talkinghead.nn import functional as Fn
from talkinghead.nn.gradcheck import check_network, randomize_parameters, relative_error

rng = np.random.default_rng(0)


def show(label, key, value):
    """One result line: label, value, [key] (the key is what the test looks for)."""
    print(f"{label:<62} {value:.3e}  [{key}]")


# %% [markdown]
# ## 1. One LSTM step by hand
# Gates in torch's order i, f, g, o: one matrix product gives all four pre-activations z, then
# i, f, o = σ(z), g = tanh(z) (L1-L4), c = f ⊙ c_prev + i ⊙ g (L5), h = o ⊙ tanh(c) (L6).

# %%
D, H = 3, 4
params = {"weight_ih": rng.standard_normal((4 * H, D)) * 0.5,
          "weight_hh": rng.standard_normal((4 * H, H)) * 0.5,
          "bias": rng.standard_normal(4 * H) * 0.5}


def sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


def lstm_step(x, h_prev, c_prev, p):
    z = p["weight_ih"] @ x + p["weight_hh"] @ h_prev + p["bias"]   # (4H,): blocks i, f, g, o
    i, f, g, o = np.split(z, 4)
    i, f, g, o = sigmoid(i), sigmoid(f), np.tanh(g), sigmoid(o)     # (L1)-(L4)
    c = f * c_prev + i * g                                          # (L5)
    h = o * np.tanh(c)                                              # (L6)
    return h, c


x = rng.standard_normal(D)
h1, _ = lstm_step(x, np.zeros(H), np.zeros(H), params)             # h_0 = c_0 = 0, as the library
Y1, _ = Fn.lstm_forward(x[None, None, :], None, params)             # X is time-major (T=1, B=1, D)
print("h_1 by hand:", np.round(h1, 6))
show("one step, max |hand - lstm_forward|", "step_diff", np.abs(h1 - Y1[0, 0]).max())

# The recursion is this step in a loop (now W_hh matters, through h_{t-1}):
Xs = rng.standard_normal((5, 1, D))
h, c, hs = np.zeros(H), np.zeros(H), []
for t in range(5):
    h, c = lstm_step(Xs[t, 0], h, c, params)
    hs.append(h)
show("5 steps, max |hand loop - lstm_forward|", "loop_diff",
     np.abs(np.array(hs) - Fn.lstm_forward(Xs, None, params)[0][:, 0]).max())

# %% [markdown]
# ## 2. The loss the checks use: E = Σ Y ⊙ R with a random R
# A gradient check needs a scalar.  With E = Σ Y every output has the same weight, ∂E/∂Y = 1, and
# a backward pass that mixes up output units (say it sends unit 0's error to unit 1 and back)
# gets exactly the same ones and so exactly the right answer: the bug is invisible.  With R
# random, ∂E/∂Y = R differs per unit, per frame and per sequence, so such mix-ups show.

# %%
Y, cache = Fn.lstm_forward(Xs, None, params)
R = rng.standard_normal(Y.shape)
swap = [1, 0] + list(range(2, H))                                   # "bug": units 0 and 1 swapped
for name, dY in [("plain sum", np.ones_like(Y)), ("random R", R)]:
    good = Fn.lstm_backward(dY, cache)[1]["weight_ih"]
    bad = Fn.lstm_backward(dY[..., swap], cache)[1]["weight_ih"]
    show(f"{name}: max |grad - grad with units 0,1 swapped|",
         "swap_" + name.split()[-1], np.abs(good - bad).max())

# %% [markdown]
# ## 3. Central differences, in float64
# ∂E/∂w ≈ (E(w + ε) − E(w − ε)) / 2ε has truncation error O(ε²) and round-off ≈ 1e-16·|E|/ε:
# too large an ε is inaccurate, too small drowns in round-off.  Compare with `lstm_backward`
# (BPTT, Eqs. B1-B9) on one recurrent weight, via the relative error |a − n| / (|a| + |n|).

# %%
def loss(p):
    return float(np.sum(Fn.lstm_forward(Xs, None, p)[0] * R))


j, k = 6, 2                                                         # a forget-gate row of W_hh
analytic = Fn.lstm_backward(R, Fn.lstm_forward(Xs, None, params)[1])[1]["weight_hh"][j, k]
w = params["weight_hh"]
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
# ## 4. BPTT by hand, and a broken backward caught
# Back-propagation through time for the loop of section 1, Eqs. (B1)-(B9) of `docs/nn.md`,
# written as plainly as the forward step: walk the steps backwards, carrying δh and δc from step
# t+1 to step t.  It must give the library's `lstm_backward` gradients, and the central
# differences of section 3 on every weight.  Then we plant two classic bugs in it:
#
# * **forget term dropped** (B8): δc_{t-1} = δc_t ⊙ f_t becomes 0, so the cell error no longer
#   flows back through time — the outputs are still right, only the gradient is wrong;
# * **gates swapped**: the errors of gates i and f exchanged.

# %%
def lstm_forward_by_hand(X, p):
    """``X (T, D)`` -> ``Hs (T, H)`` and the per-step values BPTT needs (nothing recomputed)."""
    h, c, hs, steps = np.zeros(H), np.zeros(H), [], []
    for x in X:
        z = p["weight_ih"] @ x + p["weight_hh"] @ h + p["bias"]
        i, f, g, o = np.split(z, 4)
        i, f, g, o = sigmoid(i), sigmoid(f), np.tanh(g), sigmoid(o)
        c_new = f * c + i * g
        tc = np.tanh(c_new)
        steps.append((x, h, c, i, f, g, o, tc))
        h, c = o * tc, c_new
        hs.append(h)
    return np.array(hs), steps


def lstm_backward_by_hand(dHs, steps, p, bug=None):
    """``dHs (T, H)`` = ∂E/∂h_t -> gradients of the three weight tensors (same names as p)."""
    grads = {name: np.zeros_like(v) for name, v in p.items()}
    dh_next, dc_next = np.zeros(H), np.zeros(H)          # δh, δc arriving from step t+1
    for t in range(len(steps) - 1, -1, -1):
        x, h_prev, c_prev, i, f, g, o, tc = steps[t]
        dh = dHs[t] + dh_next                              # (B1)
        dc = dh * o * (1 - tc ** 2) + dc_next              # (B4)
        di, df, dg, do = dc * g, dc * c_prev, dc * i, dh * tc   # (B5)-(B7), (B3): before σ', tanh'
        if bug == "swap":
            di, df = df, di
        dz = np.concatenate([di * i * (1 - i), df * f * (1 - f), dg * (1 - g ** 2), do * o * (1 - o)])
        grads["weight_ih"] += np.outer(dz, x)              # weight gradients, summed over t
        grads["weight_hh"] += np.outer(dz, h_prev)
        grads["bias"] += dz
        dh_next = p["weight_hh"].T @ dz                    # (B9) δh_{t-1}
        dc_next = dc * f if bug != "forget" else np.zeros(H)   # (B8) δc_{t-1}
    return grads


def worst_error_against_differences(T, bug=None, eps=1e-5):
    """Every weight of the hand LSTM on a T-step sequence: worst |a - n| / (|a| + |n|)."""
    X_ = rng.standard_normal((T, D))
    R_ = rng.standard_normal((T, H))
    grads = lstm_backward_by_hand(R_, lstm_forward_by_hand(X_, params)[1], params, bug)
    worst = 0.0
    for name, w_ in params.items():
        for idx in np.ndindex(w_.shape):
            old = w_[idx]
            w_[idx] = old + eps
            e_plus = np.sum(lstm_forward_by_hand(X_, params)[0] * R_)
            w_[idx] = old - eps
            e_minus = np.sum(lstm_forward_by_hand(X_, params)[0] * R_)
            w_[idx] = old
            worst = max(worst, float(relative_error(grads[name][idx], (e_plus - e_minus) / (2 * eps))))
    return worst


hand = lstm_backward_by_hand(R[:, 0], lstm_forward_by_hand(Xs[:, 0], params)[1], params)
lib = Fn.lstm_backward(R, Fn.lstm_forward(Xs, None, params)[1])[1]
show("BPTT by hand vs lstm_backward, max |difference|", "hand_vs_lib",
     max(np.abs(hand[name] - lib[name]).max() for name in hand))
show("BPTT by hand vs central differences, T=5: worst", "hand_fd", worst_error_against_differences(5))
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
R = rng.standard_normal(X.shape[:2] + (net.n_out,)) * mask[..., None]
Yb = net.forward(X, mask)
dXb = net.backward(R)
grad_batch = net.grad.copy()
out_diff = dx_diff = 0.0
grad_sum = np.zeros_like(grad_batch)
for b, s in enumerate(seqs):
    n = len(s)
    Ya = net.forward(s[:, None, :])                                 # (n, 1, 3): no padding
    dXa = net.backward(R[:n, b : b + 1])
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
    (Yt * torch.from_numpy(R)).sum().backward()
    net.forward(X, mask)
    net.backward(R)                                                 # net.grads: the batch again
    tgrad = {name: p.grad.numpy() for name, p in module.named_parameters()}
    worst = 0.0
    for name, g in net.grads.items():
        for tname in [name] if "bias_l0" not in name else [name.replace("bias_l0", "bias_ih_l0"),
                                                           name.replace("bias_l0", "bias_hh_l0")]:
            worst = max(worst, np.abs(g - tgrad[tname]).max())
    show("torch: max |output difference|", "torch_out_diff", np.abs(Yt.detach().numpy() - Yb).max())
    show("torch: max |input gradient difference|", "torch_dx_diff", np.abs(Xt.grad.numpy() - dXb).max())
    show("torch: max |parameter gradient difference|", "torch_grad_diff", worst)
