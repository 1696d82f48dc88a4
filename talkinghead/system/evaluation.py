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

__all__ = ["evaluate"]


def evaluate(model, aam, corpus, split: str = "test", baselines: bool = True, name: str | None = None,
             progress: bool = False) -> dict[str, dict]:
    """The metrics of Table 3 (:func:`talkinghead.evaluate.evaluate_predictions`) on ``split``.

    Returns ``{system name: metrics}`` for the network (named ``name`` or as in its
    metadata, e.g. ``"FBB-128"``) and, with ``baselines``, for two frame-wise lookups fitted on
    the training split: the (current phone, state) mean of V
    (:class:`~talkinghead.evaluate.PhoneMeanBaseline`) and the global mean of V.
    """
    from talkinghead.evaluate import PhoneMeanBaseline, evaluate_predictions

    model, aam = load_model(model), load_aam(aam)
    check_model_aam(model, aam)
    c = open_corpus(corpus)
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

