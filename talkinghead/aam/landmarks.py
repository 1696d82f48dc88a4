"""Landmark files, named landmark schemes and landmark validation.

Conventions (see ``docs/aam.md``): points are float ``(N, 2)`` arrays in
``(x, y)`` pixel order, 0-based, where pixel ``(col, row)`` has its centre at
``(x, y) = (col, row)`` — the convention of ``cv2.remap`` and ``cv2.warpAffine``.

Formats
-------
``.pts``  (iBUG / menpo): a ``version: 1`` header, ``n_points: N``, ``{``, one
          ``x y`` line per point, ``}``.  Coordinates on disk are **1-based**;
          the reader subtracts 1 and the writer adds 1.
``.ljson`` (menpo LJSON v3): JSON with ``groups -> NAME -> landmarks -> points``
          holding **(y, x)** pairs, 0-based; the reader swaps them to (x, y).
sequence  one utterance's landmarks as a ``(T, N, 2)`` float array: either a
          ``.npy`` file or a directory of per-frame ``.pts`` files sorted by name.
"""

from __future__ import annotations

import io
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from talkinghead.errors import LandmarkError
from talkinghead.fileio import atomic_write, frame_order, save_npy

__all__ = [
    "LandmarkScheme",
    "IBUG68",
    "SCHEMES",
    "read_pts",
    "write_pts",
    "read_ljson",
    "write_ljson",
    "read_landmarks",
    "read_landmark_sequence",
    "write_landmark_sequence",
    "validate_landmarks",
]


# --------------------------------------------------------------------------- schemes


@dataclass(frozen=True)
class LandmarkScheme:
    """A named landmark layout: the number of points and named index sets.

    ``groups`` maps a name (``"jaw"``, ``"mouth"``, ``"lower_face"``, ``"stable"``...)
    to a sorted tuple of 0-based point indices.  Models store the scheme with
    :meth:`to_dict` so that the maths never hard-codes an index.
    """

    name: str
    n_points: int
    groups: Mapping[str, tuple] = field(default_factory=dict)

    def __post_init__(self):
        for g, idx in self.groups.items():
            idx = tuple(int(i) for i in idx)
            if any(i < 0 or i >= self.n_points for i in idx):
                raise LandmarkError(f"scheme {self.name!r}: group {g!r} has an index outside 0..{self.n_points - 1}")

    def indices(self, group: str) -> np.ndarray:
        """The 0-based indices ``(n,)`` int of ``group`` (raises ``LandmarkError`` for an unknown name)."""
        try:
            return np.asarray(self.groups[group], dtype=np.int64)
        except KeyError:
            raise LandmarkError(
                f"scheme {self.name!r} has no group {group!r} (known: {', '.join(sorted(self.groups))})"
            ) from None

    def __getattr__(self, item):
        # attribute access to groups: IBUG68.mouth, IBUG68.lower_face ...
        groups = object.__getattribute__(self, "groups")
        if item in groups:
            return np.asarray(groups[item], dtype=np.int64)
        raise AttributeError(item)

    def to_dict(self) -> dict:
        """JSON-serialisable form (stored in model metadata)."""
        return {"name": self.name, "n_points": self.n_points, "groups": {k: list(v) for k, v in self.groups.items()}}

    @classmethod
    def from_dict(cls, d: Mapping) -> "LandmarkScheme":
        """Inverse of :meth:`to_dict`."""
        return cls(str(d["name"]), int(d["n_points"]), {k: tuple(v) for k, v in d["groups"].items()})


def _r(a, b):
    return tuple(range(a, b))


#: The iBUG 300-W 68-point markup (0-based).  ``stable`` are the points used for
#: 2D pose (similarity) normalisation: nose bridge 27-30, nose tip 33 and the four
#: eye corners 36, 39, 42, 45 — points that move with the head but hardly with
#: speech.  ``lower_face`` (jaw + lower nose + mouth, 42 points) is what the
#: lower-face AAM models; ``inner`` is the common 51-point set without the jaw.
IBUG68 = LandmarkScheme(
    "ibug68",
    68,
    {
        "jaw": _r(0, 17),
        "right_brow": _r(17, 22),
        "left_brow": _r(22, 27),
        "nose_bridge": _r(27, 31),
        "nose_lower": _r(31, 36),
        "nose": _r(27, 36),
        "right_eye": _r(36, 42),
        "left_eye": _r(42, 48),
        "outer_mouth": _r(48, 60),
        "inner_mouth": _r(60, 68),
        "mouth": _r(48, 68),
        "inner": _r(17, 68),
        "lower_face": _r(0, 17) + _r(31, 36) + _r(48, 68),
        "stable": (27, 28, 29, 30, 33, 36, 39, 42, 45),
    },
)

#: Known schemes by name.
SCHEMES = {IBUG68.name: IBUG68}


# --------------------------------------------------------------------------- validation


def locate_frame_error(exc, clips):
    """``exc`` (a :class:`LandmarkError` or :class:`~talkinghead.errors.AAMError` saying
    ``frame T: ...`` of frames concatenated from several clips) told where the frame is: the clip
    and its own frame number, and the clip's file.  ``clips``: ``[(name, n_frames, path), ...]`` in
    the order they were concatenated.  Returns a new error of the same type, or ``exc`` when the
    message names no frame."""
    m = re.match(r"frame (\d+): (.*)", getattr(exc, "reason", None) or str(exc), re.S)
    if m is None:
        return exc
    t, rest = int(m[1]), m[2]
    start = 0
    for name, n, path in clips:
        if t < start + n:
            text = f"{name}, frame {t - start}: {rest}"
            return LandmarkError(text, path) if isinstance(exc, LandmarkError) else type(exc)(
                f"{path}: {text}" if path else text)
        start += n
    return exc


def validate_landmarks(points, n_points: int | None = None, image_size=None, where: str | None = None,
                       path=None, margin: float = 0.0) -> np.ndarray:
    """Check one shape and return it as float64 ``(N, 2)``.

    Raises :class:`LandmarkError` (naming ``path`` / ``where``) for a wrong array
    shape, a wrong point count, NaN/Inf, points outside an image of
    ``image_size = (H, W)`` (allowing ``margin`` pixels), or a degenerate shape
    (all points on one line or coincident).
    """
    label = f"{where}: " if where else ""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise LandmarkError(f"{label}landmarks must have shape (N, 2), got {pts.shape}", path)
    if n_points is not None and pts.shape[0] != n_points:
        raise LandmarkError(f"{label}expected {n_points} landmarks, got {pts.shape[0]}", path)
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        raise LandmarkError(f"{label}landmark {int(np.flatnonzero(bad)[0])} is not finite: {pts[bad][0].tolist()}", path)
    if image_size is not None:
        h, w = int(image_size[0]), int(image_size[1])
        out = (pts[:, 0] < -margin) | (pts[:, 1] < -margin) | (pts[:, 0] > w - 1 + margin) | (pts[:, 1] > h - 1 + margin)
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise LandmarkError(
                f"{label}landmark {i} at (x, y) = ({pts[i, 0]:.1f}, {pts[i, 1]:.1f}) lies outside the {w}x{h} image", path
            )
    if pts.shape[0] >= 3:
        c = pts - pts.mean(axis=0)
        sv = np.linalg.svd(c, compute_uv=False)
        if sv[0] < 1e-6 or sv[1] < 1e-6 * max(sv[0], 1.0):
            raise LandmarkError(f"{label}degenerate shape: the points are coincident or collinear", path)
    return pts


# --------------------------------------------------------------------------- .pts


_NUM = re.compile(r"^\s*([-+0-9.eE]+)\s+([-+0-9.eE]+)\s*$")


def read_pts(path) -> np.ndarray:
    """Read an iBUG ``.pts`` file -> float64 ``(N, 2)`` (x, y), **0-based** (1 subtracted)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise LandmarkError(f"cannot read ({exc})", path) from exc
    n_declared = None
    pts = []
    in_body = False
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line:
            continue
        if not in_body:
            if line.lower().startswith("n_points"):
                try:
                    n_declared = int(line.split(":", 1)[1])
                except (IndexError, ValueError):
                    raise LandmarkError(f"bad n_points line {raw!r}", path, lineno) from None
            elif line == "{":
                in_body = True
            elif not line.lower().startswith("version"):
                raise LandmarkError(f"unexpected header line {raw!r}", path, lineno)
            continue
        if line == "}":
            in_body = False
            break
        m = _NUM.match(line)
        if not m:
            raise LandmarkError(f"expected 'x y', got {raw!r}", path, lineno)
        pts.append((float(m.group(1)), float(m.group(2))))
    if in_body:
        raise LandmarkError("missing closing '}' (truncated file?)", path)
    if not pts:
        raise LandmarkError("no '{ ... }' block of points", path)
    arr = np.asarray(pts, dtype=np.float64).reshape(-1, 2) - 1.0
    if n_declared is not None and n_declared != len(arr):
        raise LandmarkError(f"header says n_points: {n_declared} but the file holds {len(arr)} points", path)
    if not np.isfinite(arr).all():
        raise LandmarkError("non-finite coordinate", path)
    return arr


def write_pts(path, points) -> None:
    """Write ``(N, 2)`` 0-based (x, y) points as a 1-based ``.pts`` file (atomically)."""
    pts = validate_landmarks(points, where="write_pts")
    buf = io.StringIO()
    buf.write(f"version: 1\nn_points: {len(pts)}\n{{\n")
    for x, y in pts + 1.0:
        buf.write(f"{x:.6f} {y:.6f}\n")
    buf.write("}\n")
    with atomic_write(path, "w") as fh:
        fh.write(buf.getvalue())


# --------------------------------------------------------------------------- .ljson


def read_ljson(path, group: str | None = None) -> np.ndarray:
    """Read a menpo LJSON v3 file -> ``(N, 2)`` (x, y), 0-based (the file stores (y, x)).

    ``group`` picks a landmark group (default: the first one with 68 points, else the first).
    Also accepts LJSON v1/v2 (top-level ``landmarks.points``).
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LandmarkError(f"not a readable JSON file ({exc})", path) from exc
    try:
        if "groups" in doc:
            groups = doc["groups"]
            if group is None:
                names = [g for g in groups if len(groups[g]["landmarks"]["points"]) == 68] or list(groups)
                group = names[0]
            if group not in groups:
                raise LandmarkError(f"no landmark group {group!r} (groups: {', '.join(groups)})", path)
            pts = groups[group]["landmarks"]["points"]
        else:
            pts = doc["landmarks"]["points"]
    except (KeyError, TypeError, IndexError) as exc:
        raise LandmarkError(f"not an LJSON landmark file (missing {exc})", path) from exc
    try:
        arr = np.asarray([[float("nan") if v is None else float(v) for v in p] for p in pts], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LandmarkError(f"bad point list ({exc})", path) from exc
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise LandmarkError(f"points must be 2D (y, x) pairs, got shape {arr.shape}", path)
    return validate_landmarks(arr[:, ::-1].copy(), path=path)


def write_ljson(path, points, group: str = "LJSON") -> None:
    """Write ``(N, 2)`` (x, y) points as LJSON v3 ((y, x) on disk, 0-based), atomically."""
    pts = validate_landmarks(points, where="write_ljson")
    doc = {"version": 3, "groups": {group: {"landmarks": {"points": pts[:, ::-1].tolist(), "connectivity": []},
                                            "labels": []}}}
    with atomic_write(path, "w") as fh:
        json.dump(doc, fh, indent=1)


def read_landmarks(path) -> np.ndarray:
    """Read one shape from ``.pts`` or ``.ljson`` by suffix -> ``(N, 2)``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".pts":
        return read_pts(path)
    if suffix in (".ljson", ".json"):
        return read_ljson(path)
    raise LandmarkError("unknown landmark file type (expected .pts or .ljson)", path)


# --------------------------------------------------------------------------- sequences


def read_landmark_sequence(path, n_points: int | None = None) -> np.ndarray:
    """Read an utterance's landmarks -> float64 ``(T, N, 2)``.

    ``path`` is a ``.npy`` file holding ``(T, N, 2)`` or a directory of per-frame
    ``.pts`` / ``.ljson`` files in frame order: by the number in their names, so ``frame_2.pts``
    comes before ``frame_10.pts`` with or without zero padding (:func:`talkinghead.fileio.frame_order`).  Every frame is
    validated (finite, same count, not degenerate); errors name the file.
    """
    path = Path(path)
    if path.is_dir():
        files = frame_order(p for p in path.iterdir() if p.suffix.lower() in (".pts", ".ljson"))  # 2 before 10
        if not files:
            raise LandmarkError("directory holds no .pts or .ljson files", path)
        shapes = [read_landmarks(f) for f in files]
        n = n_points if n_points is not None else len(shapes[0])
        for f, s in zip(files, shapes):
            validate_landmarks(s, n_points=n, path=f)
        return np.stack(shapes)
    if not path.exists():
        raise LandmarkError("no such landmark file or directory", path)
    if path.suffix.lower() != ".npy":
        raise LandmarkError("a landmark sequence is a .npy file (T, N, 2) or a directory of .pts files", path)
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise LandmarkError(f"not a readable .npy array ({exc})", path) from exc
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 2:
        raise LandmarkError(f"expected an array of shape (T, N, 2), got {arr.shape}", path)
    for t in range(len(arr)):
        validate_landmarks(arr[t], n_points=n_points, where=f"frame {t}", path=path)
    return arr


def write_landmark_sequence(path, landmarks) -> None:
    """Write ``(T, N, 2)`` landmarks as a ``.npy`` file (float64, atomically)."""
    arr = np.asarray(landmarks, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 2:
        raise LandmarkError(f"expected landmarks of shape (T, N, 2), got {arr.shape}", path)
    save_npy(path, arr)
