"""The system of Fan et al. (2015), Sections 2–5, wired end to end: one module per concern.

=====================================  ==========================================================
:mod:`~talkinghead.system.rundir`      the run directory: its files, :func:`load_run`, the check
                                       that a model and an AAM belong together
:mod:`~talkinghead.system.features`    the corpus, L ``(T, 3K+3)`` and V ``(T, n_a)`` of a split
                                       (Section 3), the AAM of a run built or reused
:mod:`~talkinghead.system.settings`    :class:`TrainSettings`: every training option, once
:mod:`~talkinghead.system.training`    :func:`train`: AAM, L/V, network with early stopping
                                       (Section 4), written to a run directory
:mod:`~talkinghead.system.synthesis`   :func:`predict`, :func:`synthesize` (text or alignment ->
                                       video, Section 2), :func:`render_comparison`
:mod:`~talkinghead.system.evaluation`  :func:`evaluate`: Table 3's metrics with frame-wise baselines
:mod:`~talkinghead.system.cli`         ``talkinghead train | synthesize | evaluate``
=====================================  ==========================================================

The system imports the stages below it (labels, aam, corpus, nn, render, evaluate) and nothing
above: the HMM baseline (:mod:`talkinghead.hmm`), the experiments, the report and the demo
(:mod:`talkinghead.demo`) are built on it (see DESIGN.md).
"""

from talkinghead.system.evaluation import evaluate, oracle_rows
from talkinghead.system.features import PAPER_AAM, build_or_load_aam, features, open_corpus
from talkinghead.system.rundir import label_settings_from_meta, load_run, register_model_reader
from talkinghead.system.settings import TrainSettings
from talkinghead.system.synthesis import (SynthesisResult, background_from_utterance, predict, render_comparison,
                                          synthesize, text_to_alignment)
from talkinghead.system.training import (TrainResult, make_optimizer, network_and_trainer, recipe_network_and_trainer,
                                         recipe_optimizer, settings_of_run, train)

__all__ = [
    "PAPER_AAM",
    "SynthesisResult",
    "TrainResult",
    "TrainSettings",
    "background_from_utterance",
    "build_or_load_aam",
    "evaluate",
    "oracle_rows",
    "features",
    "label_settings_from_meta",
    "load_run",
    "make_optimizer",
    "network_and_trainer",
    "open_corpus",
    "predict",
    "recipe_network_and_trainer",
    "recipe_optimizer",
    "register_model_reader",
    "render_comparison",
    "settings_of_run",
    "synthesize",
    "text_to_alignment",
    "train",
]
