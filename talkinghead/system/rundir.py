"""The run directory: what a training run writes, and how a model and its AAM are read back.

A training run directory (``out_dir`` of :func:`talkinghead.system.training.train`) holds::

    aam.npz            the AAM the targets V were computed with (talkinghead.aam v1)
    aam.json           how it was built (corpus, sample, parameters): reused when they match
    model.npz          the trained network + normaliser (talkinghead.nn.model v1); its
                       metadata ``pipeline`` entry records the AAM fingerprint, the label
                       settings, the frame rate and the training settings
    run.json           the training settings (a rerun with other settings is refused), the
                       recipe and every value it implies, the layer sizes and parameter count
    train/             checkpoint.npz, history.json, history.csv (talkinghead.nn.train)

An HMM baseline run (:mod:`talkinghead.hmm.run`) has the same shape with ``hmm.npz`` in place of
``model.npz``, and one job of a sweep (``DIR/jobs/<TOPOLOGY>-<NODES>-s<SEED>/``,
:mod:`talkinghead.experiments.sweep`) is a run directory whose AAM is the sweep's
``../../aam.npz``.  :func:`load_run` reads all three.

**Model readers.**  The system sits below the packages that build other systems on it
(``hmm/``), so it cannot import their file readers.  It reads networks
(:func:`talkinghead.nn.modelio.load_model`) itself; a package above registers the reader of its
own model files with :func:`register_model_reader` when it is imported (``talkinghead.hmm`` does,
for ``hmm.npz``).  A file whose reader is not registered is a :class:`ModelFileError` that says
which package to import.
"""

from __future__ import annotations

import json
import logging
import zipfile
from pathlib import Path
from typing import Callable, Mapping

from talkinghead.errors import AAMError, CorpusError, FileFormatError, ModelFileError
from talkinghead.fileio import META_KEY

log = logging.getLogger(__name__)

__all__ = ["check_model_aam", "label_settings_from_meta", "load_aam", "load_model", "load_run", "output_dir",
           "register_model_reader", "run_corpus"]

#: Model file readers registered by the packages above the system: ``{format name: (reader, package)}``.
_READERS: dict[str, tuple[Callable, str]] = {}


def register_model_reader(format_name: str, reader: Callable, package: str) -> None:
    """Let :func:`load_model` (and so :func:`load_run`) read model files whose metadata ``format``
    is ``format_name`` with ``reader(path)``; ``package`` is named in the error when it is missing.
    Called by a package above the system when it is imported (``talkinghead.hmm.model``)."""
    _READERS[str(format_name)] = (reader, str(package))


#: Model file formats known to be read by a package that registers its reader when imported.
_KNOWN_FORMATS = {"talkinghead.hmm": "talkinghead.hmm"}


def _file_format(path: Path) -> str | None:
    """The ``format`` entry of an ``.npz`` model file's JSON metadata, or None when it has none."""
    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as z:
            if META_KEY not in z.files:
                return None
            meta = json.loads(bytes(z[META_KEY]).decode("utf-8"))
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, UnicodeDecodeError):
        return None  # not a readable .npz: the network reader says what is wrong
    return meta.get("format") if isinstance(meta, dict) else None


def load_model(model):
    """A model object as is (a network :class:`~talkinghead.nn.modelio.Model` or an HMM system,
    :class:`talkinghead.hmm.PhoneHMMs`: anything with ``predict`` and ``meta``), or a model file:
    a format registered with :func:`register_model_reader` (``talkinghead.hmm``) by its reader,
    any other as a network (:func:`talkinghead.nn.modelio.load_model`, which names what is wrong)."""
    from talkinghead.nn.modelio import load_model as load_network

    if hasattr(model, "predict"):
        return model
    fmt = _file_format(Path(model))
    if fmt in _READERS:
        return _READERS[fmt][0](model)
    if fmt in _KNOWN_FORMATS:
        raise ModelFileError(f"a {fmt} model file: its reader registers when {_KNOWN_FORMATS[fmt]} is imported "
                             f"(import {_KNOWN_FORMATS[fmt]} first)", model)
    return load_network(model)


def load_aam(aam):
    """An :class:`talkinghead.aam.AAM` as is, or loaded from its file."""
    from talkinghead.aam import AAM

    return aam if isinstance(aam, AAM) else AAM.load(aam)


def label_settings_from_meta(meta: Mapping | None, phone_set: str = "arpabet"):
    """The :class:`~talkinghead.corpus.features.LabelSettings` recorded in a model's metadata
    (``meta["pipeline"]["labels"]``), or the defaults for ``phone_set`` when there is none."""
    from talkinghead.corpus.features import LabelSettings

    key = ((meta or {}).get("pipeline") or {}).get("labels")
    if not key:
        return LabelSettings(phone_set=phone_set)
    return LabelSettings(phone_set=key["phone_set"], states=key["states"], features=tuple(key["features"]),
                         keep_short_phones=key["keep_short_phones"], tolerance=key["tolerance"])


def check_model_aam(model, aam) -> None:
    """Refuse an AAM other than the one the model's targets were computed with."""
    from talkinghead.corpus.features import aam_fingerprint

    want = ((model.meta or {}).get("pipeline") or {}).get("aam_fingerprint")
    if want is not None and want != aam_fingerprint(aam):
        raise AAMError(f"this model was trained on appearance vectors of AAM {want}, but the AAM given is "
                       f"{aam_fingerprint(aam)}: use the aam.npz of the model's training run")
    n_out = int(model.n_out if hasattr(model, "n_out") else model.net.config["n_out"])
    if n_out != aam.n_appearance_:
        raise AAMError(f"the model predicts {n_out} appearance parameters but the AAM has {aam.n_appearance_}")


def run_corpus(model, given=None) -> Path:
    """The corpus of a command on a run: ``given`` (``--corpus``), else the training corpus the
    model's metadata names (``meta["pipeline"]["corpus"]``); a :class:`CorpusError` when that is
    not an existing directory."""
    if given is not None:
        return Path(given)
    path = ((model.meta or {}).get("pipeline") or {}).get("corpus")
    if not path or not Path(path).exists():
        raise CorpusError("the run does not name an existing corpus: pass --corpus")
    return Path(path)


def output_dir(path) -> Path:
    """Create the output directory ``path`` (with parents); a file of that name is a :class:`FileFormatError`."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise FileFormatError("exists and is not a directory (expected an output directory)", out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def load_run(run_dir):
    """``(model, aam)`` of a run directory: a network run written by
    :func:`talkinghead.system.training.train` (``model.npz``) or an HMM baseline run written by
    ``talkinghead baseline train`` (``hmm.npz``, :func:`talkinghead.hmm.run.train_baseline`), or one
    job of a sweep (``DIR/jobs/<TOPOLOGY>-<NODES>-s<SEED>/``).  The AAM is the run's ``aam.npz``, or
    where there is none the file the model's metadata names (``meta["pipeline"]["aam_file"]``,
    relative to the run: a sweep's jobs share ``../../aam.npz``).  Either model works with
    :func:`~talkinghead.system.synthesis.predict`, :func:`~talkinghead.system.evaluation.evaluate`
    and :func:`~talkinghead.system.synthesis.synthesize`."""
    run_dir = Path(run_dir)
    files = [run_dir / name for name in ("model.npz", "hmm.npz") if (run_dir / name).exists()]
    if not files:
        raise ModelFileError("no model.npz or hmm.npz here: not a finished training run", run_dir)
    if len(files) > 1:
        raise ModelFileError("holds both model.npz and hmm.npz: a run directory holds one system", run_dir)
    model = load_model(files[0])
    aam_path = run_dir / "aam.npz"
    named = ((model.meta or {}).get("pipeline") or {}).get("aam_file")
    if not aam_path.exists() and isinstance(named, str) and named and not Path(named).is_absolute():
        aam_path = run_dir / named
    aam = load_aam(aam_path)
    check_model_aam(model, aam)
    return model, aam
