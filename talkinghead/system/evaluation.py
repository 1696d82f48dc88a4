"""Evaluation of the system: the metrics of Table 3 (Eqs. 16–19) on a corpus split, with baselines.

:func:`evaluate` scores a network or an HMM system (:func:`talkinghead.system.rundir.load_run`)
with :func:`talkinghead.evaluate.evaluate_predictions` and, beside it, two frame-wise lookups
fitted on the training split (:class:`~talkinghead.evaluate.PhoneMeanBaseline` and the global
mean of V), and, on a synthetic corpus that stores them, the oracle rows of
:mod:`talkinghead.corpus.oracle` (:func:`oracle_rows`).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from talkinghead.errors import CorpusError, NetworkError
from talkinghead.system.features import features, model_inputs, open_corpus
from talkinghead.system.rundir import check_model_aam, label_settings_from_meta, load_aam, load_model
from talkinghead.system.synthesis import predict

__all__ = ["check_split", "evaluate", "oracle_rows"]


def check_split(model, corpus, split: str, split_from_corpus: bool = False) -> None:
    """Refuse to measure ``split`` of ``corpus`` when the run trained on some of its utterances.

    A network run records the ids of its corpus split (``meta["pipeline"]["split"]``; runs made
    before that: ``train_ids``).  When ``corpus`` is the run's own corpus (same directory) and its
    ``split`` now holds utterances the run was trained on (after ``corpus resplit``), the scores
    would be on training data: a :class:`CorpusError` naming how many, unless ``split_from_corpus``,
    which uses the corpus's split and says so in a warning."""
    import logging
    from pathlib import Path

    pipe = (getattr(model, "meta", None) or {}).get("pipeline") or {}
    trained = set((pipe.get("split") or {}).get("train") or pipe.get("train_ids") or [])
    recorded_root = pipe.get("corpus")
    if not trained or not recorded_root or split == "train":
        return
    try:
        same = Path(recorded_root).resolve() == Path(corpus.root).resolve()
    except OSError:
        same = False
    if not same:
        return
    leaked = sorted(trained & {u.id for u in corpus.split(split)})
    if not leaked:
        return
    what = (f"{len(leaked)} of the {len(corpus.split(split))} {split} utterances of {corpus.root} were training "
            f"utterances of this run (e.g. {leaked[0]}): the corpus was re-split after training")
    if split_from_corpus:
        logging.getLogger(__name__).warning("%s; measuring the corpus's %s split as asked (--split-from-corpus): "
                                            "these scores include training data", what, split)
        return
    raise CorpusError(f"{what}; evaluate on the split the run recorded by re-splitting back, or pass "
                      "--split-from-corpus to measure it anyway", corpus.root / "corpus.json")


def _in_model_range(aam, ids, V_hats) -> list[np.ndarray]:
    """Predictions ``[V̂_k (T_k, n_a)]`` clipped to the AAM's range as the renderer clips them
    (:func:`talkinghead.aam.model.clip_to_model_range`, with a warning naming the utterance and
    frames), so the metrics score the faces that would be rendered."""
    from talkinghead.aam.model import clip_to_model_range

    return [clip_to_model_range(v, aam, hint=f"predictions for utterance {uid}: a diverged network?")
            for uid, v in zip(ids, V_hats)]


def evaluate(model, aam, corpus, split: str = "test", baselines: bool = True, name: str | None = None,
             progress: bool = False, split_from_corpus: bool = False, sync: bool = True, oracles: bool = True,
             per_utterance: bool = False, chunking: tuple[int, int] | None = None) -> dict[str, dict]:
    """The metrics of Table 3 (:func:`talkinghead.evaluate.evaluate_predictions`) on ``split``.

    Returns ``{system name: metrics}`` for the network (named ``name`` or as in its
    metadata, e.g. ``"FBB-128"``) and, with ``baselines``, for two frame-wise lookups fitted on
    the training split: the (current phone, state) mean of V
    (:class:`~talkinghead.evaluate.PhoneMeanBaseline`) and the global mean of V.  A ``split``
    holding utterances the run trained on is refused unless ``split_from_corpus``
    (:func:`check_split`).

    With ``sync`` and recordings in the corpus, each row also holds the lip-sync measure
    (:func:`talkinghead.audio.lipsync.lip_sync_rows`: mouth opening of V̂ by Eq. 7 against the
    recording's MFCCs): ``sync_offset_ms`` and ``sync_confidence`` (medians over the split),
    ``sync_per_utterance`` ``{id: [offset ms, confidence]}``, the mean distance curve
    ``sync_curve`` over the lags ``sync_lags_ms``, and ``sync_recorded_offset_ms``, the offset of
    the recorded video's own V on the same utterances (a system in sync matches it).  A model
    trained on audio (``train --input audio|both``) is fed the features it was trained on.

    With ``oracles`` and a synthetic corpus that stores them, also the rows ``"oracle"`` and
    ``"oracle ±1 phone"`` (:func:`oracle_rows`; no lip-sync entries: they have no recording of
    their own).  ``per_utterance``: each row also carries the per-utterance sums of
    :func:`~talkinghead.evaluate.evaluate_predictions` (for the intervals of ``compare``).

    ``chunking``: ``(chunk, lookahead)`` frames to run the network latency-controlled with instead
    of its own setting (:meth:`talkinghead.nn.modelio.Model.with_chunking`), as ``talkinghead
    stream`` would run it; the row's name says so.  A :class:`NetworkError` for an HMM run.
    """
    from talkinghead.evaluate import PhoneMeanBaseline, evaluate_predictions

    model, aam = load_model(model), load_aam(aam)
    check_model_aam(model, aam)
    c = open_corpus(corpus)
    check_split(model, c, split, split_from_corpus)
    labels = label_settings_from_meta(model.meta, c.phone_set)
    ids, teL, teV = features(c, aam, split, labels, progress)
    if not teL:
        raise CorpusError(f"the {split} split is empty", c.root)
    name = name or ((model.meta or {}).get("pipeline") or {}).get("name") or "network"
    if chunking is not None:
        if not hasattr(model, "with_chunking"):
            raise NetworkError(f"{name} is not a network: only a network runs latency-controlled (chunk, lookahead)")
        model = model.with_chunking(*chunking)
        name = f"{name} (chunk {chunking[0]}, lookahead {chunking[1]})"
    teX = model_inputs(model, c, aam, split, progress)[1]
    preds = {name: _in_model_range(aam, ids, predict(model, teX))}
    if baselines:
        _, trL, trV = features(c, aam, "train", labels, progress)
        base = PhoneMeanBaseline().fit(trL, trV)
        preds["phone-state mean"] = base.predict(teL)
        preds["global mean"] = [np.tile(base.global_mean_, (len(v), 1)) for v in teV]
    rows = {n: evaluate_predictions(aam, P, teV, per_utterance=per_utterance) for n, P in preds.items()}
    if sync:
        _add_sync(rows, aam, preds, teV, [c[i] for i in ids], c.fps)
    if oracles:
        rows.update(oracle_rows(c, aam, split, teV, progress, per_utterance))
    return rows


def _add_sync(rows: dict, aam, preds: dict, teV, utterances, fps: float) -> None:
    """The lip-sync entries of :func:`evaluate`'s rows (nothing when no utterance has audio)."""
    from talkinghead.audio.lipsync import RECORDED, lip_sync_rows, utterance_mfccs

    if not any(getattr(u, "audio", None) is not None for u in utterances):
        return
    mfccs = utterance_mfccs(utterances, fps)
    sync = lip_sync_rows(aam, {RECORDED: teV, **preds}, utterances, fps, mfccs=mfccs)
    recorded = sync.pop(RECORDED, {}).get("sync_offset_ms")
    for n, s in sync.items():
        rows[n].update(s, sync_recorded_offset_ms=recorded)


def oracle_rows(corpus, aam, split: str, V: Sequence[np.ndarray], progress: bool = False,
                per_utterance: bool = False, chunking: tuple[int, int] | None = None) -> dict[str, dict]:
    """``{"oracle": metrics, "oracle ±1 phone": metrics}`` of the synthetic speaker's label-driven
    trajectories (:mod:`talkinghead.corpus.oracle`) on ``split`` against its targets ``V``
    (:func:`~talkinghead.system.features.features` order), each marked ``"oracle": True``; empty for
    a corpus without them."""
    from talkinghead.corpus.oracle import oracle_appearance, row_name
    from talkinghead.evaluate import evaluate_predictions

    c = open_corpus(corpus)
    got = oracle_appearance(c, load_aam(aam), c.split(split), progress=progress)
    return {row_name(n): {**evaluate_predictions(aam, Vo, list(V), per_utterance=per_utterance), "oracle": True}
            for n, Vo in got.items()}

