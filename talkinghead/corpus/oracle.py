"""Oracle rows: the synthetic speaker's own label-driven trajectory, scored like a system.

A synthetic corpus stores with every utterance (``truth/<id>.npz``, written by
:mod:`talkinghead.corpus.build`) the articulatory trajectory its generator draws from the labels
alone — neutral style, no noise, accents, smile, blinks or head motion
(:func:`talkinghead.corpus.coarticulation.oracle_params`) — and the same trajectory seen through a
window of ±1 phone (:func:`~talkinghead.corpus.coarticulation.windowed_trajectory`), each with its
pose-free landmarks.  :func:`oracle_appearance` renders those landmarks with the speaker's own
renderer (:class:`~talkinghead.corpus.synthetic.SpeakerRenderer`, no head motion), passes the frames
through the video coding the corpus's own frames went through (H.264 at the corpus's ``crf``,
:func:`coded_like_corpus`: without it the oracle's texture would be cleaner than any target) and
projects them with the AAM, so the oracles' appearance vectors ``V (T, n_a)`` are in the units of every
other system's; ``evaluate``, ``compare``, ``sweep`` and ``report`` score them as the rows
"oracle" and "oracle ±1 phone".

What they mean:

* **oracle** — what the labels determine of the truth.  Its error is the label-independent part
  (the variation, the landmark noise, the coding noise of the video): a ceiling a model can
  approach, though not strictly a bound (that part's mean is not exactly zero in appearance space);
* **oracle ±1 phone** — the best a model can do that sees ±1 phone of the labels (with their
  durations) and nothing further.  A system that beats it has demonstrably used longer context.

The rendered V are cached in ``<corpus>/cache/oracle/<AAM fingerprint>/<id>.npz``.
Corpora without oracle arrays (other sources, or synthetic ones made before the oracles were
stored) simply have no oracle rows: :func:`oracle_names` is empty.
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np

from talkinghead.errors import ModelFileError
from talkinghead.fileio import load_npz, save_npz

log = logging.getLogger(__name__)

#: The caption every table with oracle rows carries.
CAPTION = ("oracle rows (not systems): the synthetic speaker's trajectory drawn from the labels alone, and "
           "the same seen through ±1 phone of context; a system that beats the ±1-phone oracle has "
           "demonstrably used longer context.")

CACHE_FORMAT = "talkinghead-oracle-features"
CACHE_VERSION = 2


def _truth(corpus, u) -> tuple[dict, dict] | None:
    from talkinghead.corpus.build import TRUTH_FORMAT

    rel = u.extra.get("truth") if u.extra else None
    if not rel or not (corpus.root / rel).exists():
        return None
    return load_npz(corpus.root / rel, TRUTH_FORMAT, (1,))


def oracle_names(corpus) -> list[str]:
    """Names of the oracles (:data:`~talkinghead.corpus.synthetic.ORACLES`) every utterance of
    ``corpus`` stores, in table order; empty when any utterance lacks them."""
    from talkinghead.corpus.synthetic import ORACLES

    names = list(ORACLES)
    for u in corpus.utterances:
        got = _truth(corpus, u)
        if got is None:
            return []
        names = [n for n in names if f"{n}_posefree" in got[0]]
        if not names:
            return []
    return names


def is_oracle_row(name: str, row=None) -> bool:
    """Whether a table row is an oracle (marked ``"oracle": True``, or named like one)."""
    from talkinghead.corpus.synthetic import ORACLE_ROWS

    return bool((row or {}).get("oracle")) or name in ORACLE_ROWS.values()


def row_name(name: str) -> str:
    """The table row of an oracle: ``"oracle"``, ``"oracle ±1 phone"``."""
    from talkinghead.corpus.synthetic import ORACLE_ROWS

    return ORACLE_ROWS.get(name, name)


def _renderer(corpus):
    from talkinghead.corpus.synthetic import SpeakerFace, SpeakerRenderer

    return SpeakerRenderer(SpeakerFace.builtin(), mouth_interior=True)


def render_oracle(renderer, posefree: np.ndarray, params: np.ndarray):
    """Frames ``(H, W, 3)`` uint8 of oracle landmarks ``posefree (T, 68, 2)`` and ``params (T, P)``,
    streamed (no head motion)."""
    for t in range(len(posefree)):
        yield renderer.render(posefree[t], None, params[t])


def coded_like_corpus(corpus, frames, workdir):
    """``frames`` as the corpus's videos hold them: written to ``workdir/oracle.mp4`` with the
    corpus build's H.264 settings (``crf``, the builder's preset) and read back, streamed; PNG-frame
    corpora are lossless, so their frames pass as they are."""
    from pathlib import Path

    from talkinghead.video import iter_frames, write_video

    opts = (corpus.manifest.get("source") or {}).get("build_options") or {}
    if opts.get("video_format", "mp4") != "mp4":
        yield from frames
        return
    path = Path(workdir) / "oracle.mp4"
    write_video(path, frames, fps=corpus.fps, crf=int(opts.get("crf", 18)), preset="veryfast")
    yield from iter_frames(path)


def oracle_appearance(corpus, aam, utterances: Sequence, names: Sequence[str] | None = None,
                      cache: bool = True, progress: bool = False) -> dict[str, list[np.ndarray]]:
    """``{oracle name: [V_k (T_k, n_a)]}`` of ``utterances`` (their order), each rendered from the
    stored oracle landmarks and projected with ``aam`` (cached per AAM fingerprint)."""
    import tempfile

    from tqdm.auto import tqdm

    from talkinghead.corpus.features import aam_fingerprint

    names = list(names) if names is not None else oracle_names(corpus)
    out: dict[str, list[np.ndarray]] = {n: [] for n in names}
    if not names:
        return out
    fp = aam_fingerprint(aam)
    cache_dir = corpus.root / "cache" / "oracle" / fp
    renderer = None
    for u in tqdm(list(utterances), desc="oracles", unit="utt", disable=not progress, leave=False):
        path = cache_dir / f"{u.id}.npz"
        arrays = {}
        if cache and path.exists():
            try:
                arrays, meta = load_npz(path, CACHE_FORMAT, (CACHE_VERSION,))
                if meta.get("aam") != fp:
                    arrays = {}
            except ModelFileError as exc:
                log.warning("ignoring unreadable oracle cache %s (%s)", path, exc)
                arrays = {}
        missing = [n for n in names if n not in arrays]
        if missing:
            truth, _ = _truth(corpus, u)
            renderer = renderer or _renderer(corpus)
            for n in missing:
                pf = np.asarray(truth[f"{n}_posefree"], dtype=np.float64)
                with tempfile.TemporaryDirectory(prefix="talkinghead-oracle-") as tmp:
                    frames = coded_like_corpus(corpus, render_oracle(renderer, pf, truth[f"{n}_params"]), tmp)
                    arrays[n] = aam.project_sequence(frames, pf)
            if cache:
                save_npz(path, dict(arrays), {"format": CACHE_FORMAT, "version": CACHE_VERSION, "aam": fp, "id": u.id})
        for n in names:
            if len(arrays[n]) != u.n_frames:
                raise ModelFileError(f"oracle {n} has {len(arrays[n])} frames but the utterance {u.n_frames}", path)
            out[n].append(np.asarray(arrays[n], dtype=np.float64))
    return out
