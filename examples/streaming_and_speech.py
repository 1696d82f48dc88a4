"""The experiments of docs/streaming.md ("Test error against lookahead") and docs/training.md
("Labels, audio and both"), through the Python API at a scale stated by the arguments: a quick
version for a small corpus (the docs' tables, at the paper's scale, are made with the
``talkinghead train`` / ``compare`` / ``evaluate`` commands they show).

    python examples/streaming_and_speech.py lookahead CORPUS OUT [--hidden 64 --epochs 30]
    python examples/streaming_and_speech.py inputs CORPUS OUT [--hidden 64 --epochs 30]

Both build (or reuse) one AAM on the corpus' training split in ``OUT/aam.npz``, take L, V and the
acoustic features of the train / valid / test splits, train FBB networks with the fast recipe
(Adam, z-scored inputs and targets, early stopping on the validation split) and print a markdown
table of the test metrics (Eqs. 16-19) with the lip-sync offset of each system
(:mod:`talkinghead.audio.sync`, mouth opening of V̂ against the test audio's MFCCs):

* ``lookahead``: latency-controlled networks (chunk 1) trained with lookahead 0, 2, 4, 8 frames and
  the whole-utterance network ("full"); beside each, the full network run with that lookahead
  without retraining (what a model trained offline gives when streamed);
* ``inputs``: whole-utterance networks reading labels, audio (MFCC + Δ + ΔΔ) and both.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from talkinghead.audio.sync import measure_sync, mouth_opening_from_appearance
from talkinghead.evaluate import evaluate_predictions
from talkinghead.nn import Network
from talkinghead.nn.optim import Adam
from talkinghead.nn.train import Trainer
from talkinghead.system import build_or_load_aam, features, open_corpus
from talkinghead.audio.inputs import audio_inputs, combine


def _data(corpus, out: Path, aam_sample: int, max_train: int | None = None):
    c = open_corpus(corpus)
    aam = build_or_load_aam(c, out / "aam.npz", aam_sample,
                            {"n_shape": 0.99, "n_texture": 0.95, "n_appearance": 0.95}, 0, False)
    data = {}
    for split in ("train", "valid", "test"):
        ids, L, V = features(c, aam, split)
        if split == "train" and max_train:
            ids, L, V = ids[:max_train], L[:max_train], V[:max_train]
        utts = [c[i] for i in ids]
        data[split] = {"ids": ids, "L": L, "V": V, "A": audio_inputs(utts, c.fps), "utts": utts}
    return c, aam, data


def _train(X, V, vX, vV, args, chunk=None, lookahead=0):
    net = Network.from_topology("FBB", X[0].shape[1], args.hidden, V[0].shape[1], seed=args.seed,
                                chunk=chunk, lookahead=lookahead)
    tr = Trainer(Adam(args.lr), batch_size=8, max_epochs=args.epochs, patience=args.patience, seed=args.seed,
                 min_delta=0.0, progress=False)
    t0 = time.perf_counter()
    tr.fit(net, X, V, vX, vV)
    return tr.model(), tr.best_epoch_, time.perf_counter() - t0


def _row(aam, model, X, V, A, fps):
    Vh = [np.asarray(v, np.float64) for v in model.predict(X)]
    m = evaluate_predictions(aam, Vh, V)
    offs = [measure_sync(mouth_opening_from_appearance(aam, v), a, fps).offset_ms for v, a in zip(Vh, A)]
    m["sync_offset_ms"] = float(np.median(offs))
    return m


def _fmt(m):
    return (f"{m['shape_rmse']:.3f} | {m['texture_rmse']:.3f} | {m['appearance_rmse']:.3f} | "
            f"{m['correlation']:.3f} | {m['sync_offset_ms']:+.0f}")


def lookahead(args):
    c, aam, d = _data(args.corpus, args.out, args.aam_sample, args.max_train)
    tr, va, te = d["train"], d["valid"], d["test"]
    rows = {}
    full, ep, sec = _train(tr["L"], tr["V"], va["L"], va["V"], args)
    for k in args.lookaheads:
        model, ep_k, sec_k = _train(tr["L"], tr["V"], va["L"], va["V"], args, chunk=1, lookahead=k)
        streamed = type(full)(net=full.net.with_chunking(1, k), normaliser=full.normaliser, meta=full.meta)
        rows[k] = {"trained": _row(aam, model, te["L"], te["V"], te["A"], c.fps), "best_epoch": ep_k,
                   "seconds": sec_k, "full_streamed": _row(aam, streamed, te["L"], te["V"], te["A"], c.fps)}
    rows["full"] = {"trained": _row(aam, full, te["L"], te["V"], te["A"], c.fps), "best_epoch": ep, "seconds": sec}
    print("| lookahead | shape RMSE | texture RMSE | appearance RMSE | correlation | sync offset ms "
          "| full network streamed: appearance RMSE | correlation |")
    print("|---|---|---|---|---|---|---|---|")
    for k, r in rows.items():
        extra = (f"{r['full_streamed']['appearance_rmse']:.3f} | {r['full_streamed']['correlation']:.3f}"
                 if "full_streamed" in r else "— | —")
        name = "full (whole utterance)" if k == "full" else f"{k} frames ({k * 40} ms)"
        print(f"| {name} | {_fmt(r['trained'])} | {extra} |")
    return rows


def inputs(args):
    c, aam, d = _data(args.corpus, args.out, args.aam_sample, args.max_train)
    tr, va, te = d["train"], d["valid"], d["test"]
    rows = {}
    for kind in ("labels", "audio", "both"):
        X = [combine(kind, L, A) for L, A in zip(tr["L"], tr["A"])]
        vX = [combine(kind, L, A) for L, A in zip(va["L"], va["A"])]
        tX = [combine(kind, L, A) for L, A in zip(te["L"], te["A"])]
        model, ep, sec = _train(X, tr["V"], vX, va["V"], args)
        rows[kind] = {"trained": _row(aam, model, tX, te["V"], te["A"], c.fps), "best_epoch": ep, "seconds": sec,
                      "n_in": X[0].shape[1]}
    rec = [_row(aam, type("Truth", (), {"predict": staticmethod(lambda xs: xs)})(), te["V"], te["V"], te["A"], c.fps)]
    print("| input | n_in | shape RMSE | texture RMSE | appearance RMSE | correlation | sync offset ms |")
    print("|---|---|---|---|---|---|---|")
    for kind, r in rows.items():
        print(f"| {kind} | {r['n_in']} | {_fmt(r['trained'])} |")
    print(f"| (recorded video) | — | 0 | 0 | 0 | 1 | {rec[0]['sync_offset_ms']:+.0f} |")
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("experiment", choices=("lookahead", "inputs"))
    p.add_argument("corpus", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--patience", type=int, default=6)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--aam-sample", type=int, default=2000)
    p.add_argument("--lookaheads", type=int, nargs="+", default=[0, 2, 4, 8])
    p.add_argument("--max-train", type=int, default=None, help="train on the first N training utterances only")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rows = lookahead(args) if args.experiment == "lookahead" else inputs(args)
    (args.out / f"{args.experiment}.json").write_text(json.dumps(rows, indent=2, default=float))
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
