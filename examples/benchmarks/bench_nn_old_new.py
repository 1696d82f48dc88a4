"""Old vs new talkinghead.nn in ONE process: FBB-128 training step (loss_and_grad 16 x 150 +
MomentumSGD) and synthesis (predict 1 x 250), single calls alternating old/new, 1 BLAS thread.

Prepare the old code as a package of another name, then run (ROUNDS=10: 40 / 100 pairs)::

    mkdir -p /tmp/nn_old && git archive <old-commit> talkinghead | tar -x -C /tmp/nn_old
    cd /tmp/nn_old && mv talkinghead talkinghead_old && grep -rl talkinghead talkinghead_old --include=*.py \
        | xargs sed -i 's/\btalkinghead\./talkinghead_old./g; s/from talkinghead import/from talkinghead_old import/g'
    OLD=/tmp/nn_old ROUNDS=10 python examples/benchmarks/bench_nn_old_new.py
"""
import os
import sys
import time

sys.path.insert(0, os.environ.get("OLD", "/tmp/nn_old"))
import numpy as np
import talkinghead_old.nn as old_nn, talkinghead_old.nn.optim as old_optim
import talkinghead.nn as new_nn, talkinghead.nn.optim as new_optim
from talkinghead.threads import set_blas_threads, get_blas_threads
set_blas_threads(int(os.environ.get("THREADS", "1")))
rng = np.random.default_rng(0)
xs = [rng.standard_normal((150, 123)).astype(np.float32) for _ in range(16)]
ys = [rng.standard_normal((150, 87)).astype(np.float32) for _ in range(16)]
x1 = rng.standard_normal((250, 123)).astype(np.float32)
impl = {}
for name, nn, optim in [("old", old_nn, old_optim), ("new", new_nn, new_optim)]:
    net = nn.Network.from_topology("FBB", 123, 128, 87, seed=0, dtype=np.float32)
    opt = optim.MomentumSGD(lr=1e-6, momentum=0.9)
    def step(net=net, opt=opt):
        net.loss_and_grad(xs, ys); opt.step(net.flat, net.grad)
    def synth(net=net):
        net.predict([x1])
    impl[name] = (net, step, synth)
# same numbers?
a, b = impl["old"][0], impl["new"][0]
Ea, _ = a.loss_and_grad(xs, ys); Eb, _ = b.loss_and_grad(xs, ys)
print("E old/new", Ea, Eb, "max |grad diff|", float(np.abs(a.grad - b.grad).max()))
print("max |predict diff|", float(np.abs(a.predict([x1])[0] - b.predict([x1])[0]).max()))
def block(f, n):
    ts = []
    for _ in range(n):
        t = time.perf_counter(); f(); ts.append(time.perf_counter() - t)
    return ts
R = int(os.environ.get("ROUNDS", "8"))
print("load before:", open("/proc/loadavg").read().strip())
res = {k: {"train": [], "synth": []} for k in impl}
pairs = {"train": [], "synth": []}
for case, idx, n in (("train", 1, R * 4), ("synth", 2, R * 10)):
    for k in impl:
        block(impl[k][idx], 2)                      # warm
    for r in range(n):
        order = ["old", "new"] if r % 2 == 0 else ["new", "old"]
        t = {k: block(impl[k][idx], 1)[0] for k in order}
        for k in impl:
            res[k][case].append(t[k])
        pairs[case].append(t["new"] / t["old"])
print("load after:", open("/proc/loadavg").read().strip())
for case in ("train", "synth"):
    o, n_ = np.array(res["old"][case]) * 1e3, np.array(res["new"][case]) * 1e3
    q = np.percentile(pairs[case], [25, 50, 75])
    print(f"{case}: old median {np.median(o):.1f} ms (min {o.min():.1f}), new median {np.median(n_):.1f} ms "
          f"(min {n_.min():.1f}); paired new/old median {q[1]:.3f} (IQR {q[0]:.3f}-{q[2]:.3f}), "
          f"ratio of minima {n_.min()/o.min():.3f}, n={len(o)} pairs")
# the copy of the gradient that loss_and_grad now returns, against a step
net = impl["new"][0]
tc = block(net._grads_copy, 50)
print(f"grads copy: median {np.median(tc)*1e3:.3f} ms = {np.median(tc)/np.median(res['new']['train'])*100:.2f} % of a step")
