"""Resumable corpus builds: each utterance is staged, then moved in, then recorded as done.

A corpus is built one utterance at a time, by whatever process makes it
(``corpus synth`` workers, ``corpus ingest``).  While a build runs, ``<root>/.build/``
holds

* ``options.json`` -- the settings of the build (a rerun resumes only with the same ones);
* ``stage/<id>/`` -- the files of an utterance being written, in the corpus layout
  (``video/<id>.mp4``, ``landmarks/<id>.npy``, ...);
* ``done/<id>.json`` -- the manifest entry of each finished utterance.

Finishing an utterance (:func:`commit_utterance`) moves its staged files into
place with ``os.replace`` and *then* writes ``done/<id>.json`` atomically: that
file is the commit point.  A build killed at any moment therefore leaves every
utterance either done (its entry names files that are all in place) or not done
(a rerun makes it again and replaces whatever partial files it left).  The
manifest ``corpus.json`` is written last and ``.build/`` removed, so a directory
with ``corpus.json`` is a finished corpus (:mod:`talkinghead.corpus.format`).

The ordering rule is the classic one for crash-safe updates of several files
(write new data elsewhere, ``rename`` it in, then write the record that says it is
valid; e.g. the "write-ahead" discipline of Gray & Reuter, *Transaction
Processing*, 1993, Ch. 9), applied per utterance.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from pathlib import Path
from typing import Mapping

from talkinghead.corpus.format import MANIFEST_NAME, read_manifest
from talkinghead.errors import CorpusError
from talkinghead.fileio import write_json
from talkinghead.outputs import LOCK_NAME, refuse_symlinks_leaving

log = logging.getLogger(__name__)

BUILD_DIR = ".build"
#: The names a corpus directory consists of (what ``--overwrite`` may remove).
CORPUS_ENTRIES = (MANIFEST_NAME, BUILD_DIR, "video", "frames", "landmarks", "alignments", "audio", "truth",
                  "cache", "tracking")
_PATH_KEYS = ("video", "landmarks", "alignment", "audio", "truth", "tracking")


def _json_normal(obj):
    """``obj`` as JSON would give it back (tuples -> lists ...), for comparisons."""
    return json.loads(json.dumps(obj, sort_keys=True))


def open_build(root, options: Mapping, overwrite: bool = False) -> tuple[Path, str]:
    """Prepare ``root`` for a build with ``options``; returns ``(root, state)``.

    ``state`` is ``"new"`` (an empty directory, ``options.json`` written),
    ``"resume"`` (an unfinished build with the same options: its done utterances
    stay) or ``"complete"`` (a finished corpus built with the same options).

    ``overwrite`` removes a corpus, finished or not, and starts afresh.  Refused
    with :class:`~talkinghead.errors.OutputError`: a corpus entry (``video/``, ``cache/`` ...) that
    is or holds a symlink leaving ``root`` (writing or deleting through it would touch files the
    corpus does not own).  Refused with :class:`CorpusError`: a path that is not a directory; a non-empty
    directory holding anything a corpus does not consist of; without
    ``overwrite``, a corpus or unfinished build made with other options.
    """
    root = Path(root)
    options = _json_normal(dict(options))
    if root.exists() and not root.is_dir():
        raise CorpusError("output path exists and is not a directory", root)
    present = sorted(p.name for p in root.iterdir() if p.name != LOCK_NAME) if root.exists() else []
    refuse_symlinks_leaving(root, [n for n in CORPUS_ENTRIES if n in present], "corpus")
    if present and not overwrite:
        if (root / MANIFEST_NAME).exists():
            try:
                built = read_manifest(root).get("source", {}).get("build_options")
            except CorpusError:
                built = None
            if built == options:
                return root, "complete"
            raise CorpusError("output directory is not empty: it holds a corpus made with other settings "
                              "(use --overwrite to replace it)", root)
        if (root / BUILD_DIR / "options.json").exists():
            try:
                before = json.loads((root / BUILD_DIR / "options.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                before = None
            if before == options:
                return root, "resume"
            raise CorpusError("output directory is not empty: it holds an unfinished build with other settings "
                              "(use --overwrite to start again)", root)
        raise CorpusError("output directory is not empty (use --overwrite to replace a corpus there)", root)
    if present:
        foreign = [n for n in present if n not in CORPUS_ENTRIES]
        if foreign:
            what = "no corpus.json" if not (root / MANIFEST_NAME).exists() and not (root / BUILD_DIR).exists() \
                else "other files"
            raise CorpusError(f"refusing to overwrite a non-empty directory that holds {what} "
                              f"(found {', '.join(foreign[:5])})", root)
        remove_corpus(root)
    (root / BUILD_DIR / "done").mkdir(parents=True, exist_ok=True)
    write_json(root / BUILD_DIR / "options.json", options)
    return root, "new"


def start_build(root, options: Mapping, resume: bool = True, overwrite: bool = False) -> tuple[Path, str]:
    """:func:`open_build` as the corpus builders use it.

    ``resume`` (the default) goes on with an unfinished build, or returns a finished
    corpus, made with the same ``options``; with ``overwrite`` too, a corpus with other
    settings is replaced instead of refused.  ``resume=False, overwrite=True`` always
    starts afresh.
    """
    if not resume:
        return open_build(root, options, overwrite=overwrite)
    try:
        return open_build(root, options, overwrite=False)
    except CorpusError:
        if not overwrite:
            raise
        return open_build(root, options, overwrite=True)


def remove_corpus(root) -> None:
    """Remove what a corpus consists of under ``root`` (the manifest last would leave an
    unfinished-looking directory, so it goes first: nothing claims to be finished)."""
    root = Path(root)
    if (root / MANIFEST_NAME).exists():
        (root / MANIFEST_NAME).unlink()
    for name in CORPUS_ENTRIES[1:]:
        shutil.rmtree(root / name, ignore_errors=True)


def stage_dir(root, utt_id: str) -> Path:
    """An empty staging directory for ``utt_id`` (whatever an interrupted attempt left is removed)."""
    d = Path(root) / BUILD_DIR / "stage" / utt_id
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    return d


def commit_utterance(root, utt_id: str, entry: Mapping) -> None:
    """Move the staged files of ``utt_id`` into place, then record it as done (the commit point)."""
    root = Path(root)
    stage = root / BUILD_DIR / "stage" / utt_id
    for key in _PATH_KEYS:
        rel = entry.get(key)
        if not rel:
            continue
        src, dst = stage / rel, root / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if dst.is_dir():  # a frames/ directory left by an earlier, interrupted attempt
            shutil.rmtree(dst)
        os.replace(src, dst)
    write_json(root / BUILD_DIR / "done" / f"{utt_id}.json", dict(entry))
    shutil.rmtree(stage, ignore_errors=True)


def done_entries(root) -> dict[str, dict]:
    """The manifest entries of the utterances a build has finished, by id (entries whose
    files are not all in place are left out: the utterance is made again)."""
    root = Path(root)
    out = {}
    for p in sorted((root / BUILD_DIR / "done").glob("*.json")):
        try:
            entry = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if all((root / entry[k]).exists() for k in _PATH_KEYS if entry.get(k)):
            out[entry["id"]] = entry
    return out


def finish_build(root) -> None:
    """Remove ``.build/`` once the manifest is written."""
    shutil.rmtree(Path(root) / BUILD_DIR, ignore_errors=True)
