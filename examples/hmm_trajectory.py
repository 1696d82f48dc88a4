"""Draw one appearance dimension of a test utterance: recorded (AAM projection), a network run
and an HMM run, as in docs/img/hmm_trajectory.png.

    python examples/hmm_trajectory.py fbb128/ hmm_mono/ --corpus corpus120/ -o trajectory.png
"""

import argparse

import cv2
import numpy as np

from talkinghead.system import features, load_run, open_corpus, predict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("net_run")
    ap.add_argument("hmm_run")
    ap.add_argument("--corpus", required=True)
    ap.add_argument("--dim", type=int, default=0, help="appearance dimension (0-based)")
    ap.add_argument("-o", "--output", default="trajectory.png")
    a = ap.parse_args()
    c = open_corpus(a.corpus)
    net, aam = load_run(a.net_run)
    hmm, _ = load_run(a.hmm_run)
    u = max(c.split("test"), key=lambda x: x.n_frames)
    _, (L,), (V,) = features(c, aam, [u])
    names = ["recorded (AAM)", net.meta["pipeline"]["name"], hmm.meta["pipeline"]["name"]]
    curves = [V[:, a.dim], predict(net, [L])[0][:, a.dim], predict(hmm, [L])[0][:, a.dim]]
    colours = [(0, 0, 0), (200, 60, 0), (0, 0, 220)]  # BGR: black, blue, red
    H, step = 220, 6
    img = np.full((H, step * len(V), 3), 255, np.uint8)
    lo, hi = min(v.min() for v in curves), max(v.max() for v in curves)
    for v, col in zip(curves, colours):
        pts = np.stack([np.arange(len(v)) * step, (H - 20) - (v - lo) / (hi - lo) * (H - 40)], 1)
        cv2.polylines(img, [pts.astype(np.int32)], False, col, 2, cv2.LINE_AA)
    title = f"{u.id}, appearance dim {a.dim + 1}: black {names[0]}, blue {names[1]}, red {names[2]}"
    cv2.putText(img, title, (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.imwrite(a.output, img)
    print(f"wrote {a.output} ({u.id}, {len(V)} frames)")


if __name__ == "__main__":
    main()
