#!/usr/bin/env python
"""Cost of training the Table 3 HMM systems at a given corpus size, on generated labelled data
(no AAM, no video): ML-Viterbi monophones, ML-Baum–Welch tree, and that tree + MGE.

The data: ``--utterances`` utterances of ``--phones`` phones drawn from the ARPAbet set, each
phone 1–8 video frames (mean 4.5, about the paper preset's 138 frames per utterance at 30
phones), V of ``--dims`` dimensions = a smoothed phone-dependent target plus a left- and
right-context effect plus noise.  474 utterances × 30 phones ≈ the paper's 474 training
utterances (65k frames; 82k with validation and test).  Each system is trained in this process
one after another; the script prints per system the CPU time (user + system, ``getrusage``), the
wall time, the peak resident memory of the process so far and the load average, then one JSON
line.

    nice -n 10 python examples/benchmarks/bench_hmm_scale.py --utterances 474 --dims 87
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time

import numpy as np

from talkinghead.hmm.mge import MGE
from talkinghead.hmm.model import PhoneHMMs
from talkinghead.labels.phoneset import ARPABET_PHONES

PHONES = ["sil", *ARPABET_PHONES]


def make_data(n_utt: int, n_phones: int, D: int, seed: int = 0):
    """``(Ls, Vs)``: label matrices ``(T, 3K+3)`` and targets ``(T, D)`` (module text)."""
    rng = np.random.default_rng(seed)
    K = len(PHONES)
    target, left, right = rng.normal(size=(K, D)) * 3, rng.normal(size=(K, D)), rng.normal(size=(K, D))
    Ls, Vs = [], []
    for _ in range(n_utt):
        seq = [0, *rng.integers(1, K, size=n_phones), 0]
        seq = [p for i, p in enumerate(seq) if i == 0 or p != seq[i - 1]]
        durs = rng.integers(1, 9, size=len(seq))
        T = int(durs.sum())
        L, V = np.zeros((T, 3 * K + 3), np.float32), np.zeros((T, D))
        t = 0
        for i, (p, d) in enumerate(zip(seq, durs)):
            lp, rp = (seq[i - 1] if i else 0), (seq[i + 1] if i + 1 < len(seq) else 0)
            for j in range(d):
                L[t, [lp, K + p, 2 * K + rp, 3 * K + min(2, (3 * j) // d)]] = 1
                V[t] = target[p] + 0.5 * left[lp] * (1 - j / d) + 0.5 * right[rp] * (j / d)
                t += 1
        kernel = np.array([0.25, 0.5, 0.25])
        V = np.stack([np.convolve(np.pad(V[:, k], 1, mode="edge"), kernel, "valid") for k in range(D)], 1)
        Ls.append(L)
        Vs.append(V + 0.3 * rng.normal(size=V.shape))
    return Ls, Vs


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--utterances", type=int, default=474)
    ap.add_argument("--phones", type=int, default=30)
    ap.add_argument("--dims", type=int, default=87)
    ap.add_argument("--mge-epochs", type=int, default=10)
    args = ap.parse_args()
    n_val = max(1, args.utterances // 8)
    Ls, Vs = make_data(args.utterances + n_val, args.phones, args.dims)
    trL, trV, vaL, vaV = Ls[:args.utterances], Vs[:args.utterances], Ls[args.utterances:], Vs[args.utterances:]
    frames = sum(len(L) for L in trL)
    print(f"{args.utterances} training utterances, {frames} video frames, D = {args.dims}; "
          f"load average {os.getloadavg()[0]:.1f}")
    out = {"utterances": args.utterances, "frames": frames, "dims": args.dims, "systems": {}}
    systems = [("HMM-mono-Viterbi", dict(context="mono", training="viterbi"), 0),
               ("HMM-tree", dict(context="tree", training="baum-welch"), 0),
               ("HMM-tree+MGE", dict(context="tree", training="baum-welch"), args.mge_epochs)]
    for name, kw, mge_epochs in systems:
        c0, w0 = _cpu(), time.perf_counter()
        h = PhoneHMMs(**kw).fit(trL, trV, PHONES)
        if mge_epochs:
            MGE(epochs=mge_epochs).fit(h, trL, trV, vaL, vaV)
        row = {"cpu_s": round(_cpu() - c0, 1), "wall_s": round(time.perf_counter() - w0, 1),
               "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0),
               "states": int(h.means_.size // h.means_.shape[-1]), "load": round(os.getloadavg()[0], 1)}
        out["systems"][name] = row
        print(f"{name:<18} CPU {row['cpu_s']:8.1f} s  wall {row['wall_s']:8.1f} s  peak RSS {row['peak_rss_mb']:6d} MB"
              f"  {row['states']} states  load {row['load']}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
