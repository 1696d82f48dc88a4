"""Trainer: learning, early stopping with restored best weights, exact resume after a real
interruption (in process and a killed subprocess), NaN handling, history files."""

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from talkinghead.errors import ModelFileError, NetworkError, TrainingError
from talkinghead.fileio import load_npz
from talkinghead.nn.modelio import load_model
from talkinghead.nn.optim import Adam, MomentumSGD
from talkinghead.nn.train import CHECKPOINT_FORMAT, Trainer, minibatches, sequence_sse

Network = pytest.importorskip("talkinghead.nn").Network


def smoothing_task(seed, n, d=3, lengths=(7, 15)):
    """A small problem that needs context on both sides: y_t = (x_{t-1} + x_{t+1}) / 2 (zero past the ends).

    Input sequences are random, of unequal lengths (so minibatches are padded)."""
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    for _ in range(n):
        T = int(rng.integers(lengths[0], lengths[1] + 1))
        x = rng.normal(size=(T, d))
        p = np.pad(x, ((1, 1), (0, 0)))
        xs.append(x)
        ys.append(0.5 * (p[:-2] + p[2:]))
    return xs, ys


def _net(topology="FB", hidden=8, seed=0, dtype=np.float64):
    return Network.from_topology(topology, n_in=3, n_hidden=hidden, n_out=3, seed=seed, dtype=dtype)


def _val_loss(net, tr, xs, ys):
    nz = tr.normaliser_
    y_hat = net.predict(nz.transform_x(xs, dtype=net.dtype))
    sse, n = sequence_sse(y_hat, nz.transform_y(ys, dtype=net.dtype))
    return sse / n


def test_minibatches_cover_every_sequence_once():
    rng = np.random.default_rng(0)
    batches = minibatches(10, 4, rng)
    assert [len(b) for b in batches] == [4, 4, 2]
    assert sorted(np.concatenate(batches).tolist()) == list(range(10))


def test_sequence_sse_is_eq10():
    a = [np.array([[1.0, 2.0]]), np.array([[0.0, 0.0], [3.0, 0.0]])]
    b = [np.array([[0.0, 0.0]]), np.array([[0.0, 1.0], [0.0, 0.0]])]
    # ½ (1 + 4) + ½ (1) + ½ (9) = 7.5 over 3 frames
    assert sequence_sse(a, b) == (7.5, 3)


def test_trainer_learns_a_bidirectional_task(tmp_path):
    xs, ys = smoothing_task(0, 80)
    vxs, vys = smoothing_task(1, 16)
    net = _net("FB", hidden=12)
    tr = Trainer(Adam(lr=0.01), batch_size=8, max_epochs=40, patience=40, seed=0,
                 checkpoint_dir=tmp_path, progress=False)
    tr.fit(net, xs, ys, vxs, vys)
    h = tr.history_
    assert len(h) == 40 and tr.n_epochs_ == 40 and not tr.stopped_early_
    assert h[-1]["train_loss"] < 0.1 * h[0]["train_loss"]
    # a feed-forward net sees only x_t, which says nothing about y_t: it cannot beat ~½·Σ var = 1.5
    ff = Trainer(Adam(lr=0.01), batch_size=8, max_epochs=15, patience=15, seed=0, progress=False)
    ff.fit(_net("FF", hidden=12), xs, ys, vxs, vys)
    assert ff.best_val_loss_ > 1.0
    assert tr.best_val_loss_ < 0.1 * ff.best_val_loss_
    # the net ends with the best weights: their validation error is the best one in the history
    assert _val_loss(net, tr, vxs, vys) == pytest.approx(min(r["val_loss"] for r in h), rel=1e-12)
    # history files
    js = json.loads((tmp_path / "history.json").read_text())
    assert [r["epoch"] for r in js] == list(range(1, 41))
    with open(tmp_path / "history.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 40 and float(rows[4]["val_loss"]) == pytest.approx(h[4]["val_loss"])
    assert {"train_loss", "val_loss", "val_rmse", "time"} <= set(rows[0])
    # the trained model file predicts in target units
    path = tr.save_model(tmp_path / "model.npz", meta={"task": "smoothing"})
    model = load_model(path)
    assert model.meta["task"] == "smoothing" and model.meta["training"]["best_epoch"] == tr.best_epoch_
    pred = model.predict(vxs)
    rmse = np.sqrt(np.mean(np.concatenate([(p - y) ** 2 for p, y in zip(pred, vys)])))
    assert rmse == pytest.approx(h[tr.best_epoch_ - 1]["val_rmse"], rel=1e-9)


def test_early_stopping_restores_the_best_weights(tmp_path):
    # few training sequences, a wide network and a large step: validation error turns up early
    xs, ys = smoothing_task(2, 4)
    vxs, vys = smoothing_task(3, 8)
    net = _net("BB", hidden=16)
    tr = Trainer(Adam(lr=0.05), batch_size=2, max_epochs=200, patience=4, seed=1,
                 checkpoint_dir=tmp_path, progress=False)
    tr.fit(net, xs, ys, vxs, vys)
    h = tr.history_
    assert tr.stopped_early_
    assert len(h) == tr.best_epoch_ + 4 < 200
    best = min(h, key=lambda r: r["val_loss"])
    assert best["epoch"] == tr.best_epoch_ and best["best"]
    assert all(r["val_loss"] >= best["val_loss"] for r in h[tr.best_epoch_:])
    assert _val_loss(net, tr, vxs, vys) == pytest.approx(best["val_loss"], rel=1e-12)
    # the checkpoint holds the last epoch's weights and the best ones; the net has the best
    arrays, meta = load_npz(tmp_path / "checkpoint.npz", CHECKPOINT_FORMAT, (1,))
    assert meta["finished"] and meta["epoch"] == len(h)
    assert arrays["best/flat"].tobytes() == net.flat.tobytes()
    last = np.concatenate([arrays["param/" + k].ravel() for k in net.params])
    assert not np.array_equal(last, net.flat)


def _trainer(ckpt, callbacks=(), opt=None, max_epochs=6):
    return Trainer(opt or MomentumSGD(lr=2e-3, momentum=0.9, clip_norm=50.0), batch_size=5, max_epochs=max_epochs,
                   patience=50, seed=3, checkpoint_dir=ckpt, progress=False, callbacks=callbacks)


def _strip_time(history):
    return [{k: v for k, v in r.items() if k not in ("time", "elapsed")} for r in history]


class Interrupt:
    """Raise KeyboardInterrupt (like Ctrl-C) at a given epoch and minibatch."""

    def __init__(self, epoch, batch):
        self.epoch, self.batch = epoch, batch

    def __call__(self, event, info):
        if event == "batch_end" and info["epoch"] == self.epoch and info["batch"] == self.batch:
            raise KeyboardInterrupt


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_resume_after_interrupt_is_bit_for_bit(tmp_path, dtype):
    xs, ys = smoothing_task(4, 17)
    vxs, vys = smoothing_task(5, 5)
    ref_net = _net("FB", seed=11, dtype=dtype)
    ref = _trainer(tmp_path / "ref").fit(ref_net, xs, ys, vxs, vys)

    net = _net("FB", seed=11, dtype=dtype)
    with pytest.raises(KeyboardInterrupt):
        _trainer(tmp_path / "run", callbacks=[Interrupt(epoch=4, batch=2)]).fit(net, xs, ys, vxs, vys)
    _, meta = load_npz(tmp_path / "run" / "checkpoint.npz", CHECKPOINT_FORMAT, (1,))
    assert meta["epoch"] == 3 and not meta["finished"]
    assert len(json.loads((tmp_path / "run" / "history.json").read_text())) == 3

    fresh = _net("FB", seed=99, dtype=dtype)       # other init: the weights must come from the checkpoint
    res = _trainer(tmp_path / "run").fit(fresh, xs, ys, vxs, vys, resume=True)
    assert fresh.flat.tobytes() == ref_net.flat.tobytes()
    assert _strip_time(res.history_) == _strip_time(ref.history_)
    assert res.best_epoch_ == ref.best_epoch_
    # a finished run resumes to the same result without training further
    again = _net("FB", seed=5, dtype=dtype)
    _trainer(tmp_path / "run").fit(again, xs, ys, vxs, vys, resume=True)
    assert again.flat.tobytes() == ref_net.flat.tobytes()


def test_resume_with_adam_and_a_larger_epoch_limit(tmp_path):
    xs, ys = smoothing_task(6, 9)
    vxs, vys = smoothing_task(7, 4)
    ref_net = _net(seed=1)
    _trainer(tmp_path / "ref", opt=Adam(0.01), max_epochs=5).fit(ref_net, xs, ys, vxs, vys)
    net = _net(seed=1)
    _trainer(tmp_path / "run", opt=Adam(0.01), max_epochs=2).fit(net, xs, ys, vxs, vys)
    _trainer(tmp_path / "run", opt=Adam(0.01), max_epochs=5).fit(net, xs, ys, vxs, vys, resume=True)
    assert net.flat.tobytes() == ref_net.flat.tobytes()


def test_resume_refuses_other_data_or_settings(tmp_path):
    xs, ys = smoothing_task(8, 6)
    net = _net()
    _trainer(tmp_path, max_epochs=1).fit(net, xs, ys)
    xs2, ys2 = smoothing_task(9, 6)
    with pytest.raises(ModelFileError, match="different training data"):
        _trainer(tmp_path, max_epochs=2).fit(net, xs2, ys2, resume=True)
    with pytest.raises(ModelFileError, match="settings"):
        _trainer(tmp_path, opt=Adam(), max_epochs=2).fit(net, xs, ys, resume=True)
    with pytest.raises(ModelFileError, match="network"):
        _trainer(tmp_path, max_epochs=2).fit(_net(hidden=5), xs, ys, resume=True)


SCRIPT = textwrap.dedent("""
    import sys, time
    import numpy as np
    sys.path.insert(0, {testdir!r})
    from test_nn_train import smoothing_task, _net, _trainer
    ckpt, mode = sys.argv[1], sys.argv[2]
    xs, ys = smoothing_task(4, 17)
    vxs, vys = smoothing_task(5, 5)

    def slow_down(event, info):
        # after epoch 3 is checkpointed, signal the parent and dawdle so it can kill us mid-epoch
        if event == "batch_end" and info["epoch"] == 4:
            open(ckpt + ".epoch4", "w").close()
            time.sleep(0.5)

    cbs = [slow_down] if mode == "victim" else []
    net = _net("FB", seed=11)
    _trainer(ckpt, callbacks=cbs).fit(net, xs, ys, vxs, vys, resume=(mode == "resume"))
    np.save(ckpt + ".final.npy", net.flat)
""")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_resume_after_sigkill_of_a_training_process(tmp_path):
    script = tmp_path / "run_train.py"
    script.write_text(SCRIPT.format(testdir=str(Path(__file__).parent)))
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    ckpt = str(tmp_path / "run")
    victim = subprocess.Popen([sys.executable, str(script), ckpt, "victim"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    marker = Path(ckpt + ".epoch4")
    deadline = time.monotonic() + 60
    while not marker.exists() and victim.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert marker.exists(), victim.communicate()[1].decode()[-2000:]
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    assert victim.returncode == -signal.SIGKILL
    assert not Path(ckpt + ".final.npy").exists()
    _, meta = load_npz(Path(ckpt) / "checkpoint.npz", CHECKPOINT_FORMAT, (1,))
    assert meta["epoch"] == 3
    # no half-written temporary files were promoted; leftovers (if any) are hidden .tmp files
    assert sorted(p.name for p in Path(ckpt).iterdir() if not p.name.endswith(".tmp")) == \
        ["checkpoint.npz", "history.csv", "history.json"]

    for mode, d in (("resume", ckpt), ("fresh", str(tmp_path / "ref"))):
        out = subprocess.run([sys.executable, str(script), d, mode], env=env, capture_output=True, text=True,
                             timeout=120)
        assert out.returncode == 0, out.stderr[-2000:]
    resumed = np.load(ckpt + ".final.npy")
    uninterrupted = np.load(str(tmp_path / "ref") + ".final.npy")
    assert resumed.tobytes() == uninterrupted.tobytes()


def test_nan_loss_stops_and_keeps_the_last_good_checkpoint(tmp_path):
    xs, ys = smoothing_task(10, 10)
    vxs, vys = smoothing_task(11, 4)
    net = _net()
    holder = {}

    def blow_up(event, info):
        # after epoch 2, a catastrophic learning rate makes the weights (and the loss) overflow
        if event == "epoch_end" and info["epoch"] == 2:
            holder["tr"].optimizer_.lr = 1e300
            holder["good"] = net.flat.copy()

    tr = Trainer(MomentumSGD(lr=1e-3, momentum=0.5), batch_size=5, max_epochs=20, patience=20, seed=0,
                 checkpoint_dir=tmp_path, progress=False, callbacks=[blow_up])
    holder["tr"] = tr
    with np.errstate(all="ignore"):
        with pytest.raises(TrainingError, match=r"non-finite .* epoch 3") as exc:
            tr.fit(net, xs, ys, vxs, vys)
    assert "checkpoint" in str(exc.value) and "epoch 2" in str(exc.value)
    arrays, meta = load_npz(tmp_path / "checkpoint.npz", CHECKPOINT_FORMAT, (1,))
    assert meta["epoch"] == 2
    saved = np.concatenate([arrays["param/" + k].ravel() for k in net.params])
    assert np.all(np.isfinite(saved))
    np.testing.assert_array_equal(saved, holder["good"])
    np.testing.assert_array_equal(net.flat, holder["good"])      # the network is back at epoch 2


def test_bad_training_data_is_reported():
    net = _net()
    xs, ys = smoothing_task(12, 3)
    with pytest.raises(NetworkError, match="3 input sequences but 2 target"):
        Trainer(progress=False).fit(net, xs, ys[:2])
    with pytest.raises(NetworkError, match="sequence 1 has shape"):
        Trainer(progress=False).fit(net, [xs[0], xs[1][:, :2], xs[2]], ys)
    bad = [y.copy() for y in ys]
    bad[2][0, 0] = np.nan
    with pytest.raises(NetworkError, match="sequence 2 contains NaN"):
        Trainer(progress=False).fit(net, xs, bad)
    with pytest.raises(NetworkError, match="frames"):
        Trainer(progress=False).fit(net, xs, [ys[0][:-1], ys[1], ys[2]])
    with pytest.raises(NetworkError, match="patience"):
        Trainer(patience=0)


def test_progress_bar_goes_to_stderr_and_can_be_disabled(capsys):
    xs, ys = smoothing_task(13, 4)
    Trainer(Adam(0.01), batch_size=2, max_epochs=2, progress=True).fit(_net(), xs, ys, xs, ys)
    err = capsys.readouterr()
    assert "training" in err.err and err.out == ""
    Trainer(Adam(0.01), batch_size=2, max_epochs=2, progress=False).fit(_net(), xs, ys, xs, ys)
    assert "training" not in capsys.readouterr().err


def test_without_normalisation_losses_are_in_target_units():
    xs, ys = smoothing_task(14, 6)
    tr = Trainer(Adam(0.01), batch_size=3, max_epochs=3, normalise_inputs=False, normalise_targets=False,
                 progress=False).fit(_net(), xs, ys, xs, ys)
    assert tr.normaliser_.x_mean_ is None and tr.normaliser_.y_mean_ is None
    for r in tr.history_:   # val_loss = ½ SSE per frame, val_rmse per element: rmse² = 2 · loss / D
        assert r["val_rmse"] ** 2 == pytest.approx(2 * r["val_loss"] / 3, rel=1e-12)
    model = tr.model()
    for a, b in zip(model.predict(xs), tr.net_.predict(xs)):
        np.testing.assert_array_equal(a, b)


def test_frame_rmse_is_eq18():
    from talkinghead.nn.train import frame_rmse

    a = [np.array([[3.0, 4.0]]), np.array([[0.0, 0.0], [1.0, 1.0]])]
    b = [np.array([[0.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 0.0]])]
    # per frame sqrt(‖d‖² / 2): sqrt(25/2), 0, 1 -> mean over 3 frames
    assert frame_rmse(a, b) == pytest.approx((np.sqrt(12.5) + 0 + 1) / 3)


def test_stopping_on_the_raw_rmse_picks_the_epoch_of_the_best_eq18(tmp_path):
    """stop_on="rmse": the best epoch is the one with the lowest Eq. 18 RMSE of the raw targets on
    the validation split, whatever the z-scored loss says; targets of very unequal scale make the
    two differ."""
    from talkinghead.nn.train import frame_rmse

    xs, ys = smoothing_task(2, 4)
    vxs, vys = smoothing_task(3, 8)
    scale = np.array([100.0, 1.0, 0.01])
    ys, vys = [y * scale for y in ys], [y * scale for y in vys]
    seen = {}

    def record(event, info):  # the raw-V RMSE of each epoch's weights, computed here independently
        if event == "epoch_end":
            nz = tr.normaliser_
            y_hat = nz.inverse_y(net.predict(nz.transform_x(vxs, dtype=net.dtype)))
            seen[info["epoch"]] = frame_rmse(y_hat, vys)

    net = _net("BB", hidden=16)
    tr = Trainer(Adam(lr=0.05), batch_size=2, max_epochs=40, patience=4, seed=1, progress=False,
                 stop_on="rmse", callbacks=[record])
    tr.fit(net, xs, ys, vxs, vys)
    assert tr.best_epoch_ == min(seen, key=seen.get)
    assert all(v >= seen[tr.best_epoch_] for e, v in seen.items() if e > tr.best_epoch_)
    with pytest.raises(NetworkError, match="stop_on"):
        Trainer(stop_on="val")
