"""The on-disk audio/visual corpus: manifest, validation, and the train/valid/test split.

A corpus is a directory with a manifest ``corpus.json`` and, per utterance, a video
(``.mp4`` or a directory of frames), landmarks ``(T, 68, 2)`` as ``.npy``, a phone
alignment (HTK ``.lab``, 100 ns units), an optional ``.wav`` and a transcript.  The
layout written by this package (any relative paths are accepted when reading)::

    corpus.json
    video/<id>.mp4            (or frames/<id>/frame_000000.png ...)
    landmarks/<id>.npy        float32 (T, 68, 2), 0-based (x, y) pixels
    alignments/<id>.lab       HTK label file, times in 100 ns
    audio/<id>.wav            optional
    cache/                    derived features (see talkinghead.corpus.features)

The full specification is ``docs/formats.md``.  The split (80/10/10 by default) is
drawn once from a seed by :func:`make_split` and stored in the manifest;
:meth:`Corpus.open` refuses a manifest whose stored split does not cover exactly
its utterances, so the split never changes silently.
"""

from __future__ import annotations

import json
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np

from talkinghead.errors import CorpusError, TalkingHeadError
from talkinghead.fileio import write_json

log = logging.getLogger(__name__)

MANIFEST_NAME = "corpus.json"
FORMAT_NAME = "talkinghead-corpus"
FORMAT_VERSION = 1
SUPPORTED_VERSIONS = (1,)
SPLITS = ("train", "valid", "test")
DEFAULT_FRACTIONS = (0.8, 0.1, 0.1)
#: An alignment may end up to this many frames before or after the video's last frame
#: (forced aligners and TTS round their end times; the frame count always comes from the video).
DEFAULT_TOLERANCE_FRAMES = 2
N_LANDMARKS = 68
#: An utterance id is one path component: letters, digits, ``_``, ``-`` and ``.``, not starting
#: with a dot, at most 128 characters (it names files such as ``cache/features/<key>/<id>.npz``).
UTTERANCE_ID = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,127}")
#: Manifest entries of an utterance that name a file inside the corpus.
PATH_KEYS = ("video", "landmarks", "alignment", "audio", "tracking")


# ----------------------------------------------------------------------------- split

def make_split(ids: Sequence[str], seed: int, fractions: Sequence[float] = DEFAULT_FRACTIONS) -> dict[str, list[str]]:
    """Deterministic random split of utterance ids into train / valid / test.

    The ids are sorted, permuted by ``np.random.default_rng(seed)``, and cut at
    ``round(f_train * n)`` and ``round((f_train + f_valid) * n)`` (the paper's
    random 80/10/10 split, Section 5.1).  Each part is returned sorted.  The same
    ids and seed always give the same split, whatever order the ids come in.
    """
    fractions = tuple(float(f) for f in fractions)
    if len(fractions) != 3 or min(fractions) < 0 or abs(sum(fractions) - 1.0) > 1e-6:
        raise ValueError(f"split fractions must be three non-negative numbers summing to 1, got {fractions}")
    ordered = sorted(ids)
    if len(set(ordered)) != len(ordered):
        raise ValueError("utterance ids are not unique")
    n = len(ordered)
    perm = np.random.default_rng(seed).permutation(n)
    shuffled = [ordered[i] for i in perm]
    a = int(round(fractions[0] * n))
    b = int(round((fractions[0] + fractions[1]) * n))
    return {
        "train": sorted(shuffled[:a]),
        "valid": sorted(shuffled[a:b]),
        "test": sorted(shuffled[b:]),
    }


# ----------------------------------------------------------------------------- entries

@dataclass(frozen=True)
class Utterance:
    """One utterance of a corpus: paths are absolute, ``n_frames`` is the video's frame count."""

    id: str
    video: Path
    landmarks: Path
    alignment: Path
    audio: Path | None
    transcript: str
    n_frames: int
    extra: Mapping = field(default_factory=dict)

    def load_landmarks(self, mmap: bool = False) -> np.ndarray:
        """The landmarks ``(T, 68, 2)`` float array (0-based pixel (x, y))."""
        return load_landmarks_file(self.landmarks, mmap=mmap)

    def load_alignment(self):
        """The phone alignment, read with :func:`talkinghead.labels.read_alignment`."""
        from talkinghead.labels import read_alignment

        return read_alignment(self.alignment)

    def load_pose3d(self) -> dict | None:
        """The 3D head pose the tracker gave at ingest (``tracking/<id>.npz``, ``--pose 3d``), or None:
        ``scale (T,)``, ``rotation (T, 3, 3)``, ``translation (T, 3)`` (``points ≈ s R canonical + t``),
        ``frontal (T, 68, 2)`` the points seen frontally, ``depth (T, 68)`` their depth in the
        canonical frame (:mod:`talkinghead.aam.pose3d`)."""
        from talkinghead.fileio import load_npz

        rel = self.extra.get("tracking")
        if not rel:
            return None
        arrays, meta = load_npz(self.landmarks.parent.parent / rel, "talkinghead-tracking", (1,))
        if meta.get("pose") != "3d" or "pose_rotation" not in arrays:
            return None
        R, t, sc = arrays["pose_rotation"], arrays["pose_translation"], arrays["pose_scale"]
        local = np.einsum("tji,tnj->tni", R, arrays["points3d"] - t[:, None, :]) / sc[:, None, None]
        return {"scale": sc, "rotation": R, "translation": t, "frontal": arrays["frontal"],
                "depth": local[..., 2]}

    def iter_frames(self) -> Iterator[np.ndarray]:
        """Stream the video frames, RGB uint8 ``(H, W, 3)`` (one in memory at a time)."""
        from talkinghead.video import iter_frames

        return iter_frames(self.video)


def load_landmarks_file(path, mmap: bool = False) -> np.ndarray:
    """Read a landmark array ``(T, 68, 2)`` from ``.npy``; :class:`CorpusError` names the file."""
    path = Path(path)
    if not path.exists():
        raise CorpusError("landmark file is missing", path)
    try:
        arr = np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise CorpusError(f"not a readable .npy file ({exc})", path) from exc
    if arr.ndim != 3 or arr.shape[1:] != (N_LANDMARKS, 2):
        raise CorpusError(f"landmarks must have shape (T, {N_LANDMARKS}, 2), found {arr.shape}", path)
    if not np.issubdtype(arr.dtype, np.floating):
        raise CorpusError(f"landmarks must be floating point, found {arr.dtype}", path)
    return arr


# ----------------------------------------------------------------------------- manifest

def check_utterance_id(utt_id, path=None) -> str:
    """``utt_id`` if it is a safe utterance id (:data:`UTTERANCE_ID`), else a :class:`CorpusError`
    naming it: ids are joined into file names, so ``../x``, ``/abs`` or ``.hidden`` must never pass."""
    if not isinstance(utt_id, str) or not UTTERANCE_ID.fullmatch(utt_id):
        raise CorpusError(f"utterance id {utt_id!r} is not allowed: an id is one file-name component of "
                          "letters, digits, '_', '-' and '.', not starting with a dot (at most 128 characters)",
                          path)
    return utt_id


def check_inside(rel, what: str, path=None) -> None:
    """Refuse a manifest path ``rel`` that is absolute or leaves the corpus directory (``..``):
    a :class:`CorpusError` naming ``what`` (e.g. ``utterance 'a01' video``) and the path."""
    if not isinstance(rel, str) or not rel:
        raise CorpusError(f"{what} must be a relative path inside the corpus, found {rel!r}", path)
    norm = os.path.normpath(rel)
    if os.path.isabs(rel) or Path(rel).drive or norm == ".." or norm.startswith(".." + os.sep):
        raise CorpusError(f"{what} {rel!r} is outside the corpus directory (paths in the manifest are "
                          "relative to it and stay inside it)", path)


#: The highest frame rate a corpus may declare (high-speed cameras reach 1000 fps; more is an edit error).
MAX_FPS = 1000.0

def _require(manifest: Mapping, key: str, types, path: Path):
    if key not in manifest:
        raise CorpusError(f"manifest has no {key!r} entry", path)
    value = manifest[key]
    if not isinstance(value, types):
        raise CorpusError(f"manifest entry {key!r} has the wrong type ({type(value).__name__})", path)
    return value


def read_manifest(root) -> dict:
    """Read and check the structure of ``<root>/corpus.json`` (not the files it names)."""
    root = Path(root)
    path = root / MANIFEST_NAME
    if not root.is_dir():
        raise CorpusError("not a corpus directory (does not exist or is not a directory)", root)
    if not path.exists():
        if (root / ".build" / "options.json").exists():  # staging.BUILD_DIR: a build that was stopped
            raise CorpusError(f"unfinished corpus (no {MANIFEST_NAME} yet): rerun the command that made it to "
                              "resume", root)
        raise CorpusError(f"no {MANIFEST_NAME} here: not a talkinghead corpus", root)
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise CorpusError(f"manifest is not valid JSON ({exc.msg})", path, exc.lineno) from exc
    if not isinstance(manifest, dict):
        raise CorpusError("manifest must be a JSON object", path)
    if manifest.get("format") != FORMAT_NAME:
        raise CorpusError(f"expected format {FORMAT_NAME!r}, found {manifest.get('format')!r}", path)
    if manifest.get("version") not in SUPPORTED_VERSIONS:
        raise CorpusError(
            f"corpus format version {manifest.get('version')!r} is not supported "
            f"(this talkinghead reads {list(SUPPORTED_VERSIONS)})",
            path,
        )
    _require(manifest, "name", str, path)
    fps = _require(manifest, "fps", (int, float), path)
    if isinstance(fps, bool):   # JSON true is an int to Python: 1 fps, then every alignment "too long"
        raise CorpusError(f"manifest entry 'fps' has the wrong type (bool: {json.dumps(fps)})", path)
    if not fps > 0:
        raise CorpusError(f"fps must be positive, found {fps}", path)
    if not fps <= MAX_FPS:      # 1e308: alignments would end at frame inf
        raise CorpusError(f"fps must be at most {MAX_FPS:g} frames per second, found {fps:g}", path)
    size = _require(manifest, "frame_size", list, path)
    if len(size) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size):
        raise CorpusError(f"frame_size must be [width, height] in pixels, found {json.dumps(size)}", path)
    tol = manifest.get("tolerance_frames", DEFAULT_TOLERANCE_FRAMES)
    if not isinstance(tol, int) or isinstance(tol, bool) or tol < 0:
        raise CorpusError(f"tolerance_frames must be a whole number of frames >= 0, found {json.dumps(tol)}", path)
    if _require(manifest, "landmark_scheme", str, path) != "ibug68":
        raise CorpusError(f"landmark_scheme {manifest['landmark_scheme']!r} is not supported (ibug68)", path)
    _require(manifest, "phone_set", str, path)
    utts = _require(manifest, "utterances", list, path)
    seen = set()
    for i, u in enumerate(utts):
        if not isinstance(u, dict):
            raise CorpusError(f"utterance #{i} is not a JSON object", path)
        for key in ("id", "video", "landmarks", "alignment", "n_frames"):
            if key not in u:
                raise CorpusError(f"utterance #{i} ({u.get('id', '?')}) has no {key!r}", path)
        check_utterance_id(u["id"], path)
        for key in PATH_KEYS:
            if key in u and not (key == "audio" and u[key] in (None, "")):
                check_inside(u[key], f"utterance {u['id']!r} {key}", path)
        if u["id"] in seen:
            raise CorpusError(f"utterance id {u['id']!r} appears twice", path)
        seen.add(u["id"])
        if not isinstance(u["n_frames"], int) or u["n_frames"] <= 0:
            raise CorpusError(f"utterance {u['id']!r}: n_frames must be a positive integer", path)
    return manifest


def write_manifest(root, name: str, fps: float, frame_size: tuple[int, int], phone_set: str,
                   utterances: Sequence[Mapping], seed: int = 0,
                   fractions: Sequence[float] = DEFAULT_FRACTIONS,
                   tolerance_frames: int = DEFAULT_TOLERANCE_FRAMES,
                   source: Mapping | None = None) -> dict:
    """Write ``<root>/corpus.json`` atomically, drawing the split with :func:`make_split`.

    ``utterances`` are dicts with ``id``, ``video``, ``landmarks``, ``alignment``,
    ``n_frames`` and optionally ``audio``, ``transcript`` (paths relative to ``root``).
    Utterances are stored sorted by id.  Returns the manifest written.
    """
    entries = sorted((dict(u) for u in utterances), key=lambda u: u["id"])
    for u in entries:
        u.setdefault("audio", None)
        u.setdefault("transcript", "")
    manifest = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "name": name,
        "fps": float(fps),
        "frame_size": [int(frame_size[0]), int(frame_size[1])],
        "landmark_scheme": "ibug68",
        "phone_set": phone_set,
        "tolerance_frames": int(tolerance_frames),
        "split": {"seed": int(seed), "fractions": [float(f) for f in fractions],
                  **make_split([u["id"] for u in entries], seed, fractions)},
        "source": dict(source or {}),
        "utterances": entries,
    }
    write_json(Path(root) / MANIFEST_NAME, manifest)
    return manifest


# ----------------------------------------------------------------------------- checks

def count_video_frames(path, decode: bool = False) -> int:
    """Frames of a video file or frame directory.

    ``decode=False`` trusts the container header for files (exact for the mp4s this
    package writes); ``decode=True`` counts by decoding (slow, always right).
    """
    from talkinghead.video import video_info

    path = Path(path)
    if not path.exists():
        raise CorpusError("video is missing", path)
    if path.is_dir() or decode:
        try:
            return video_info(path).n_frames
        except TalkingHeadError as exc:
            raise CorpusError(f"cannot read video ({exc})", path) from exc
    try:
        n = video_info(path, count_frames=False).n_frames     # the container header: cheap
    except TalkingHeadError:
        n = 0
    return n if n > 0 else count_video_frames(path, decode=True)


def alignment_end_frames(alignment, fps: float) -> float:
    """End of the last segment of an alignment, in frames (float)."""
    end = _alignment_end_100ns(alignment)
    return end * 1e-7 * fps


def _alignment_end_100ns(alignment) -> int:
    """End of the last segment (a :class:`talkinghead.labels.Alignment`), 100 ns units."""
    return int(alignment.end)


# ----------------------------------------------------------------------------- Corpus

class Corpus:
    """An opened, validated corpus directory.

    Use :meth:`Corpus.open`; iterate over :attr:`utterances`, or ask for one split
    with :meth:`split`.  Attributes: ``root``, ``name``, ``fps``, ``frame_size``
    ``(width, height)``, ``phone_set``, ``tolerance_frames``, ``manifest``.
    """

    def __init__(self, root: Path, manifest: dict):
        self.root = Path(root)
        self.manifest = manifest
        self.name: str = manifest["name"]
        self.fps: float = float(manifest["fps"])
        self.frame_size: tuple[int, int] = tuple(manifest["frame_size"])  # type: ignore[assignment]
        self.phone_set: str = manifest["phone_set"]
        self.tolerance_frames: int = int(manifest.get("tolerance_frames", DEFAULT_TOLERANCE_FRAMES))
        self.utterances: list[Utterance] = [self._entry(u) for u in manifest["utterances"]]
        self._by_id = {u.id: u for u in self.utterances}

    def _entry(self, u: Mapping) -> Utterance:
        def p(rel):
            return None if rel in (None, "") else (self.root / rel)

        known = {"id", "video", "landmarks", "alignment", "audio", "transcript", "n_frames"}
        return Utterance(
            id=u["id"], video=p(u["video"]), landmarks=p(u["landmarks"]), alignment=p(u["alignment"]),
            audio=p(u.get("audio")), transcript=u.get("transcript", ""), n_frames=int(u["n_frames"]),
            extra={k: v for k, v in u.items() if k not in known},
        )

    # -- construction
    @classmethod
    def open(cls, path, validate: str = "fast") -> "Corpus":
        """Open the corpus at ``path`` and validate it.

        ``validate``: ``"none"`` checks the manifest only; ``"fast"`` (default) also
        checks that every file exists, that landmarks are ``(n_frames, 68, 2)``
        finite arrays, that the video's frame count (from the container header) is
        ``n_frames``, and that each alignment ends within ``tolerance_frames`` of the
        last frame; ``"full"`` additionally decodes every video to count its frames.
        Raises :class:`CorpusError` naming the file and the numbers that disagree.
        """
        root = Path(path)
        manifest = read_manifest(root)
        corpus = cls(root, manifest)
        corpus._check_split()
        if validate not in ("none", "fast", "full"):
            raise ValueError(f"validate must be 'none', 'fast' or 'full', got {validate!r}")
        if validate != "none":
            corpus.validate(decode_video=(validate == "full"))
        return corpus

    def _check_split(self) -> None:
        path = self.root / MANIFEST_NAME
        split = self.manifest.get("split")
        if not isinstance(split, dict) or any(k not in split for k in SPLITS):
            raise CorpusError("manifest has no stored split (train/valid/test); draw one with 'talkinghead corpus "
                              f"resplit {self.root} --seed N'", path)
        ids = [u.id for u in self.utterances]
        listed = [i for k in SPLITS for i in split[k]]
        if sorted(listed) != sorted(ids):
            missing = sorted(set(ids) - set(listed))
            extra = sorted(set(listed) - set(ids))
            dup = len(listed) != len(set(listed))
            raise CorpusError(
                "stored split does not match the utterances"
                + (f"; not in any split: {missing[:5]}" if missing else "")
                + (f"; unknown ids in split: {extra[:5]}" if extra else "")
                + ("; an id is in two splits" if dup else "")
                + " (refusing to re-split silently: draw a new split with 'talkinghead corpus resplit "
                f"{self.root} --seed N')",
                path,
            )

    # -- access
    def __len__(self) -> int:
        return len(self.utterances)

    def __iter__(self) -> Iterator[Utterance]:
        return iter(self.utterances)

    def __getitem__(self, utt_id: str) -> Utterance:
        try:
            return self._by_id[utt_id]
        except KeyError:
            raise KeyError(f"no utterance {utt_id!r} in corpus {self.root}") from None

    @property
    def n_frames(self) -> int:
        """Total number of video frames."""
        return sum(u.n_frames for u in self.utterances)

    @property
    def split_seed(self) -> int:
        return int(self.manifest["split"]["seed"])

    def split(self, name: str) -> list[Utterance]:
        """Utterances of the stored split ``name`` (``train``, ``valid`` or ``test``), sorted by id."""
        if name not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {name!r}")
        return [self._by_id[i] for i in self.manifest["split"][name]]

    def resplit(self, seed: int, fractions: Sequence[float] = DEFAULT_FRACTIONS) -> None:
        """Draw a new split with :func:`make_split` and store it in the manifest (explicitly)."""
        self.manifest["split"] = {"seed": int(seed), "fractions": [float(f) for f in fractions],
                                  **make_split([u.id for u in self.utterances], seed, fractions)}
        write_json(self.root / MANIFEST_NAME, self.manifest)

    # -- validation
    def validate(self, decode_video: bool = False, alignments: bool = True) -> None:
        """Check every utterance's files (see :meth:`open`); raise :class:`CorpusError` on the first problem."""
        for u in self.utterances:
            self.validate_utterance(u, decode_video=decode_video, alignments=alignments)

    def validate_utterance(self, u: Utterance, decode_video: bool = False, alignments: bool = True) -> None:
        """Check one utterance: files exist; landmarks, video and alignment lengths agree."""
        lm = load_landmarks_file(u.landmarks, mmap=True)
        if lm.shape[0] != u.n_frames:
            raise CorpusError(
                f"utterance {u.id}: {lm.shape[0]} landmark frames but the manifest says n_frames={u.n_frames}",
                u.landmarks,
            )
        if not np.all(np.isfinite(lm)):
            t = int(np.argwhere(~np.isfinite(lm))[0][0])
            raise CorpusError(f"utterance {u.id}: landmarks of frame {t} are not finite", u.landmarks)
        n_video = count_video_frames(u.video, decode=decode_video)
        if n_video != u.n_frames:
            raise CorpusError(
                f"utterance {u.id}: video has {n_video} frames but landmarks/manifest have {u.n_frames}", u.video
            )
        if u.audio is not None and not u.audio.exists():
            raise CorpusError(f"utterance {u.id}: audio file is missing", u.audio)
        if not u.alignment.exists():
            raise CorpusError(f"utterance {u.id}: alignment file is missing", u.alignment)
        if alignments:
            al = u.load_alignment()
            end = alignment_end_frames(al, self.fps)
            if abs(end - u.n_frames) > self.tolerance_frames:
                raise CorpusError(
                    f"utterance {u.id}: alignment ends at frame {end:.1f} but the video has {u.n_frames} frames "
                    f"(tolerance {self.tolerance_frames} frames)",
                    u.alignment,
                )
            self._check_phones(u, al)

    def _check_phones(self, u: Utterance, alignment) -> None:
        """Refuse an alignment whose symbols are not phones of the corpus phone set (a word-level
        alignment ingested as is would fail only at training)."""
        from talkinghead.labels.words import unknown_symbols

        try:
            unknown = unknown_symbols(alignment, self.phone_set)
        except TalkingHeadError:  # a custom phone-set file that cannot be read: the encoder will say so
            return
        if unknown:
            raise CorpusError(f"utterance {u.id}: alignment symbols that are not {self.phone_set} phones: "
                              f"{unknown[:6]} (word-level? ingest with --word-alignments)", u.alignment)

    def describe(self) -> dict:
        """A summary for ``talkinghead corpus info``: counts, durations, split sizes."""
        n = self.n_frames
        return {
            "name": self.name,
            "root": str(self.root),
            "utterances": len(self),
            "frames": n,
            "duration_s": round(n / self.fps, 2),
            "fps": self.fps,
            "frame_size": list(self.frame_size),
            "phone_set": self.phone_set,
            "with_audio": sum(u.audio is not None for u in self.utterances),
            "split": {k: len(self.manifest["split"][k]) for k in SPLITS},
            "split_seed": self.split_seed,
            "source": self.manifest.get("source", {}),
        }


def open_corpus(path, validate: str = "fast") -> Corpus:
    """Shorthand for :meth:`Corpus.open`."""
    return Corpus.open(path, validate=validate)
