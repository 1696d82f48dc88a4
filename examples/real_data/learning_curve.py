"""Learning curve: test error of the talking-head network against minutes of training speech.

Usage::

    talkinghead corpus synth -o paper100 --utterances 100 --preset paper
    python examples/real_data/learning_curve.py paper100 out/ [--minutes 0.5 1 2 4 all] [--hidden 64]

The corpus's stored validation and test splits stay fixed; the training utterances are taken in a
seeded random order and the first ones whose speech (non-silence phones, as ``corpus ingest``
counts it) reaches each number of minutes train one network each (``talkinghead.system.train``,
the fast recipe) on one AAM built from the whole training split.  Prints, per size, the test-split
metrics of Table 3 (Eqs. 16-19) for the network and for the phone-state-mean lookup fitted on the
same training utterances.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import numpy as np

from talkinghead import system
from talkinghead.corpus.format import Corpus
from talkinghead.corpus.ingest import corpus_summary


def speech_minutes(root, manifest, ids) -> float:
    m = {**manifest, "utterances": [u for u in manifest["utterances"] if u["id"] in set(ids)]}
    return corpus_summary(root, m).speech_minutes


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("corpus", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--minutes", nargs="+", default=["0.5", "1", "2", "4", "all"])
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--patience", type=int, default=6)
    p.add_argument("--aam-sample", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    full = Corpus.open(args.corpus)
    train_ids = [u.id for u in full.split("train")]
    order = list(np.random.default_rng(args.seed).permutation(train_ids))
    args.out.mkdir(parents=True, exist_ok=True)
    aam_path = args.out / "aam.npz"
    if not aam_path.exists():
        from talkinghead.corpus.features import build_aam

        build_aam(full, "train", sample=args.aam_sample, seed=args.seed).save(aam_path)
    rows = []
    for want in args.minutes:
        if want == "all":
            ids = order
        else:
            ids = []
            for uid in order:
                ids.append(uid)
                if speech_minutes(full.root, full.manifest, ids) >= float(want):
                    break
        manifest = copy.deepcopy(full.manifest)
        manifest["split"]["train"] = sorted(ids)
        sub = Corpus(full.root, manifest)
        minutes = speech_minutes(full.root, full.manifest, ids)
        t0 = time.perf_counter()
        res = system.train(sub, args.out / f"run_{want}", n_hidden=args.hidden, epochs=args.epochs,
                             patience=args.patience, seed=args.seed, aam=aam_path, progress=False)
        metrics = system.evaluate(res.model_path, aam_path, sub, "test")
        row = {"minutes_speech": round(minutes, 3), "utterances": len(ids), "train_s": round(time.perf_counter() - t0, 1),
               "best_epoch": res.best_epoch, "metrics": metrics}
        rows.append(row)
        net = next(k for k in metrics if k not in ("phone-state mean", "global mean"))
        print(f"{minutes:5.2f} min speech ({len(ids):3d} utt): network shape {metrics[net]['shape_rmse']:.3f} "
              f"texture {metrics[net]['texture_rmse']:.3f} appearance {metrics[net]['appearance_rmse']:.2f} "
              f"corr {metrics[net]['correlation']:.3f} | phone-state mean appearance "
              f"{metrics['phone-state mean']['appearance_rmse']:.2f} corr {metrics['phone-state mean']['correlation']:.3f}"
              f" | global mean appearance {metrics['global mean']['appearance_rmse']:.2f}  ({row['train_s']} s)",
              flush=True)
        (args.out / "learning_curve.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
