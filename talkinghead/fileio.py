"""Small, shared file helpers: atomic writes and ``.npz`` + JSON metadata containers.

Every file talkinghead writes goes through :func:`atomic_write` (write a
temporary file in the same directory, ``fsync``, then ``os.replace``), so a
crash or an interrupt never leaves a half-written file under the final name.

Models, features and checkpoints are ``.npz`` archives read with
``allow_pickle=False``; their metadata is a JSON document stored as a uint8
array under the key ``__meta__`` with a ``format`` name and a ``version``.
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import re
import tempfile
import zipfile
from pathlib import Path
from typing import Iterator, Mapping

import numpy as np

from talkinghead.errors import ModelFileError

META_KEY = "__meta__"


def frame_order(paths) -> list[Path]:
    """Per-frame files in frame order: by the numbers in their names, read as numbers ("natural"
    order), so ``frame_2.pts`` comes before ``frame_10.pts`` whether or not the names are
    zero-padded; ties (``frame_1`` / ``frame_01``) by the name itself."""
    def key(p: Path):
        parts = re.split(r"(\d+)", Path(p).name)
        return [(0, int(t), "") if t.isdigit() else (1, 0, t) for t in parts if t], Path(p).name

    return sorted((Path(p) for p in paths), key=key)


def public_mode(path) -> None:
    """Give a finished temporary file (or directory) the mode a plain ``open`` would have:
    ``0666 & ~umask`` (``0777`` for directories).  ``mkstemp``/``mkdtemp`` make them private
    (0600/0700), which would otherwise survive the rename."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, (0o777 if os.path.isdir(path) else 0o666) & ~umask)


def _file_target(path) -> Path:
    """``Path(path)`` with its parent directories made; an existing directory of that name
    raises :class:`IsADirectoryError` naming it (before any temporary file exists)."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a directory, expected a file name", str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _named_final(exc: BaseException, tmp, path: Path) -> BaseException:
    """``exc`` as the user should see it: naming ``path``, the file being written, not the
    temporary file beside it (a full disk, a failed rename, ffmpeg quoting its output name).
    An :class:`OSError` about the temporary file (or about no file) becomes the same error on
    ``path`` with a one-line reason; other errors get the temporary name replaced in their text."""
    tmp = str(tmp)
    if isinstance(exc, OSError):
        if exc.filename not in (None, tmp) and exc.filename2 is None:
            return exc
        reason = exc.strerror or (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        new = type(exc)(exc.errno, reason.replace(tmp, str(path)), str(path)) if exc.errno is not None \
            else OSError(None, reason.replace(tmp, str(path)), str(path))
        new.__cause__ = exc
        return new
    if isinstance(exc, Exception) and any(isinstance(a, str) and tmp in a for a in exc.args):
        exc.args = tuple(a.replace(tmp, str(path)) if isinstance(a, str) else a for a in exc.args)
    return exc


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb") -> Iterator[io.IOBase]:
    """Open a temporary file beside ``path``; on success rename it to ``path``.

    On any exception (including ``KeyboardInterrupt``) the temporary file is
    removed and ``path`` is left as it was; the error names ``path``, not the temporary file.
    """
    path = _file_target(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise _named_final(exc, exc.filename, path) from None
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        public_mode(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        final = _named_final(exc, tmp, path)
        if final is exc:
            raise
        raise final from exc


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary *path* beside ``path`` for writers that need a filename
    (ffmpeg, cv2); rename it to ``path`` on success, delete it on failure.

    ``suffix`` defaults to the suffix of ``path`` so tools that infer the
    format from the extension still work.
    """
    path = _file_target(path)
    suffix = path.suffix if suffix is None else suffix
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + path.stem + ".", suffix=".tmp" + suffix, dir=path.parent)
    except OSError as exc:
        raise _named_final(exc, exc.filename, path) from None
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        if tmp.exists():
            public_mode(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        final = _named_final(exc, tmp, path)
        if final is exc:
            raise
        raise final from exc


def save_npz(path, arrays: Mapping[str, np.ndarray], meta: Mapping, compress: bool = False) -> None:
    """Write ``arrays`` and the JSON-serialisable ``meta`` (must hold ``format`` and
    ``version``) to ``path`` atomically.  No object arrays: loading needs no pickle."""
    if "format" not in meta or "version" not in meta:
        raise ValueError("metadata must contain 'format' and 'version'")
    if META_KEY in arrays:
        raise ValueError(f"array name {META_KEY!r} is reserved")
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in payload.items():
        if v.dtype == object:
            raise ValueError(f"array {k!r} has dtype object, which would need pickle")
    payload[META_KEY] = np.frombuffer(json.dumps(dict(meta), sort_keys=True).encode("utf-8"), dtype=np.uint8)
    with atomic_write(path, "wb") as fh:
        (np.savez_compressed if compress else np.savez)(fh, **payload)


def save_npy(path, array) -> None:
    """Write one array to a ``.npy`` file atomically (no pickle: object arrays are refused)."""
    arr = np.asarray(array)
    if arr.dtype == object:
        raise ValueError("array has dtype object, which would need pickle")
    with atomic_write(path, "wb") as fh:
        np.save(fh, arr, allow_pickle=False)


def load_npz(path, format: str, versions) -> tuple[dict[str, np.ndarray], dict]:
    """Read a file written by :func:`save_npz`, checking its ``format`` name and
    that its ``version`` is one of ``versions``.  Raises :class:`ModelFileError`
    naming the file for a missing, foreign, corrupt or unknown-version file, or one holding arrays
    of anything but real numbers (complex, strings, dates)."""
    path = Path(path)
    if not path.exists():
        raise ModelFileError("no such file", path)
    if not zipfile.is_zipfile(path):
        raise ModelFileError("not an .npz archive (no zip header)", path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ModelFileError(f"not a readable .npz archive ({exc})", path) from exc
    if META_KEY not in arrays:
        raise ModelFileError("no talkinghead metadata in this .npz (not written by talkinghead?)", path)
    try:
        meta = json.loads(arrays.pop(META_KEY).tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"corrupt metadata ({exc})", path) from exc
    if not isinstance(meta, dict):
        raise ModelFileError(f"corrupt metadata: expected a JSON object, found {type(meta).__name__} "
                             f"{json.dumps(meta)[:60]}", path)
    if meta.get("format") != format:
        raise ModelFileError(f"expected a {format!r} file, found format {meta.get('format')!r}", path)
    versions = tuple(versions) if not isinstance(versions, int) else (versions,)
    if meta.get("version") not in versions:
        raise ModelFileError(
            f"{format} version {meta.get('version')!r} is not supported (this talkinghead reads {list(versions)})",
            path,
        )
    for name, a in arrays.items():   # talkinghead writes real numbers only (float, int, bool)
        if a.dtype.kind not in "fiub":
            raise ModelFileError(f"array {name!r} holds {a.dtype} values; a {format} file holds real numbers only "
                                 "(edited or written by another program?)", path)
    return arrays, meta


def write_json(path, obj) -> None:
    """Write ``obj`` as pretty JSON to ``path`` atomically."""
    with atomic_write(path, "w") as fh:
        json.dump(obj, fh, indent=2, sort_keys=True)
        fh.write("\n")
