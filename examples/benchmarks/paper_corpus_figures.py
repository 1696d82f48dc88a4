#!/usr/bin/env python
"""The figures docs/corpus.md reports for a corpus made with ``corpus synth --preset paper``.

    talkinghead corpus synth -o out/paper --preset paper          # the corpus (a benchmark run)
    python examples/benchmarks/paper_corpus_figures.py out/paper --sample 20000

Prints the frame count, the shape components a 99 %-energy model keeps with the stored
(tracker-noise) landmarks and with the exact ones from ``truth/``, and the texture energy
of 100 texture components, for the paper's AAM recipe (20,000 random training frames).
"""

import argparse
import json
import time

import numpy as np

from talkinghead.aam import AAM
from talkinghead.corpus.build import TRUTH_FORMAT
from talkinghead.corpus.features import build_aam, corpus_landmarks
from talkinghead.corpus.format import Corpus
from talkinghead.fileio import load_npz


def shape_components(landmarks: np.ndarray, energy: float, sample: int, seed: int = 0) -> int:
    """Components of a 99 %-energy shape model of ``landmarks (T, 68, 2)``: the AAM's own
    reference frame, alignment and PCA steps, without its texture pass."""
    aam = AAM(n_shape=energy, seed=seed)
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(landmarks), size=min(sample, len(landmarks)), replace=False))
    lm = landmarks[idx]
    aam.model_indices_ = aam.scheme.indices(aam.model_group)
    aam.pose_indices_ = aam.scheme.indices(aam.pose_group)
    aam._fit_reference(lm)
    aam._fit_shape(aam._aligned_shapes(lm))
    return int(aam.shape_components_.shape[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus")
    ap.add_argument("--sample", type=int, default=20000, help="random training frames (the paper: 20,000)")
    ap.add_argument("--no-texture", action="store_true", help="skip the texture model (the slow part)")
    args = ap.parse_args()
    c = Corpus.open(args.corpus)
    train = c.split("train")
    out = {"utterances": len(c), "frames": c.n_frames, "train_frames": sum(u.n_frames for u in train)}
    stored = corpus_landmarks(train)
    exact = np.concatenate([load_npz(c.root / u.extra["truth"], TRUTH_FORMAT, 1)[0]["landmarks"] for u in train])
    out["shape_99_stored"] = shape_components(stored, 0.99, args.sample)
    out["shape_99_exact"] = shape_components(exact, 0.99, args.sample)
    if not args.no_texture:
        t0 = time.perf_counter()
        aam = build_aam(c, "train", sample=args.sample, n_shape=0.99, n_texture=100, n_appearance=0.98)
        out["aam_build_s"] = round(time.perf_counter() - t0, 1)
        out["shape_99_aam"] = aam.n_shape_
        out["texture_components"] = aam.n_texture_
        out["texture_energy_100"] = round(float(aam.texture_variances_.sum() / aam.texture_total_variance_), 4)
        out["appearance_98"] = aam.n_appearance_
        out["texture_method"] = aam.texture_info_.get("method")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
