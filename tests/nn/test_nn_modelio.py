"""Model files: exact round trip, normaliser, and clear errors for wrong / old / corrupt files."""

import json
import zipfile

import numpy as np
import pytest

from talkinghead.errors import ModelFileError, NetworkError
from talkinghead.fileio import load_npz, save_npz
from talkinghead.nn.modelio import MODEL_FORMAT, MODEL_VERSION, Model, Normaliser, load_model, save_model

Network = pytest.importorskip("talkinghead.nn").Network


def _net(topology="FB", dtype=np.float32, **kw):
    return Network.from_topology(topology, n_in=5, n_hidden=4, n_out=3, seed=7, dtype=dtype, **kw)


def _seqs(rng, n, d, lengths=(6, 9, 4)):
    return [rng.normal(size=(lengths[k % len(lengths)], d)) * 3 + 1 for k in range(n)]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_round_trip_is_exact(tmp_path, dtype):
    rng = np.random.default_rng(0)
    net = _net("BFB", dtype=dtype)
    net.flat[...] = rng.normal(size=net.n_params).astype(dtype)     # not the seeded init
    xs, ys = _seqs(rng, 4, 5), _seqs(rng, 4, 3)
    nz = Normaliser().fit(xs, ys)
    path = save_model(tmp_path / "m.npz", net, nz, meta={"corpus": "test", "k": [1, 2]})
    model = load_model(path)
    assert isinstance(model, Model)
    net2, nz2, meta = model                                           # unpacks
    assert net2.config == net.config
    assert net2.dtype == net.dtype
    assert net2.flat.tobytes() == net.flat.tobytes()
    assert list(net2.params) == list(net.params)
    for a in ("x_mean_", "x_std_", "y_mean_", "y_std_"):
        np.testing.assert_array_equal(getattr(nz2, a), getattr(nz, a))
    assert meta == {"corpus": "test", "k": [1, 2]}
    for a, b in zip(model.predict(xs), Model(net, nz).predict(xs)):
        np.testing.assert_array_equal(a, b)


def test_file_is_plain_npz_with_named_parameters(tmp_path):
    net = _net()
    save_model(tmp_path / "m.npz", net)
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:        # no pickle needed
        keys = set(z.files)
        meta = json.loads(z["__meta__"].tobytes())
        for name, view in net.params.items():
            np.testing.assert_array_equal(z["param/" + name], view)
    assert meta["format"] == MODEL_FORMAT and meta["version"] == MODEL_VERSION
    assert meta["config"] == net.config and meta["dtype"] == "float32"
    assert meta["normaliser"] is None
    assert not any(k.startswith("norm/") for k in keys)


def test_peepholes_round_trip(tmp_path):
    net = _net("B", peepholes=True)
    net.flat[...] = np.random.default_rng(1).normal(size=net.n_params).astype(np.float32)
    net2, _, _ = load_model(save_model(tmp_path / "p.npz", net))
    assert net2.config["peepholes"] is True
    assert net2.flat.tobytes() == net.flat.tobytes()


def test_normaliser_statistics_and_inverse():
    rng = np.random.default_rng(2)
    xs = _seqs(rng, 3, 4)
    for x in xs:
        x[:, 2] = 5.0                                   # a constant column, like an unused phone
    ys = _seqs(rng, 3, 2)
    nz = Normaliser().fit(xs, ys)
    allx = np.concatenate(xs)
    np.testing.assert_allclose(nz.x_mean_, allx.mean(0))
    assert nz.x_std_[2] == 1.0                          # constant: centred only, not divided by ~0
    tx = np.concatenate(nz.transform_x(xs))
    np.testing.assert_allclose(tx.mean(0), 0, atol=1e-12)
    np.testing.assert_allclose(np.delete(tx.std(0), 2), 1, rtol=1e-12)
    back = nz.inverse_y(nz.transform_y(ys))
    for a, b in zip(back, ys):
        np.testing.assert_allclose(a, b, rtol=1e-12)
    off = Normaliser(inputs=False, targets=False).fit(xs, ys)
    assert off.transform_x(xs)[0] is not None and np.array_equal(off.transform_x(xs)[0], xs[0])
    with pytest.raises(NetworkError, match="shape"):
        Normaliser().fit([np.zeros((3, 2)), np.zeros((3, 4))], ys)


def test_truncated_file_names_the_file(tmp_path):
    path = save_model(tmp_path / "m.npz", _net())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError) as exc:
        load_model(path)
    assert str(path) in str(exc.value)


def test_garbage_and_missing_files(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a zip archive at all")
    with pytest.raises(ModelFileError, match="junk.npz"):
        load_model(junk)
    with pytest.raises(ModelFileError, match="no such file"):
        load_model(tmp_path / "absent.npz")
    plain = tmp_path / "plain.npz"
    np.savez(plain, a=np.zeros(3))                      # an npz, but not one of ours
    with pytest.raises(ModelFileError, match="metadata"):
        load_model(plain)


def _rewrite(path, out, meta_change=None, array_change=None):
    arrays, meta = load_npz(path, MODEL_FORMAT, (MODEL_VERSION,))
    meta.update(meta_change or {})
    if array_change:
        array_change(arrays)
    save_npz(out, arrays, meta)
    return out


def test_wrong_format_and_unknown_version(tmp_path):
    path = save_model(tmp_path / "m.npz", _net())
    other = _rewrite(path, tmp_path / "other.npz", {"format": "talkinghead.aam"})
    with pytest.raises(ModelFileError, match="expected a 'talkinghead.nn.model' file"):
        load_model(other)
    future = _rewrite(path, tmp_path / "future.npz", {"version": MODEL_VERSION + 1})
    with pytest.raises(ModelFileError, match="version 2 is not supported"):
        load_model(future)


def test_inconsistent_contents_are_refused(tmp_path):
    net = _net()
    path = save_model(tmp_path / "m.npz", net, Normaliser().fit(_seqs(np.random.default_rng(0), 3, 5),
                                                                _seqs(np.random.default_rng(1), 3, 3)))
    name = next(iter(net.params))

    def drop(a):
        del a["param/" + name]

    def reshape(a):
        a["param/" + name] = a["param/" + name].ravel()[:-1]

    def retype(a):
        a["param/" + name] = a["param/" + name].astype(np.float64)

    def drop_norm(a):
        del a["norm/y_std"]

    for fn, msg in ((drop, "missing"), (reshape, "shape"), (retype, "dtype"), (drop_norm, "norm/y_std")):
        bad = _rewrite(path, tmp_path / f"bad_{fn.__name__}.npz", array_change=fn)
        with pytest.raises(ModelFileError, match=msg) as exc:
            load_model(bad)
        assert bad.name in str(exc.value)
    cfg = dict(net.config, topology="FQ")
    bad = _rewrite(path, tmp_path / "bad_cfg.npz", {"config": cfg})
    with pytest.raises(ModelFileError, match="cannot build"):
        load_model(bad)


def test_unserialisable_meta_is_an_error_and_leaves_no_file(tmp_path):
    with pytest.raises(ModelFileError, match="JSON"):
        save_model(tmp_path / "m.npz", _net(), meta={"x": object()})
    assert not (tmp_path / "m.npz").exists()
    assert not list(tmp_path.iterdir())


def test_zip_member_corruption(tmp_path):
    path = save_model(tmp_path / "m.npz", _net())
    # flip bytes inside the stored data of the first parameter (CRC check must catch it)
    with zipfile.ZipFile(path) as z:
        info = z.infolist()[0]
    data = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + 200
    data[start:start + 8] = b"\xff" * 8
    path.write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match="m.npz"):
        load_model(path)
