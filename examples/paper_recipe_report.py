#!/usr/bin/env python
"""Has a trained network collapsed to the mean predictor?  Test-split metrics of run directories,
for the best weights (``model.npz``) and for the last epoch's weights (``train/checkpoint.npz``).

Table 1 of Fan et al. (2015) has networks (BBF-256, FFF-128, ...) whose correlation is about 0 and
whose RMSE equals that of predicting the mean: they output (nearly) the same vector for every frame.
This script prints, per run, one JSON line with the recipe, the parameter count, the epochs, and for
both sets of weights the four metrics of Eqs. 16–19 and the *spread* of the predictions,
``sqrt( Σ_d var_t(v̂_d) / Σ_d var_t(v_d) )`` over the test frames: 1 for predictions that move as much
as the truth, 0 for a constant predictor.  The global mean's metrics are printed with them.

    python examples/paper_recipe_report.py CORPUS RUN [RUN ...]

(docs/training.md, "The paper's recipe on the built-in speaker", was measured with it.)
"""

import argparse
import json
import sys

import numpy as np

from talkinghead.evaluate import METRICS, evaluate_predictions
from talkinghead.fileio import load_npz
from talkinghead.nn.modelio import Model, model_from_arrays
from talkinghead.nn.train import CHECKPOINT_FORMAT, CHECKPOINT_VERSION
from talkinghead.system import features, load_run, predict


def prediction_spread(V_hat, V) -> float:
    """``sqrt( Σ_d var_t(v̂_d) / Σ_d var_t(v_d) )`` over all frames of lists of ``(T_k, n_a)`` arrays."""
    P, T = np.vstack(V_hat), np.vstack(V)
    return float(np.sqrt(P.var(axis=0).sum() / T.var(axis=0).sum()))


def last_epoch_model(run) -> tuple[Model, int]:
    """The network and normaliser of the run's checkpoint (the weights after its last epoch)."""
    arrays, meta = load_npz(f"{run}/train/checkpoint.npz", CHECKPOINT_FORMAT, (CHECKPOINT_VERSION,))
    net, normaliser = model_from_arrays(arrays, meta, run)
    return Model(net=net, normaliser=normaliser, meta={}), int(meta["epoch"])


def report(corpus, run) -> dict:
    model, aam = load_run(run)
    _, L, V = features(corpus, aam, "test")
    _, _, trV = features(corpus, aam, "train")
    info = json.load(open(f"{run}/run.json", encoding="utf-8"))
    history = json.load(open(f"{run}/train/history.json", encoding="utf-8"))
    last, last_epoch = last_epoch_model(run)

    def scored(V_hat):
        m = evaluate_predictions(aam, V_hat, V)
        return {**{k: round(m[k], 3) for k in METRICS}, "spread": round(prediction_spread(V_hat, V), 4)}

    mean = np.vstack(trV).mean(axis=0)
    return {
        "run": str(run), "recipe": info["recipe"]["name"], "lr": info["recipe"]["optimizer"]["lr"],
        "batch_utterances": info["recipe"]["batch_size"]["utterances"], "n_params": info["network"]["n_params"],
        "blstm_nodes": info["network"]["blstm_nodes"], "epochs": len(history),
        "training_seconds": round(history[-1]["elapsed"], 1),
        "best": {"epoch": max(h["epoch"] for h in history if h["best"]), **scored(predict(model, L))},
        "last": {"epoch": last_epoch, **scored(last.predict(L))},
        "global_mean": scored([np.tile(mean, (len(v), 1)) for v in V]),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("corpus")
    p.add_argument("runs", nargs="+")
    args = p.parse_args(argv)
    for run in args.runs:
        print(json.dumps(report(args.corpus, run)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
