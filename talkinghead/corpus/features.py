"""Network inputs L and targets V per utterance, streamed from a corpus and cached.

For each utterance, L ``(T, 3K+3)`` comes from the alignment
(:func:`talkinghead.labels.encode`, Section 3.1 of the paper) and V ``(T, n_a)``
from projecting every video frame with its landmarks on the AAM
(:meth:`talkinghead.aam.AAM.project_sequence`, Section 3.2).  Frames are
streamed one at a time from the video, so memory grows with one utterance at
most, never with the corpus.

Results are cached beside the corpus in ``<corpus>/cache/features/<key>/<id>.npz``
(:func:`talkinghead.fileio.save_npz`, format ``talkinghead-features`` v1).  The
directory ``<key>`` is a hash of the AAM's learned arrays and of the label
settings (phone set, fps, state rule, feature blocks), so a different model or
setting never reads a stale cache; an entry also records the size and mtime of
the utterance's video, landmarks and alignment files and is recomputed when
they change.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from talkinghead.corpus.format import Corpus, Utterance
from talkinghead.errors import CorpusError, ModelFileError
from talkinghead.fileio import load_npz, save_npz

log = logging.getLogger(__name__)

FEATURES_FORMAT = "talkinghead-features"
FEATURES_VERSION = 1
_AAM_KEY_ATTRS = ("mean_shape_", "shape_components_", "texture_mean_", "texture_components_",
                  "appearance_components_", "model_indices_", "pose_indices_", "reference_pose_points_")


def aam_fingerprint(aam) -> str:
    """SHA-256 (hex, 16 chars) of the AAM's learned arrays: equal models give equal keys."""
    h = hashlib.sha256()
    for name in _AAM_KEY_ATTRS:
        value = getattr(aam, name, None)
        if value is None:
            continue
        arr = np.ascontiguousarray(np.asarray(value))
        h.update(name.encode())
        h.update(str(arr.dtype).encode() + str(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class LabelSettings:
    """How L is encoded (passed to :func:`talkinghead.labels.encode`).

    ``warn`` (default False) lets the encoder warn about phones shorter than a frame; over
    hundreds of utterances those warnings are noise, and they do not change L.
    """

    phone_set: str = "arpabet"
    states: str = "auto"
    features: tuple = ()
    keep_short_phones: bool = False
    tolerance: float = 0.2
    warn: bool = False

    def encode_kwargs(self) -> dict:
        kw = {"phone_set": self.phone_set, "states": self.states, "keep_short_phones": self.keep_short_phones,
              "tolerance": self.tolerance, "warn": self.warn}
        if self.features:
            kw["features"] = tuple(self.features)
        return kw

    def key(self, fps: float) -> dict:
        return {"phone_set": self.phone_set, "states": self.states, "features": list(self.features),
                "keep_short_phones": self.keep_short_phones, "tolerance": self.tolerance, "fps": float(fps)}


def _file_stamp(path: Path | None) -> list:
    if path is None:
        return []
    p = Path(path)
    if p.is_dir():
        files = sorted(q for q in p.iterdir() if q.is_file())
        return [len(files), sum(q.stat().st_size for q in files), max((q.stat().st_mtime_ns for q in files), default=0)]
    st = p.stat()
    return [st.st_size, st.st_mtime_ns]


def utterance_stamp(u: Utterance) -> dict:
    """Sizes and mtimes of an utterance's source files (a changed file invalidates its cache entry)."""
    return {"video": _file_stamp(u.video), "landmarks": _file_stamp(u.landmarks),
            "alignment": _file_stamp(u.alignment), "n_frames": u.n_frames}


def encode_labels(u: Utterance, fps: float, settings: LabelSettings = LabelSettings()) -> np.ndarray:
    """L ``(T, 3K+3)`` float32 of one utterance; T = the video's frame count (``u.n_frames``)."""
    from talkinghead.labels import encode

    return encode(u.load_alignment(), u.n_frames, fps, **settings.encode_kwargs())


def frontal_landmarks(u: Utterance) -> np.ndarray:
    """The utterance's points seen frontally ``(T, 68, 2)`` (3D head pose from ingest), or a
    :class:`CorpusError` naming it when it has none."""
    pose = u.load_pose3d()
    if pose is None:
        raise CorpusError(f"utterance {u.id} has no 3D head pose (ingest with --tracker mediapipe --pose 3d), "
                          "which a 3D-pose AAM needs", u.landmarks)
    return pose["frontal"]


def project_utterance(u: Utterance, aam) -> np.ndarray:
    """V ``(T, n_a)`` of one utterance: its frames streamed through ``aam.project_sequence``
    (with its frontal points when the AAM normalises 3D pose)."""
    shape_lm = frontal_landmarks(u) if getattr(aam, "pose_mode_", "2d") == "3d" else None
    return aam.project_sequence(u.iter_frames(), u.load_landmarks(), shape_landmarks=shape_lm)


@dataclass
class FeatureExtractor:
    """Compute and cache (L, V) for the utterances of a corpus.

    Parameters
    ----------
    aam : talkinghead.aam.AAM or None
        Fitted model for V; with None only L is produced (V is None).
    labels : LabelSettings
    cache : bool
        Read and write ``<corpus>/cache/features/<key>/`` (default True).
    cache_dir : path or None
        Use this directory instead of ``<corpus>/cache/features``.
    progress : bool
        tqdm progress over utterances.
    """

    aam: object = None
    labels: LabelSettings = field(default_factory=LabelSettings)
    cache: bool = True
    cache_dir: Path | None = None
    progress: bool = False

    def key(self, corpus: Corpus) -> str:
        """The cache key: hash of the AAM fingerprint and the label settings."""
        spec = {"aam": aam_fingerprint(self.aam) if self.aam is not None else None,
                "labels": self.labels.key(corpus.fps), "version": FEATURES_VERSION}
        return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]

    def directory(self, corpus: Corpus) -> Path:
        if self.cache_dir is not None:
            return Path(self.cache_dir) / self.key(corpus)
        from talkinghead.outputs import refuse_path_leaving

        # inside the corpus: never through a link leaving it (docs/formats.md, "Symlinks")
        return refuse_path_leaving(corpus.root, corpus.root / "cache" / "features" / self.key(corpus), "corpus")

    def _compute(self, corpus: Corpus, u: Utterance) -> tuple[np.ndarray, np.ndarray | None]:
        L = encode_labels(u, corpus.fps, self.labels)
        V = project_utterance(u, self.aam) if self.aam is not None else None
        return L, V

    def utterance(self, corpus: Corpus, u: Utterance) -> tuple[np.ndarray, np.ndarray | None]:
        """(L ``(T, D_L)`` float32, V ``(T, n_a)`` float64 or None) of one utterance, cached."""
        if not self.cache:
            return self._compute(corpus, u)
        path = self.directory(corpus) / f"{u.id}.npz"
        stamp = utterance_stamp(u)
        if path.exists():
            try:
                arrays, meta = load_npz(path, FEATURES_FORMAT, (FEATURES_VERSION,))
                if meta.get("stamp") == json.loads(json.dumps(stamp)) and meta.get("id") == u.id:
                    return arrays["L"], arrays.get("V")
                log.info("%s: source files changed, recomputing features", u.id)
            except ModelFileError as exc:
                log.warning("ignoring unreadable feature cache %s (%s)", path, exc)
        L, V = self._compute(corpus, u)
        arrays = {"L": L} if V is None else {"L": L, "V": V}
        save_npz(path, arrays, {"format": FEATURES_FORMAT, "version": FEATURES_VERSION, "id": u.id,
                                "stamp": stamp, "labels": self.labels.key(corpus.fps),
                                "aam": aam_fingerprint(self.aam) if self.aam is not None else None})
        return L, V

    def iter_features(self, corpus: Corpus, utterances: Sequence[Utterance] | str | None = None
                      ) -> Iterator[tuple[str, np.ndarray, np.ndarray | None]]:
        """Yield ``(id, L, V)`` per utterance (all, a split name, or a list), one at a time."""
        if utterances is None:
            utts = list(corpus.utterances)
        elif isinstance(utterances, str):
            utts = corpus.split(utterances)
        else:
            utts = list(utterances)
        from tqdm.auto import tqdm

        for u in tqdm(utts, desc="features", unit="utt", disable=not self.progress, leave=False):
            L, V = self.utterance(corpus, u)
            yield u.id, L, V

    def load(self, corpus: Corpus, split: str | None = None) -> tuple[list[str], list[np.ndarray], list]:
        """Lists ``ids``, ``[L_k (T_k, D_L)]``, ``[V_k (T_k, n_a)]`` of a split (or all utterances)."""
        ids, Ls, Vs = [], [], []
        for uid, L, V in self.iter_features(corpus, split):
            ids.append(uid)
            Ls.append(L)
            Vs.append(V)
        return ids, Ls, Vs


def iter_corpus_frames(utterances: Sequence[Utterance]) -> Iterator[np.ndarray]:
    """All frames of ``utterances`` in order, streamed (one in memory at a time)."""
    for u in utterances:
        yield from u.iter_frames()


def corpus_landmarks(utterances: Sequence[Utterance]) -> np.ndarray:
    """The landmarks of ``utterances`` concatenated in order: ``(ΣT, 68, 2)``."""
    return np.concatenate([u.load_landmarks() for u in utterances], axis=0)


def build_aam(corpus: Corpus, split: str = "train", sample: int | None = 20000, pose: str = "auto", **params):
    """Build the lower-face AAM from a corpus split (the paper: 20,000 random training frames).

    ``pose``: ``"3d"`` builds the shape model from the frames' frontal points (the 3D head pose
    stored at ingest, as the paper normalises pose "to a fully frontal view"); ``"2d"`` from the
    landmarks, normalised by the AAM's 2D similarity; ``"auto"`` (default): 3d when every utterance
    of the split has a 3D pose (ingested with ``--tracker mediapipe --pose 3d``).

    Streams the split's frames into :meth:`talkinghead.aam.AAM.build`; only the sampled
    frames' textures are kept.  ``params`` go to :class:`~talkinghead.aam.AAM`.
    """
    from talkinghead.aam import AAM

    utts = corpus.split(split)
    lm = corpus_landmarks(utts)
    shape_lm = None
    if pose == "3d" or (pose == "auto" and all(u.extra.get("pose") == "3d" for u in utts)):
        shape_lm = np.concatenate([frontal_landmarks(u) for u in utts], axis=0)
    from talkinghead.aam.landmarks import locate_frame_error
    from talkinghead.errors import AAMError, LandmarkError

    try:
        return AAM.build(iter_corpus_frames(utts), lm, sample=sample, shape_landmarks=shape_lm, **params)
    except (LandmarkError, AAMError) as exc:  # "frame 5 of the split" -> the utterance, its frame, its file
        located = locate_frame_error(exc, [(f"utterance {u.id}", u.n_frames, u.landmarks) for u in utts])
        if located is exc:
            raise
        raise located from exc
