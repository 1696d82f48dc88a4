import numpy as np
import pytest

from talkinghead.errors import ModelFileError
from talkinghead.fileio import atomic_write, load_npz, save_npy, save_npz


def test_npz_round_trip(tmp_path):
    p = tmp_path / "m.npz"
    save_npz(p, {"a": np.arange(6.0).reshape(2, 3)}, {"format": "x", "version": 1, "k": [1, 2]})
    arrays, meta = load_npz(p, "x", (1,))
    np.testing.assert_array_equal(arrays["a"], np.arange(6.0).reshape(2, 3))
    assert meta["k"] == [1, 2]


def test_wrong_format_version_and_corrupt(tmp_path):
    p = tmp_path / "m.npz"
    save_npz(p, {"a": np.zeros(2)}, {"format": "x", "version": 3})
    with pytest.raises(ModelFileError, match="version 3"):
        load_npz(p, "x", (1, 2))
    with pytest.raises(ModelFileError, match="expected a 'y' file"):
        load_npz(p, "y", (3,))
    p.write_bytes(p.read_bytes()[:40])
    with pytest.raises(ModelFileError, match=str(p.name)):
        load_npz(p, "x", (3,))


def test_atomic_write_keeps_old_file_on_error(tmp_path):
    p = tmp_path / "f.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(p, "w") as fh:
            fh.write("new and half")
            raise RuntimeError("crash")
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]


def test_written_files_get_the_umask_mode_not_mkstemp_private(tmp_path):
    import os
    from talkinghead.fileio import atomic_path

    old = os.umask(0o022)
    try:
        p = tmp_path / "m.npz"
        save_npz(p, {"a": np.zeros(2)}, {"format": "x", "version": 1})
        assert (p.stat().st_mode & 0o777) == 0o644
        q = tmp_path / "v.bin"
        with atomic_path(q) as tmp:
            tmp.write_bytes(b"abc")
        assert (q.stat().st_mode & 0o777) == 0o644
    finally:
        os.umask(old)


def test_save_npy_round_trip_and_refuses_objects(tmp_path):
    p = tmp_path / "L.npy"
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    save_npy(p, a)
    b = np.load(p, allow_pickle=False)
    assert b.dtype == np.float32
    np.testing.assert_array_equal(b, a)
    with pytest.raises(ValueError, match="object"):
        save_npy(tmp_path / "o.npy", np.array([{}, 1], dtype=object))
    assert not (tmp_path / "o.npy").exists()


def test_load_npz_names_a_file_that_is_not_an_archive(tmp_path):
    p = tmp_path / "notes.npz"
    p.write_text("just text\n")
    with pytest.raises(ModelFileError, match=r"notes\.npz: not an \.npz archive"):
        load_npz(p, "x", (1,))
