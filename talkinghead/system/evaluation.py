"""Evaluation of the system: the metrics of Table 3 (Eqs. 16–19) on a corpus split, with baselines.

:func:`evaluate` scores a network or an HMM system (:func:`talkinghead.system.rundir.load_run`)
with :func:`talkinghead.evaluate.evaluate_predictions` and, beside it, two frame-wise lookups
fitted on the training split (:class:`~talkinghead.evaluate.PhoneMeanBaseline` and the global
mean of V).
"""

from __future__ import annotations

import numpy as np

from talkinghead.errors import CorpusError
from talkinghead.system.features import features, open_corpus
from talkinghead.system.rundir import check_model_aam, label_settings_from_meta, load_aam, load_model
from talkinghead.system.synthesis import predict

__all__ = ["check_split", "evaluate"]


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


def evaluate(model, aam, corpus, split: str = "test", baselines: bool = True, name: str | None = None,
             progress: bool = False, split_from_corpus: bool = False) -> dict[str, dict]:
    """The metrics of Table 3 (:func:`talkinghead.evaluate.evaluate_predictions`) on ``split``.

    Returns ``{system name: metrics}`` for the network (named ``name`` or as in its
    metadata, e.g. ``"FBB-128"``) and, with ``baselines``, for two frame-wise lookups fitted on
    the training split: the (current phone, state) mean of V
    (:class:`~talkinghead.evaluate.PhoneMeanBaseline`) and the global mean of V.  A ``split``
    holding utterances the run trained on is refused unless ``split_from_corpus``
    (:func:`check_split`).
    """
    from talkinghead.evaluate import PhoneMeanBaseline, evaluate_predictions

    model, aam = load_model(model), load_aam(aam)
    check_model_aam(model, aam)
    c = open_corpus(corpus)
    check_split(model, c, split, split_from_corpus)
    labels = label_settings_from_meta(model.meta, c.phone_set)
    _, teL, teV = features(c, aam, split, labels, progress)
    if not teL:
        raise CorpusError(f"the {split} split is empty", c.root)
    name = name or ((model.meta or {}).get("pipeline") or {}).get("name") or "network"
    rows = {name: evaluate_predictions(aam, predict(model, teL), teV)}
    if baselines:
        _, trL, trV = features(c, aam, "train", labels, progress)
        base = PhoneMeanBaseline().fit(trL, trV)
        rows["phone-state mean"] = evaluate_predictions(aam, base.predict(teL), teV)
        rows["global mean"] = evaluate_predictions(aam, [np.tile(base.global_mean_, (len(v), 1)) for v in teV], teV)
    return rows

