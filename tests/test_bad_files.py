"""Property: every reader of a file a user may hand-edit answers a mutated file with one line.

Hypothesis mutates the JSON metadata (``__meta__``) of a real AAM and a real network model, a
run's ``train/history.json``, an evaluation ``metrics.json``, a sweep job's ``metrics.json`` and
an A/B response sheet; each reader must then either accept the file or raise one of the
project's errors (:class:`~talkinghead.errors.TalkingHeadError`), which the CLI prints as one
line with exit status 2 (checked through :func:`talkinghead.cli.main` for the CLI readers).
The example counts are small: the point is the variety of shapes (lists, numbers, strings,
nulls where objects are expected), not their number.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from talkinghead.cli import main
from talkinghead.errors import TalkingHeadError
from talkinghead.fileio import META_KEY

GRID = Path(__file__).parent / "data" / "faces" / "grid"

#: Any JSON value, a few levels deep.
JSON = st.recursive(st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False)
                    | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
                    max_leaves=10)

FAST = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _mutations(meta: dict):
    """The whole metadata replaced by any JSON value, or one of its entries replaced (or dropped)."""
    keys = sorted(meta)
    one = st.tuples(st.sampled_from(keys), JSON | st.just("<drop>")).map(
        lambda kv: {k: v for k, v in {**meta, kv[0]: kv[1]}.items() if v != "<drop>"})
    return JSON | one


def _rewrite_meta(src: Path, dst: Path, meta) -> Path:
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != META_KEY}
    arrays[META_KEY] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays)
    return dst


def _meta(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return json.loads(z[META_KEY].tobytes())


@pytest.fixture(scope="module")
def aam_file(tmp_path_factory):
    from talkinghead.aam.landmarks import read_landmark_sequence
    from talkinghead.aam.model import AAM
    from talkinghead.video import read_frames

    path = tmp_path_factory.mktemp("bad") / "aam.npz"
    frames = read_frames(GRID / "bbaf2n.mpg", max_frames=20)
    AAM(n_shape=3, n_texture=3, n_appearance=3).fit(frames, read_landmark_sequence(GRID / "bbaf2n")[:20]).save(path)
    return path


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    from talkinghead.nn import Network
    from talkinghead.nn.modelio import save_model

    path = tmp_path_factory.mktemp("bad") / "model.npz"
    return save_model(path, Network("FB", 5, 3, 2, seed=0), meta={"pipeline": {"name": "FB-3"}})


def _one_line_or_ok(capsys, argv):
    status = main(argv)
    err = capsys.readouterr().err.strip()
    assert status in (0, 2), err
    if status == 2:
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err


@pytest.mark.parametrize("meta", [[1, 2], 3, "x", None])
def test_aam_whose_meta_is_not_an_object_is_one_line(aam_file, tmp_path, capsys, meta):
    bad = _rewrite_meta(aam_file, tmp_path / "m.npz", meta)
    assert main(["aam", "show", str(bad), "-o", str(tmp_path / "m.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and "expected a JSON object" in err and str(bad) in err


def test_aam_show_with_mismatched_array_shapes_is_one_line(aam_file, tmp_path, capsys):
    with np.load(aam_file, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["appearance_variances"] = arrays["appearance_variances"][:-1]
    with open(tmp_path / "m.npz", "wb") as fh:
        np.savez(fh, **arrays)
    assert main(["aam", "show", str(tmp_path / "m.npz"), "-o", str(tmp_path / "m.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and "appearance_variances has shape (2,), expected (3,)" in err


@FAST
@given(data=st.data())
def test_mutated_aam_meta_is_read_or_refused_in_one_line(aam_file, tmp_path, capsys, data):
    meta = data.draw(_mutations(_meta(aam_file)))
    bad = _rewrite_meta(aam_file, tmp_path / "m.npz", meta)
    _one_line_or_ok(capsys, ["aam", "show", str(bad), "-o", str(tmp_path / "m.png"), "--modes", "1"])


@FAST
@given(data=st.data())
def test_mutated_model_meta_is_read_or_refused(model_file, tmp_path, data):
    from talkinghead.nn.modelio import load_model

    meta = data.draw(_mutations(_meta(model_file)))
    bad = _rewrite_meta(model_file, tmp_path / "m.npz", meta)
    try:
        load_model(bad)
    except TalkingHeadError as exc:
        assert str(bad) in str(exc) and "\n" not in str(exc)


@FAST
@given(history=JSON, metrics=JSON)
def test_mutated_history_and_metrics_are_read_or_refused(tmp_path, history, metrics):
    from talkinghead.report.build import _history, read_metrics

    (tmp_path / "train").mkdir(exist_ok=True)
    (tmp_path / "train" / "history.json").write_text(json.dumps(history))
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    for read, arg in ((_history, tmp_path), (read_metrics, tmp_path / "metrics.json")):
        try:
            read(arg)
        except TalkingHeadError as exc:
            assert "\n" not in str(exc)


@FAST
@given(record=JSON | st.fixed_dictionaries({"job": JSON, "name": JSON, "metrics": JSON, "n_params": JSON,
                                            "epochs": JSON, "best_epoch": JSON, "stopped_early": JSON,
                                            "seconds": JSON, "settings_digest": st.just("d")}))
def test_mutated_sweep_job_records_are_redone_not_counted(tmp_path, record):
    from talkinghead.experiments.sweep import _record_problem

    problem = _record_problem(record, "F-4-s0")
    assert problem is None or isinstance(problem, str)


@FAST
@given(rows=st.lists(st.lists(st.text(max_size=6) | st.sampled_from(["1", "2", "left", "right", "k1"]),
                              min_size=0, max_size=5), max_size=5),
       header=st.sampled_from(["listener,trial,choice", "listener,trial,choice,kit", "x", ""]),
       encoding=st.sampled_from(["utf-8", "utf-8-sig", "utf-16", "utf-16-le", "cp1252", "latin-1"]))
def test_mutated_response_sheets_are_scored_or_refused_in_one_line(tmp_path, capsys, rows, header, encoding):
    kit = tmp_path / "kit"
    kit.mkdir(exist_ok=True)
    (kit / "key.json").write_text(json.dumps({"systems": {"A": "a", "B": "b"}, "kit": "k1",
                                              "trials": [{"trial": 1, "utterance": "u", "left": "A"},
                                                         {"trial": 2, "utterance": "v", "left": "B"}]}))
    text = "\r\n".join([header] + [",".join(r) for r in rows]) + "\r\n"
    (tmp_path / "r.csv").write_bytes(text.encode(encoding, errors="replace"))
    _one_line_or_ok(capsys, ["abtest", "score", str(kit), str(tmp_path / "r.csv")])
