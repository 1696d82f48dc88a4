"""Features of the system (Section 3): the corpus, L and V of a split, and the AAM of a run.

==========================  ===================================================================
:func:`open_corpus`         a :class:`~talkinghead.corpus.format.Corpus` from a path or as is
:func:`features`            L ``(T, 3K+3)`` and V ``(T, n_a)`` per utterance of a corpus split,
                            through :class:`talkinghead.corpus.features.FeatureExtractor` and its
                            cache beside the corpus
:func:`build_or_load_aam`   the lower-face AAM of the training split (Section 3.2), reused from a
                            run directory when it was built with the same settings
==========================  ===================================================================
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
import warnings
from pathlib import Path
from typing import Mapping

import numpy as np

from talkinghead.fileio import write_json
from talkinghead.system.rundir import label_settings_from_meta, load_aam

log = logging.getLogger(__name__)

__all__ = ["PAPER_AAM", "aam_with_shape_weight", "build_or_load_aam", "features", "labels_to_log", "model_inputs",
           "network_inputs", "open_corpus"]

#: AAM settings of the paper (Section 5.1): 66 / 100 / 87 components, 20,000 training frames.
PAPER_AAM = {"n_shape": 66, "n_texture": 100, "n_appearance": 87}


def open_corpus(corpus, validate: str = "fast"):
    """A :class:`talkinghead.corpus.format.Corpus` from a path (validated) or an opened corpus."""
    from talkinghead.corpus.format import Corpus

    return corpus if isinstance(corpus, Corpus) else Corpus.open(corpus, validate=validate)



@contextlib.contextmanager
def labels_to_log():
    """Route :class:`talkinghead.labels.LabelWarning` (e.g. phones shorter than a frame, which
    own no frame under frame-centre sampling: routine at 25 fps) to the log instead of stderr;
    other warnings pass through unchanged."""
    from talkinghead.labels import LabelWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LabelWarning)
        yield
    n = 0
    for w in caught:
        if issubclass(w.category, LabelWarning):
            n += 1
            log.info("%s", w.message)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if n:
        log.info("%d label warning(s) (see above); they do not stop anything", n)


def features(corpus, aam, split: str | None = "train", labels=None, progress: bool = False,
             cache: bool = True) -> tuple[list[str], list[np.ndarray], list[np.ndarray]]:
    """Network inputs and targets of one split (Section 3): ``(ids, [L_k (T_k, 3K+3)], [V_k (T_k, n_a)])``.

    L is the frame-level contextual label matrix (Section 3.1, :func:`talkinghead.labels.encode`),
    V the AAM appearance vectors of the recorded frames (Section 3.2,
    :meth:`talkinghead.aam.AAM.project_sequence`).  Both are cached beside the corpus,
    keyed by the AAM and the label settings.  ``split`` is ``train`` / ``valid`` / ``test``
    or None (every utterance); ``labels`` a :class:`LabelSettings` (default: the corpus phone set).
    """
    from talkinghead.corpus.features import FeatureExtractor, LabelSettings

    c = open_corpus(corpus)
    if labels is None:
        labels = LabelSettings(phone_set=c.phone_set)
    fx = FeatureExtractor(aam=load_aam(aam), labels=labels, cache=cache, progress=progress)
    with labels_to_log():
        return fx.load(c, split)


def network_inputs(corpus, aam, split, labels=None, input: str = "labels", audio_features=None,
                   progress: bool = False) -> tuple[list[str], list[np.ndarray], list[np.ndarray]]:
    """:func:`features` with the network input of kind ``input`` (:data:`talkinghead.audio.inputs.INPUT_KINDS`):
    ``labels`` L, ``audio`` the acoustic features A of each utterance's recording (MFCC or log-mel
    with deltas, one row per video frame; ``audio_features`` an
    :class:`~talkinghead.audio.features.AudioFeatureSettings`) or ``both`` ``[L | A]``.
    Returns ``(ids, [X_k], [V_k])``."""
    from talkinghead.audio.inputs import audio_inputs, check_input_kind, combine

    check_input_kind(input)
    c = open_corpus(corpus)
    ids, L, V = features(c, aam, split, labels, progress)
    if input == "labels":
        return ids, L, V
    A = audio_inputs([c[i] for i in ids], c.fps, audio_features)
    return ids, [combine(input, lk, ak) for lk, ak in zip(L, A)], V


def model_inputs(model, corpus, aam, split, progress: bool = False):
    """:func:`network_inputs` of the kind a trained model reads (its metadata; labels for models
    without the entry and for HMM systems)."""
    from talkinghead.audio.inputs import input_settings

    c = open_corpus(corpus)
    kind, st = input_settings(getattr(model, "meta", None))
    return network_inputs(c, aam, split, label_settings_from_meta(getattr(model, "meta", None), c.phone_set),
                          kind, st, progress)


# ----------------------------------------------------------------------------- AAM

def _aam_spec(corpus, sample, params: Mapping, seed: int) -> dict:
    """The inputs that decide the AAM of :func:`build_or_load_aam`, and nothing else: the corpus,
    its training utterances with their frame counts, the sample size, the component settings and
    the seed.  A training utterance counts by its frame count and the size and mtime of its video
    and landmark files (:func:`talkinghead.corpus.features.utterance_stamp`; its alignment does
    not shape the AAM).  What a build records beside them — its time, the resulting component
    counts — is not compared."""
    from talkinghead.corpus.features import utterance_stamp

    def stamp(u):
        full = utterance_stamp(u)
        return {k: full[k] for k in ("video", "landmarks", "n_frames")}

    return {"corpus": str(Path(corpus.root).resolve()),
            "train": {u.id: stamp(u) for u in corpus.split("train")}, "sample": sample,
            "params": {k: params[k] for k in sorted(params)}, "seed": int(seed)}


def _same_aam_spec(spec_path: Path, spec: dict) -> bool:
    """Whether ``spec_path`` (an ``aam.json``) records the same deciding inputs as ``spec``."""
    try:
        old = json.loads(spec_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(old, dict) and {k: old.get(k) for k in spec} == json.loads(json.dumps(spec))


def build_or_load_aam(corpus, path, sample: int | None = 20000, params: Mapping | None = None, seed: int = 0,
                      progress: bool = False):
    """The AAM of a training run: loaded from ``path`` when ``path.with_suffix('.json')``
    records the same corpus, training split, sample and parameters; else built on the
    training split (Section 3.2; :func:`talkinghead.corpus.features.build_aam`) and saved."""
    from talkinghead.aam import AAM
    from talkinghead.corpus.features import build_aam

    c = open_corpus(corpus)
    path = Path(path)
    params = dict(PAPER_AAM if params is None else params)
    spec = _aam_spec(c, sample, params, seed)
    spec_path = path.with_suffix(".json")
    if path.exists() and spec_path.exists():
        if _same_aam_spec(spec_path, spec):
            log.info("reusing the AAM in %s", path)
            return AAM.load(path)
        log.info("%s was built with other settings: rebuilding", path)
    t0 = time.perf_counter()
    aam = build_aam(c, "train", sample=sample, seed=seed, progress=progress, **params)
    aam.save(path)
    write_json(spec_path, dict(spec, seconds=round(time.perf_counter() - t0, 2),
                               n_shape=aam.n_shape_, n_texture=aam.n_texture_, n_appearance=aam.n_appearance_))
    log.info("built the AAM (%d shape, %d texture, %d appearance components) in %.1f s",
             aam.n_shape_, aam.n_texture_, aam.n_appearance_, time.perf_counter() - t0)
    return aam



def aam_with_shape_weight(params: Mapping | None, shape_weight) -> dict:
    """The AAM parameters (default the paper's 66/100/87) with ``shape_weight`` (Eq. 6) added when
    it is not the default ``"cootes"`` (so AAMs of earlier runs, built before the choice existed,
    are still reused)."""
    params = dict(PAPER_AAM if params is None else params)
    if shape_weight != "cootes":
        params["shape_weight"] = shape_weight
    return params

