"""talkinghead.experiments.sweep: the grid of Tables 1-2 on a tiny corpus (2 epochs, a few
nodes), on the in-process path, the local process pool and a Dask LocalCluster; resume after
a kill; a changed setting refused; Table 1 and the figure from hand-made rows."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from talkinghead.cli import main
from talkinghead.errors import MissingDependencyError, NetworkError, TrainingError
from talkinghead.experiments import sweep as S
from talkinghead.experiments import table1
from talkinghead.experiments.executors import dask_executor, local_executor, ship
from talkinghead.nn.modelio import load_model

REPO = Path(__file__).resolve().parents[2]
GRID = dict(topologies=["FBB", "F"], nodes=[4, 6], seeds=[0])
OPTIONS = {"epochs": 2, "patience": 2, "batch_size": 2}


#: A small AAM: enough components to give non-trivial metrics, built from few frames.
AAM_PARAMS = {"n_shape": 0.99, "n_texture": 10, "n_appearance": 0.98}
AAM_SAMPLE = 300


@pytest.fixture(scope="session")
def tiny_corpus(tmp_path_factory):
    """Six ARCTIC utterances of the built-in speaker (4 train / 1 valid / 1 test), no audio."""
    from talkinghead.corpus.build import synthesize_corpus

    root = tmp_path_factory.mktemp("corpus") / "synth6"
    synthesize_corpus(root, n_utterances=6, seed=3, use_festival=False, jobs=1, progress=False)
    return root


@pytest.fixture(scope="session")
def tiny_aam(tiny_corpus, tmp_path_factory):
    """``aam.npz`` + ``aam.json`` of the tiny corpus as a sweep directory would hold them."""
    from talkinghead.system import build_or_load_aam

    d = tmp_path_factory.mktemp("aam")
    build_or_load_aam(tiny_corpus, d / "aam.npz", AAM_SAMPLE, AAM_PARAMS, 0)
    return d


def _new_sweep_dir(parent: Path, aam_dir: Path) -> Path:
    """A sweep directory holding the test session's AAM (``build_or_load_aam`` then reuses it)."""
    d = parent / "sweep"
    d.mkdir()
    for name in ("aam.npz", "aam.json"):
        shutil.copy2(aam_dir / name, d / name)
    return d


@pytest.fixture
def sweep_dir(tmp_path, tiny_aam):
    return _new_sweep_dir(tmp_path, tiny_aam)


def _sweep(corpus, out, executor=None, options=OPTIONS, **grid):
    return S.sweep(corpus, out, **{**GRID, **grid}, train_options=options, aam_params=AAM_PARAMS,
                   aam_sample=AAM_SAMPLE, executor=executor, progress=False)


@pytest.fixture
def no_matplotlib(monkeypatch):
    """The figure drawn by the OpenCV fallback: importing and running matplotlib is the slowest
    part of a tiny sweep, and one test draws with it already."""
    monkeypatch.setitem(sys.modules, "matplotlib", None)


def _without_time(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def _stamps(d: Path) -> dict:
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(d.iterdir())}


@pytest.fixture(scope="module")
def local_run(tiny_corpus, tiny_aam, tmp_path_factory):
    """The grid on a local process pool of one worker."""
    out = _new_sweep_dir(tmp_path_factory.mktemp("local"), tiny_aam)
    with local_executor(1) as ex:
        rows = _sweep(tiny_corpus, out, ex)
    return out, rows


# ----------------------------------------------------------------------------- the grid and options

def test_grid_is_table2_order_seed_major_and_checks_topologies():
    jobs = S.grid(["fbb", "F", "BBB", "F"], [256, 128], [1, 0])
    assert [j.name for j in jobs[:3]] == ["F-128-s0", "BBB-128-s0", "FBB-128-s0"]
    assert len(jobs) == 3 * 2 * 2 and jobs[-1].name == "FBB-256-s1"
    full = S.grid()
    assert len(full) == 14 * 3 and {j.topology for j in full} == set(S.TABLE2_TOPOLOGIES)
    with pytest.raises(NetworkError, match="X"):
        S.grid(["FBX"], [128])


def test_train_options_are_the_fields_of_train_settings_but_the_grid_and_the_aam():
    from talkinghead.system import TrainSettings

    opts = S.resolve_train_options({"epochs": 3})
    assert opts["epochs"] == 3 and opts["patience"] == 8 and opts["recipe"] == "fast"
    assert "shape_weight" not in opts                               # an AAM setting, not a training one
    # a sweep recorded before the recipes existed (optimizer "adam", no recipe) is the fast recipe
    legacy = {"optimizer": "adam", "lr": None, "momentum": 0.9, "batch_size": 8, "epochs": 3, "patience": 8}
    assert S._effective_train(legacy) == S._effective_train(opts)
    assert S._effective_train({**opts, "recipe": "paper"})["optimizer"] == "sgd"
    assert set(opts) == set(TrainSettings.field_names(aam=False)) - {"topology", "n_hidden", "seed", "input",
                                                                     "audio_features", "audio_norm", "audio_order"}
    s = S.job_settings(S.Job("FB", 6, 2), opts)
    assert (s.topology, s.n_hidden, s.seed, s.epochs) == ("FB", 6, 2, 3) and s.name == "FB-6"
    with pytest.raises(TypeError, match="nodes_per_layer"):
        S.resolve_train_options({"nodes_per_layer": 3})


# ----------------------------------------------------------------------------- a sweep end to end

def test_sweep_writes_jobs_results_tables_and_figure(local_run):
    out, rows = local_run
    assert [r["name"] for r in rows] == ["F-4-s0", "F-6-s0", "FBB-4-s0", "FBB-6-s0"]
    assert json.loads((out / "results.json").read_text()) == rows
    for r in rows:
        d = out / "jobs" / r["name"]
        assert sorted(p.name for p in d.iterdir()) == ["history.json", "metrics.json", "model.npz"]
        model = load_model(d / "model.npz")
        assert model.net.n_params == r["n_params"]
        assert model.meta["sweep"]["job"] == {"topology": r["topology"], "nodes": r["nodes"], "seed": 0}
        assert len(json.loads((d / "history.json").read_text())) == r["epochs"] == 2
        assert all(np.isfinite(r["metrics"][m]) and r["metrics"][m] > 0 for m in ("shape_rmse", "texture_rmse",
                                                                                 "appearance_rmse"))
    # more nodes, more parameters; a BLSTM layer has more than a feed-forward one
    by = {r["name"]: r["n_params"] for r in rows}
    assert by["F-4-s0"] < by["F-6-s0"] and by["F-4-s0"] < by["FBB-4-s0"]
    md, oracles = (out / "table1.md").read_text().split("\n| oracle (test split)")
    assert md.count("\n| ") == 2 and "| FBB |" in md and md.count("**") == 2 * 4
    # the synthetic corpus stores its oracles: their rows go under the table, set apart
    stored = json.loads((out / "oracles.json").read_text())
    assert list(stored) == ["oracle", "oracle ±1 phone"] and stored["oracle"]["oracle"] is True
    assert f"| *oracle* | {stored['oracle']['shape_rmse']:.3f} |" in oracles and "longer context" in oracles
    assert all(r["valid_metrics"] is None for r in rows)  # this corpus's split has no validation utterance
    csv_rows = (out / "table1.csv").read_text().splitlines()
    assert csv_rows[0].startswith("topology,shape_rmse@4,shape_rmse@4_sd,shape_rmse@4_n")
    assert [line.split(",")[0] for line in csv_rows[1:]] == ["F", "FBB"]
    img = cv2.imread(str(out / "sweep.png"))
    assert img is not None and img.shape[0] > 300 and img.std() > 10


def test_dask_gives_the_local_results_bit_for_bit(local_run, tiny_corpus, sweep_dir):
    pytest.importorskip("distributed")
    out, rows = local_run
    import distributed

    with dask_executor(workers=2) as ex:
        assert isinstance(ship(ex, np.arange(3)), distributed.Future)     # scattered once, not sent per job
        dask_rows = _sweep(tiny_corpus, sweep_dir, ex)
    assert json.loads((sweep_dir / "runs.json").read_text())[-1]["workers"] == 2
    assert _without_time(dask_rows) == _without_time(rows)
    for r in rows:
        a = load_model(out / "jobs" / r["name"] / "model.npz").net.flat
        b = load_model(sweep_dir / "jobs" / r["name"] / "model.npz").net.flat
        assert np.array_equal(a, b), r["name"]


def test_in_process_path_gives_the_same_results(local_run, tiny_corpus, sweep_dir, no_matplotlib):
    _, rows = local_run
    mine = _sweep(tiny_corpus, sweep_dir, None, topologies=["FBB"], nodes=[6])
    assert _without_time(mine) == _without_time([r for r in rows if r["name"] == "FBB-6-s0"])


# ----------------------------------------------------------------------------- resuming

def test_rerun_skips_finished_redoes_broken_and_accumulates(local_run, tiny_corpus, sweep_dir, no_matplotlib, caplog):
    out, rows = local_run
    _sweep(tiny_corpus, sweep_dir, None, nodes=[4])
    jobs = sweep_dir / "jobs"
    kept = _stamps(jobs / "F-4-s0")
    (jobs / "FBB-4-s0" / "model.npz").write_bytes(b"PK\x03\x04 truncated")     # broken: redone
    (sweep_dir / ".results.json.x1y2.tmp").write_text("{")                       # left by a kill: removed
    aam_stamp = (sweep_dir / "aam.npz").stat().st_mtime_ns
    again = _sweep(tiny_corpus, sweep_dir, None, nodes=[4])
    assert (sweep_dir / "aam.npz").stat().st_mtime_ns == aam_stamp                 # the AAM is reused
    assert _stamps(jobs / "F-4-s0") == kept                                        # untouched
    assert load_model(jobs / "FBB-4-s0" / "model.npz").net.n_params > 0
    assert "FBB-4-s0 is broken" in caplog.text and not list(sweep_dir.glob(".*.tmp"))
    assert _without_time(again) == _without_time([r for r in rows if r["nodes"] == 4])
    # a smaller grid later still lists every finished job of the directory
    assert [r["name"] for r in _sweep(tiny_corpus, sweep_dir, None, topologies=["F"], nodes=[4])] == \
        ["F-4-s0", "FBB-4-s0"]


def test_rescore_recomputes_metrics_from_the_models(local_run, tiny_corpus, sweep_dir, no_matplotlib):
    out, rows = local_run
    _sweep(tiny_corpus, sweep_dir, None, topologies=["F"], nodes=[4])
    path = sweep_dir / "jobs" / "F-4-s0" / "metrics.json"
    rec = json.loads(path.read_text())
    rec["metrics"]["shape_rmse"] = 123.0                      # as if the metric had been defined otherwise
    path.write_text(json.dumps(rec))
    model = (sweep_dir / "jobs" / "F-4-s0" / "model.npz").read_bytes()
    again = S.sweep(tiny_corpus, sweep_dir, topologies=["F"], nodes=[4], train_options=OPTIONS,
                    aam_params=AAM_PARAMS, aam_sample=AAM_SAMPLE, rescore=True, progress=False)
    assert again[0]["metrics"] == next(r for r in rows if r["name"] == "F-4-s0")["metrics"]
    assert (sweep_dir / "jobs" / "F-4-s0" / "model.npz").read_bytes() == model


def test_paper_recipe_reaches_the_jobs(tiny_corpus, sweep_dir, no_matplotlib):
    rows = _sweep(tiny_corpus, sweep_dir, None, options={**OPTIONS, "recipe": "paper"}, topologies=["F"], nodes=[4])
    model = load_model(sweep_dir / "jobs" / "F-4-s0" / "model.npz")
    assert model.meta["training"]["trainer"]["optimizer"]["kind"] == "MomentumSGD"
    assert not model.meta["training"]["trainer"]["normalise_targets"]          # raw appearance vectors
    assert np.isfinite(rows[0]["metrics"]["appearance_rmse"])


def test_changed_settings_are_refused_naming_them(local_run, tiny_corpus, capsys):
    out, _ = local_run
    with pytest.raises(TrainingError, match=r"train\.epochs: 2 -> 3"):
        _sweep(tiny_corpus, out, None, options={**OPTIONS, "epochs": 3})
    with pytest.raises(TrainingError, match=r"train\.recipe: 'fast' -> 'paper'"):
        _sweep(tiny_corpus, out, None, options={**OPTIONS, "recipe": "paper"})
    with pytest.raises(TrainingError, match=r"aam\.params\.n_texture: 10 -> 12"):
        S.sweep(tiny_corpus, out, **GRID, train_options=OPTIONS, aam_params={**AAM_PARAMS, "n_texture": 12},
                aam_sample=AAM_SAMPLE, progress=False)
    args = ["sweep", str(tiny_corpus), "-o", str(out), "--topologies", "F", "--nodes", "4", "--epochs", "2",
            "--patience", "2", "--batch-size", "3", "--aam-sample", str(AAM_SAMPLE), "--n-shape", "0.99",
            "--n-texture", "10", "--n-appearance", "0.98", "--no-progress"]
    assert main(args) == 2
    assert "train.batch_size: 2 -> 3" in capsys.readouterr().err


def test_killed_sweep_resumes(tiny_corpus, sweep_dir, local_run):
    """SIGKILL the whole process group (client and pool worker) while the second job trains;
    the rerun keeps the first job's files as they were and finishes the grid."""
    out, _ = local_run
    opts = ["--epochs", "60", "--patience", "60", "--batch-size", "2"]
    args = [sys.executable, "-m", "talkinghead", "sweep", str(tiny_corpus), "-o", str(sweep_dir), "--topologies",
            "F,FBB", "--nodes", "6", "--aam-sample", str(AAM_SAMPLE), "--n-shape", "0.99", "--n-texture", "10",
            "--n-appearance", "0.98", "--no-progress", *opts]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(args, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    first = sweep_dir / "jobs" / "F-6-s0" / "metrics.json"
    second = sweep_dir / "jobs" / "FBB-6-s0" / "metrics.json"
    deadline = time.monotonic() + 120
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert first.exists(), proc.stderr.read().decode()
    assert not second.exists(), "the second job finished before the kill: make it slower"
    kept = _stamps(first.parent)
    rerun = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert _stamps(first.parent) == kept and second.exists()
    rows = json.loads((sweep_dir / "results.json").read_text())
    assert [r["name"] for r in rows] == ["F-6-s0", "FBB-6-s0"] and all(r["epochs"] == 60 for r in rows)
    assert not list(sweep_dir.rglob("*.tmp"))


# ----------------------------------------------------------------------------- executors

def _blas_threads(_):
    from talkinghead.threads import get_blas_threads

    return get_blas_threads()


def test_local_workers_use_one_blas_thread():
    with local_executor(2) as ex:
        assert set(ex.map(_blas_threads, range(4))) <= {1, None}


_CLIENT = """
import os, sys, time
from talkinghead.experiments.executors import local_executor
with local_executor(1) as ex:
    print(ex.submit(os.getpid).result(), flush=True)   # the worker's pid
    fut = ex.submit(time.sleep, 120)                  # a job that runs long
    time.sleep(0.5)
    if sys.argv[1] == "interrupt":
        raise KeyboardInterrupt
    time.sleep(120)
"""


def _gone(pid, timeout):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            with open(f"/proc/{pid}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] == "Z":
                    return True
        except OSError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc (Linux)")
@pytest.mark.parametrize("how", ["sigkill", "interrupt"])
def test_local_workers_die_with_a_killed_or_interrupted_sweep(how):
    """A SIGKILLed sweep leaves no job training on (parent-death signal), and Ctrl-C does not
    wait for the running job (the workers are killed; the rerun redoes the job)."""
    proc = subprocess.Popen([sys.executable, "-c", _CLIENT, how], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    worker = int(proc.stdout.readline())
    if how == "sigkill":
        time.sleep(1.0)
        proc.kill()
    proc.wait(timeout=60)
    assert _gone(worker, 5.0), f"the sweep's worker outlived its {how}ed client"
    if how == "interrupt":
        assert "KeyboardInterrupt" in proc.stderr.read()  # and proc.wait did not time out


def test_dask_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(MissingDependencyError, match=r"talkinghead\[distributed\]"):
        with dask_executor(1):
            pass


# ----------------------------------------------------------------------------- Table 1 by hand

def _row(t, n, seed, shape, corr):
    return {"topology": t, "nodes": n, "seed": seed, "n_params": n * 10, "name": f"{t}-{n}-s{seed}",
            "metrics": {"shape_rmse": shape, "texture_rmse": 2 * shape, "appearance_rmse": 3 * shape,
                        "correlation": corr}}


ROWS = [_row("FBB", 128, 0, 1.0, 0.6), _row("FBB", 128, 1, 2.0, 0.4), _row("FBB", 128, 2, 3.0, 0.5),
        _row("F", 128, 0, 1.5, 0.7), _row("F", 256, 0, 0.5, None), _row("BB", 256, 0, 4.0, 0.1)]


def test_table1_mean_sd_over_seeds_and_best():
    s = table1.summarise(ROWS)
    assert s.topologies == ["F", "BB", "FBB"] and s.nodes == [128, 256]
    mean, sd, n = s.cells[("FBB", 128)]["shape_rmse"]
    assert (mean, n) == (2.0, 3) and sd == pytest.approx(1.0)              # sd of 1, 2, 3 (ddof=1)
    assert s.cells[("F", 128)]["shape_rmse"] == (1.5, None, 1)
    assert "correlation" not in s.cells[("F", 256)]                         # undefined: left out
    assert s.best == {"shape_rmse": ("F", 256), "texture_rmse": ("F", 256), "appearance_rmse": ("F", 256),
                      "correlation": ("F", 128)}
    md = table1.to_markdown(s)
    assert "| FBB | 2.000 ± 1.000 (n=3) | 4.000 ± 2.000 (n=3) |" in md
    assert "| BB | — | — | — | — | 4.000 |" in md and "**0.700**" in md and "**0.500**" in md
    lines = table1.to_csv(s).splitlines()
    f_row = dict(zip(lines[0].split(","), lines[1].split(",")))
    assert f_row["topology"] == "F" and float(f_row["shape_rmse@256"]) == 0.5 and f_row["correlation@256"] == ""
    assert f_row["best"] == "shape_rmse@256;texture_rmse@256;appearance_rmse@256;correlation@128"


def test_figure_without_matplotlib_is_drawn_with_opencv(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    table1.plot(table1.summarise(ROWS), tmp_path / "sweep.png")
    img = cv2.imread(str(tmp_path / "sweep.png"))
    assert img.shape == (680, 1080, 3)
    colours = {tuple(int(c) for c in px) for px in img.reshape(-1, 3)[::7]}
    assert (180, 119, 31) in colours and (14, 127, 255) in colours          # one line per node count


def test_a_job_directory_is_a_run_that_evaluate_and_compare_take(local_run, tiny_corpus, tmp_path, capsys):
    """A sweep cell is usable as it stands: ``load_run`` finds the sweep's shared AAM from the
    model's ``aam_file``, ``evaluate`` reproduces the metrics the job recorded, and ``compare``
    takes two cells (issue 10: a cell of Table 1 goes on to Table 3 without copying files)."""
    from talkinghead.system import evaluate, load_run

    out, rows = local_run
    job = out / "jobs" / "FBB-4-s0"
    assert not (job / "aam.npz").exists()
    model, aam = load_run(job)
    got = evaluate(model, aam, tiny_corpus, "test", baselines=False, name="x")["x"]
    want = json.loads((job / "metrics.json").read_text())["metrics"]
    for key in ("shape_rmse", "texture_rmse", "appearance_rmse", "correlation"):
        assert got[key] == pytest.approx(want[key], rel=1e-9), key
    assert main(["compare", str(out / "jobs" / "F-4-s0"), str(job), "--corpus", str(tiny_corpus), "--no-paper",
                 "-o", str(tmp_path / "t3.json")]) == 0
    doc = json.loads((tmp_path / "t3.json").read_text())
    table = doc["systems"]
    assert doc["order"][:2] == ["F-4", "FBB-4"]
    assert table["FBB-4"]["appearance_rmse"] == pytest.approx(want["appearance_rmse"], rel=1e-9)


@pytest.mark.parametrize("edit, says", [
    (lambda r: dict(r, metrics="0.5"), "is not {metric: number}"),                    # a string: a traceback before
    (lambda r: dict(r, metrics={**r["metrics"], "shape_rmse": "low"}), "is not {metric: number}"),
    (lambda r: dict(r, job={**r["job"], "topology": "BBB"}), "describes job 'F-4-s0' (BBB-4-s0)"),
    (lambda r: dict(r, name="FBB-4-s0"), "describes job 'FBB-4-s0'"),
    (lambda r: [r], "holds a list, not a record"),
    (lambda r: {k: v for k, v in r.items() if k != "epochs"}, "lacks epochs"),
])
def test_a_job_record_that_does_not_fit_its_directory_is_redone_not_counted(local_run, tmp_path, caplog, edit, says):
    import json

    out, rows = local_run
    job = tmp_path / "F-4-s0"
    shutil.copytree(out / "jobs" / "F-4-s0", job)
    rec = json.loads((job / "metrics.json").read_text())
    assert S._read_finished(job, rec["settings_digest"]) == rec      # as written: trusted
    (job / "metrics.json").write_text(json.dumps(edit(rec)))
    with caplog.at_level("WARNING"):
        assert S._read_finished(job, rec["settings_digest"]) is None
    assert says in caplog.text and "it will be run again" in caplog.text


# ----------------------------------------------------------------------------- choice on validation

def test_the_choice_of_configuration_reads_no_test_data(tiny_corpus, sweep_dir):
    """Learning rate and topology chosen on the validation split: the same choice with another
    test split, although the test metrics change."""
    from dataclasses import replace

    from talkinghead.experiments.results import candidates, choose

    data = S.prepare(tiny_corpus, sweep_dir, AAM_PARAMS, AAM_SAMPLE)
    data = replace(data, valid_L=data.train_L[-1:], valid_V=data.train_V[-1:])  # the tiny split has none
    other = replace(data, test_L=data.train_L[:2], test_V=data.train_V[:2])  # a different "test split"

    def sources(d):
        out = []
        for lr in (3e-3, 3e-2):
            opts = S.resolve_train_options({**OPTIONS, "lr": lr})
            rows = []
            for job in (S.Job("F", 4), S.Job("FF", 4)):
                r = S.run_job(d, job, opts)
                rows.append({**r["job"], "name": job.name, **{k: r[k] for k in ("metrics", "valid_metrics")}})
            out.append({"kind": "sweep", "name": f"lr{lr:g}", "settings": {"train": opts}, "rows": rows})
        return out

    a, b = candidates(sources(data)), candidates(sources(other))
    ca, cb = choose(a), choose(b)
    assert (ca["sweep"], ca["topology"], ca["nodes"]) == (cb["sweep"], cb["topology"], cb["nodes"])
    assert ca["valid_mean"] == cb["valid_mean"] == min(float(np.mean(c["valid"])) for c in a)
    assert ca["test"]["appearance_rmse"] != cb["test"]["appearance_rmse"]  # the test split did change
    # and the choice follows the validation metric: make another candidate best there, it is chosen
    a[-1]["valid"] = [ca["valid_mean"] - 1.0]
    assert choose(a)["topology"] == a[-1]["topology"] and choose(a)["sweep"] == a[-1]["sweep"]
