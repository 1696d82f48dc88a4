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


# ----------------------------------------------------------------------------- errors name the final path (issue 13.11)

import errno as _errno  # noqa: E402


@pytest.mark.parametrize("fails", ["fsync", "replace"])
def test_a_failed_write_names_the_final_path_not_the_temporary_file(tmp_path, monkeypatch, fails):
    import os

    from talkinghead.fileio import save_npy

    target = tmp_path / "out.npy"

    def full(*args, **kw):
        raise OSError(_errno.ENOSPC, "No space left on device", *(args[:1] if fails == "replace" else ()))

    monkeypatch.setattr(os, fails, full)
    with pytest.raises(OSError) as e:
        save_npy(target, np.zeros(3))
    assert e.value.filename == str(target) and e.value.errno == _errno.ENOSPC and ".tmp" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_a_writer_that_quotes_its_temporary_name_is_rewritten(tmp_path):
    from talkinghead.errors import VideoError
    from talkinghead.fileio import atomic_path

    target = tmp_path / "v.mp4"
    with pytest.raises(VideoError) as e:
        with atomic_path(target) as tmp:
            raise VideoError(f"{tmp}: Conversion failed! (ffmpeg)")
    assert str(e.value) == f"{target}: Conversion failed! (ffmpeg)"
    with pytest.raises(OSError) as e:  # imageio-ffmpeg's IOError has no errno and a multi-line text
        with atomic_path(target) as tmp:
            raise OSError(f"[Errno 32] Broken pipe\n\nFFMPEG COMMAND:\nffmpeg ... {tmp}\n")
    assert e.value.filename == str(target) and "\n" not in e.value.strerror and str(tmp) not in e.value.strerror
    assert list(tmp_path.iterdir()) == []


def test_cli_write_failure_is_one_line_naming_the_output(tmp_path, monkeypatch, capsys):
    import os

    from talkinghead.cli import main

    lab = tmp_path / "a.lab"
    lab.write_text("0 1000000 sil\n1000000 3000000 aa\n")

    def full(fd):
        raise OSError(_errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    assert main(["labels", str(lab), "--npy", str(tmp_path / "L.npy")]) == 2
    err = capsys.readouterr().err
    assert err == f"talkinghead: error: {tmp_path / 'L.npy'}: No space left on device\n"


@pytest.mark.parametrize("values", [np.ones((3, 2), np.complex128), np.array([["a", "b"]] * 3),
                                    np.array(["2026-01-01"] * 3, "datetime64[D]")])
def test_arrays_of_anything_but_real_numbers_are_refused_naming_the_array(tmp_path, capsys, values):
    from talkinghead.cli import main

    f = tmp_path / "aam.npz"
    save_npz(f, {"mean_shape": np.zeros((68, 2)), "appearance_components": values},
             {"format": "talkinghead.aam", "version": 1})
    import re

    with pytest.raises(ModelFileError, match=re.escape(f"array 'appearance_components' holds {values.dtype} values")):
        load_npz(f, "talkinghead.aam", 1)
    assert main(["aam", "show", str(f), "-o", str(tmp_path / "m.png")]) == 2   # was: a picture, silently
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and str(f) in err and "real numbers only" in err
