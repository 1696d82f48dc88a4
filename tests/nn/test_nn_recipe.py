"""talkinghead.nn.recipe (the fast and paper recipes, BLSTM node counting) and the Trainer's
relative early-stopping tolerance."""

import math

import numpy as np
import pytest

from talkinghead.errors import ModelFileError, NetworkError
from talkinghead.fileio import load_npz, save_npz
from talkinghead.nn import Network
from talkinghead.nn.optim import MomentumSGD
from talkinghead.nn.recipe import hidden_sizes, resolve_recipe
from talkinghead.nn.train import CHECKPOINT_FORMAT, Trainer, improves

from test_nn_train import smoothing_task


def test_the_paper_recipe_is_section_5_1():
    r = resolve_recipe("paper")
    assert (r["optimizer"], r["lr"], r["momentum"]) == ("sgd", 1e-6, 0.9)
    assert r["normalise_inputs"] is False and r["normalise_targets"] is False
    assert r["init"] == "gaussian" and r["init_std"] is None and "raw" in r["loss"]
    f = resolve_recipe("fast")
    assert (f["optimizer"], f["lr"], f["momentum"]) == ("adam", 1e-3, None)
    assert f["normalise_inputs"] and f["normalise_targets"] and "z-scored" in f["loss"]
    # explicit choices override the recipe's
    o = resolve_recipe("paper", optimizer="adam", lr=3e-4)
    assert (o["optimizer"], o["lr"], o["normalise_targets"]) == ("adam", 3e-4, False)
    assert resolve_recipe("fast", optimizer="sgd", momentum=0.5)["momentum"] == 0.5
    with pytest.raises(NetworkError, match="unknown recipe 'slow'"):
        resolve_recipe("slow")
    with pytest.raises(NetworkError, match="unknown optimizer"):
        resolve_recipe("fast", optimizer="rmsprop")


def test_blstm_nodes_total_splits_b_layers_over_both_directions():
    assert hidden_sizes("FBB", 128) == [128, 128, 128]
    assert hidden_sizes("FBB", 128, "total") == [128, 64, 64]
    assert hidden_sizes("BFL", [10, 6, 4], "total") == [5, 6, 4]
    # a B layer of "128 nodes in total" has as many outputs as an F layer of 128
    per_dir = Network.from_topology("FB", 5, hidden_sizes("FB", 8), 3)
    total = Network.from_topology("FB", 5, hidden_sizes("FB", 8, "total"), 3)
    assert per_dir.layers[1].n_out == 16 and total.layers[1].n_out == 8
    # parameters by hand: F 5->8 (40 + 8); BLSTM per direction 4H(D + H) + 4H; output 2H·3 + 3
    def count(H):
        return 5 * 8 + 8 + 2 * (4 * H * (8 + H) + 4 * H) + 2 * H * 3 + 3
    assert per_dir.n_params == count(8) and total.n_params == count(4)
    with pytest.raises(NetworkError, match="even"):
        hidden_sizes("B", 7, "total")
    with pytest.raises(NetworkError, match="blstm_nodes"):
        hidden_sizes("B", 8, "both")


def test_improves_absolute_and_relative():
    assert improves(5.0, math.inf, 0.1, relative=True)          # the first epoch
    assert improves(0.95, 1.0, 0.01) and not improves(0.995, 1.0, 0.01)
    assert improves(98.0, 100.0, 0.01, relative=True)           # 2 % better than the best
    assert not improves(99.5, 100.0, 0.01, relative=True)       # 0.5 %: no obvious change
    assert not improves(99.5, 100.0, 1.0)                       # the same 0.01 absolute would count
    assert improves(99.5, 100.0, 0.0, relative=True)


def _net():
    return Network.from_topology("FB", n_in=3, n_hidden=6, n_out=3, seed=0, dtype=np.float64)


def test_relative_min_delta_stops_training_earlier():
    xs, ys = smoothing_task(1, 12)
    vxs, vys = smoothing_task(2, 4)
    runs = {}
    for rel in (0.0, 0.2):
        tr = Trainer(MomentumSGD(1e-3, 0.9), batch_size=4, max_epochs=30, patience=2, min_delta=rel,
                     relative_delta=True, seed=0, progress=False, normalise_targets=False)
        tr.fit(_net(), xs, ys, vxs, vys)
        runs[rel] = tr
    assert runs[0.2].n_epochs_ < runs[0.0].n_epochs_ and runs[0.2].stopped_early_
    # each epoch marked best lowered the best validation error by more than 20 %
    best = math.inf
    for rec in runs[0.2].history_:
        assert rec["best"] == (rec["val_loss"] < 0.8 * best)
        if rec["best"]:
            best = rec["val_loss"]
    assert runs[0.2].summary()["trainer"]["relative_delta"] is True
    with pytest.raises(NetworkError, match="min_delta"):
        Trainer(min_delta=-1)


def test_the_paper_recipe_trains_on_raw_targets():
    xs, ys = smoothing_task(3, 6)
    ys = [100.0 * y + 50.0 for y in ys]                        # raw units, far from zero mean / unit sd
    tr = Trainer(MomentumSGD(1e-6, 0.9), batch_size=3, max_epochs=2, patience=2, normalise_inputs=False,
                 normalise_targets=False, seed=0, progress=False).fit(_net(), xs, ys)
    assert tr.normaliser_.y_mean_ is None and tr.normaliser_.x_mean_ is None
    # the validation loss is the per-frame ½‖v̂ − v‖² of the raw targets
    y_hat = tr.net_.predict(xs)
    want = sum(0.5 * np.sum((a - b) ** 2) for a, b in zip(y_hat, ys)) / sum(len(y) for y in ys)
    assert tr.best_val_loss_ == pytest.approx(want, rel=1e-9)


def test_checkpoints_written_before_relative_delta_still_resume(tmp_path):
    xs, ys = smoothing_task(4, 6)
    tr = Trainer(MomentumSGD(1e-3, 0.9), batch_size=3, max_epochs=1, patience=5, seed=0, checkpoint_dir=tmp_path,
                 progress=False)
    tr.fit(_net(), xs, ys)
    arrays, meta = load_npz(tmp_path / "checkpoint.npz", CHECKPOINT_FORMAT, (1,))
    del meta["settings"]["relative_delta"]                     # as an older version wrote it
    save_npz(tmp_path / "checkpoint.npz", arrays, meta)
    again = Trainer(MomentumSGD(1e-3, 0.9), batch_size=3, max_epochs=2, patience=5, seed=0, checkpoint_dir=tmp_path,
                    progress=False).fit(_net(), xs, ys, resume=True)
    assert again.n_epochs_ == 2 and len(again.history_) == 2
    with pytest.raises(ModelFileError, match="settings"):
        Trainer(MomentumSGD(1e-3, 0.9), batch_size=3, max_epochs=3, patience=5, seed=0, checkpoint_dir=tmp_path,
                progress=False, relative_delta=True).fit(_net(), xs, ys, resume=True)


def test_count_params_without_building_matches_the_network():
    from talkinghead.nn import Network
    from talkinghead.nn.recipe import count_params

    for topo, h in (("FBB", 8), ("BF", 5), ("F", 3), ("BBB", 4), ("FB", [6, 3])):
        assert count_params(topo, h, 7, 4) == Network.from_topology(topo, 7, h, 4).n_params, topo
