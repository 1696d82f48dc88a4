"""Tiny labelled data for the HMM tests: random phone strings over K phones, each phone 1-4
video frames, V a smoothed phone-dependent target plus noise.  L has the layout of
talkinghead.labels.encode ([left K | current K | right K | state 3])."""

import numpy as np

PHONES = ["sil", "aa", "b", "iy", "k"]


def make_utterance(rng, K=len(PHONES), D=3, n_phones=8, targets=None):
    seq = [0] + list(rng.integers(1, K, size=n_phones)) + [0]
    seq = [p for i, p in enumerate(seq) if i == 0 or p != seq[i - 1]]
    durs = rng.integers(1, 5, size=len(seq))
    T = int(durs.sum())
    L = np.zeros((T, 3 * K + 3), np.float32)
    V = np.zeros((T, D))
    targets = np.arange(K * D, dtype=float).reshape(K, D) if targets is None else targets
    t = 0
    for i, (p, d) in enumerate(zip(seq, durs)):
        left = seq[i - 1] if i else 0
        right = seq[i + 1] if i + 1 < len(seq) else 0
        for j in range(d):
            L[t, left] = L[t, K + p] = L[t, 2 * K + right] = 1
            L[t, 3 * K + min(2, (3 * j) // d)] = 1
            V[t] = targets[p]
            t += 1
    kernel = np.array([0.25, 0.5, 0.25])
    V = np.stack([np.convolve(np.pad(V[:, d], 1, mode="edge"), kernel, "valid") for d in range(D)], 1)
    return L, V + 0.1 * rng.normal(size=V.shape)
