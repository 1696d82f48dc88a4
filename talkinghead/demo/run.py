"""``talkinghead demo``: the paper's system end to end on the built-in synthetic speaker.

The demo sits above everything it shows: the corpus of the built-in speaker
(:mod:`talkinghead.corpus`), the system (:mod:`talkinghead.system`: AAM, L/V, training,
evaluation, synthesis), the HMM baseline (:mod:`talkinghead.hmm.run`) and the report
(:mod:`talkinghead.report`).  Nothing below imports it.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

from talkinghead.fileio import write_json
from talkinghead.outputs import locks_directory
from talkinghead.system import (evaluate, features, label_settings_from_meta, load_run, open_corpus, predict,
                                render_comparison, synthesize, text_to_alignment, train)
from talkinghead.system.rundir import output_dir
from talkinghead.system.settings import TrainSettings

log = logging.getLogger(__name__)

__all__ = ["DEMO_TEXT", "DEMO_TRAIN", "QUICK_TRAIN", "DemoSettings", "demo"]

#: The sentence of the text-driven demo (``tts.mp4``).
DEMO_TEXT = "Hello. I am a talking head, driven by a deep bidirectional long short-term memory network."


#: The demo's training settings: :class:`~talkinghead.system.settings.TrainSettings` with 40
#: epochs and a smaller AAM from 1,000 frames, kept by energy (99 % shape, 95 % texture, 95 %
#: appearance: the built-in speaker's lower face has few degrees of freedom, docs/guide.md §4).
DEMO_TRAIN = TrainSettings(epochs=40, aam_sample=1000, n_shape=0.99, n_texture=0.95, n_appearance=0.95)
#: ``--quick``: FBB-16, 3 epochs, patience 3, an AAM of 300 frames with 10 texture components.
QUICK_TRAIN = DEMO_TRAIN.replace(epochs=3, patience=3, n_hidden=16, aam_sample=300, n_texture=10, n_appearance=0.98)


@dataclass(frozen=True)
class DemoSettings:
    """What ``talkinghead demo`` makes: the corpus (``utterances`` ARCTIC prompts of the built-in
    speaker, with Festival audio when ``festival`` — ``"auto"``: when installed), the network
    (``train``, a :class:`~talkinghead.system.settings.TrainSettings`, default
    :data:`DEMO_TRAIN`; its ``seed`` also seeds the corpus and its split), the HMM baseline
    (``hmm_context`` / ``hmm_training``, then ``hmm_mge_epochs`` MGE epochs; None: no HMM) and
    ``tts.mp4`` (``text``).  Defaults: a few
    minutes on 2 CPU cores (see docs/guide.md); :meth:`quick` is a smoke-test size.
    :meth:`replace` takes the fields of both classes by name."""

    utterances: int = 60
    train: TrainSettings = DEMO_TRAIN
    festival: object = "auto"
    text: str | None = DEMO_TEXT
    jobs: int | None = None
    preset: str | None = None
    hmm_mge_epochs: int | None = 10
    #: The baseline's contexts and ML training: the strongest that keeps the demo within its budget
    #: (tree-clustered triphone states, Baum–Welch, then MGE; docs/hmm.md gives the costs).
    hmm_context: str = "tree"
    hmm_training: str = "baum-welch"

    #: The demo's learning rate of each recipe when ``train.lr`` is None (None: the recipe's own).
    DEMO_LR = {"fast": 2e-3, "paper": None}

    @property
    def seed(self) -> int:
        """The seed of the corpus, its split, the AAM sample and the training (``train.seed``)."""
        return self.train.seed

    def train_settings(self) -> TrainSettings:
        """The settings the demo trains with: ``train``, with the fast recipe's Adam at lr 2e-3
        (:data:`DEMO_LR`) when no ``lr`` is given."""
        lr = self.train.lr if self.train.lr is not None else self.DEMO_LR.get(self.train.recipe)
        return self.train.replace(lr=lr)

    def replace(self, **changes) -> "DemoSettings":
        """A copy with ``changes``: fields of :class:`DemoSettings` and of
        :class:`~talkinghead.system.settings.TrainSettings` (``epochs=2``) by name."""
        train = {k: changes.pop(k) for k in list(changes) if k in TrainSettings.field_names()}
        base = changes.pop("train", self.train)
        return dataclasses.replace(self, train=base.replace(**train), **changes)

    @classmethod
    def quick(cls, **changes) -> "DemoSettings":
        """Smoke-test sizes (12 utterances, :data:`QUICK_TRAIN`, one MGE epoch), with ``changes``."""
        return cls(utterances=12, train=QUICK_TRAIN, hmm_mge_epochs=1).replace(**changes)


@locks_directory("out_dir", "demo")
def demo(out_dir, settings: DemoSettings | None = None, progress: bool = True) -> dict:
    """``talkinghead demo``: the paper's system end to end on the built-in synthetic speaker.

    In ``out_dir``: ``corpus/`` (the first ``utterances`` ARCTIC prompts spoken by the synthetic
    speaker, with Festival audio when installed), ``run/`` (AAM on the training split, FBB
    network, :func:`train`), ``hmm/`` (the HMM baseline of Section 5.3 on the same AAM and labels,
    :func:`talkinghead.hmm.run.train_baseline`, unless ``hmm_mge_epochs`` is None),
    ``metrics.json`` (test split, network vs HMM and frame-wise baselines), ``demo.mp4`` (a
    held-out test utterance: recorded | AAM resynthesis | network | HMM | baseline, with its
    audio), ``tts.mp4`` (:data:`DEMO_TEXT` spoken by Festival, when installed), ``report.html``
    (:mod:`talkinghead.report`: metrics beside the paper's, curves, trajectories, key frames,
    links to the videos) and ``demo.json`` (settings, timings, metrics).  Each stage reuses what
    an earlier run left.  Returns the content of ``demo.json``.
    """
    from talkinghead.corpus.build import synthesize_corpus
    from talkinghead.corpus.presets import speaker_options
    from talkinghead.evaluate import PhoneMeanBaseline
    from talkinghead.labels import festival_available
    from talkinghead.report import write_report

    s = settings or DemoSettings()
    out = output_dir(out_dir)
    timings: dict[str, float] = {}
    use_festival = festival_available() if s.festival == "auto" else bool(s.festival)
    spoken = None
    if s.text and use_festival:  # the text of tts.mp4 fails now, not after all the training
        spoken = text_to_alignment(s.text, "festival")
    elif s.text and settings is not None and s.text != DEMO_TEXT:
        log.warning("no tts.mp4 without Festival: the text is not used")

    t = time.perf_counter()
    corpus_dir = out / "corpus"
    # resumes an interrupted corpus stage, reuses a finished one, replaces one with other settings
    synthesize_corpus(corpus_dir, n_utterances=s.utterances, seed=s.seed, use_festival=use_festival,
                      jobs=s.jobs, resume=True, overwrite=True, progress=progress,
                      speech=speaker_options(s.preset))
    c = open_corpus(corpus_dir)
    timings["corpus"] = time.perf_counter() - t

    t = time.perf_counter()
    res = train(c, out / "run", s.train_settings(), overwrite=True, progress=progress)
    timings["aam_features_train"] = time.perf_counter() - t

    t = time.perf_counter()
    model, aam = load_run(res.out_dir)
    rows = evaluate(model, aam, c, "test", name=res.name, progress=progress)
    timings["evaluate"] = time.perf_counter() - t
    hmm = None
    if s.hmm_mge_epochs is not None:  # the HMM baseline on the network's AAM and labels
        from talkinghead.hmm.run import train_baseline

        t = time.perf_counter()
        hres = train_baseline(c, out / "hmm", like=res.out_dir, mge_epochs=s.hmm_mge_epochs, overwrite=True,
                              progress=progress, context=s.hmm_context, training=s.hmm_training)
        hmm, _ = load_run(hres.out_dir)
        rows = {res.name: rows.pop(res.name),
                **evaluate(hmm, aam, c, "test", baselines=False, name=hres.name, progress=progress, oracles=False),
                **rows}
        timings["hmm_train_evaluate"] = time.perf_counter() - t
    write_json(out / "metrics.json", rows)

    t = time.perf_counter()
    labels = label_settings_from_meta(model.meta, c.phone_set)
    test = c.split("test") or c.split("valid")
    u = max(test, key=lambda x: x.n_frames)
    _, (L,), (V,) = features(c, aam, [u], labels)
    _, trL, trV = features(c, aam, "train", labels)
    base = PhoneMeanBaseline().fit(trL, trV)
    systems = {"AAM (true V)": V, res.name: predict(model, [L])[0]}
    if hmm is not None:
        systems[hres.name] = predict(hmm, [L])[0]
    systems["phone-state mean"] = base.predict([L])[0]
    n_demo = render_comparison(aam, u, systems, out / "demo.mp4", fps=c.fps, progress=progress)
    timings["render_demo"] = time.perf_counter() - t

    tts_info = None
    if spoken is not None:
        t = time.perf_counter()
        bg_utt = max(c.split("train"), key=lambda x: x.n_frames)
        r = synthesize(model, aam, spoken[0], bg_utt, out / "tts.mp4", audio=spoken[1], progress=progress)
        tts_info = {"path": "tts.mp4", "text": s.text, "n_frames": r.n_frames, "background": bg_utt.id}
        timings["render_tts"] = time.perf_counter() - t
    t = time.perf_counter()
    videos = [(out / "demo.mp4", f"held-out utterance {u.id}: {' | '.join(['recorded', *systems])}, with its audio")]
    if tts_info:
        videos.append((out / "tts.mp4", f"\u201c{s.text}\u201d: Festival TTS -> {res.name} -> rendered into {bg_utt.id}"))
    write_report(out / "report.html", res.out_dir, c, metrics=rows, utterance=u.id, videos=videos,
                 others=[hres.out_dir] if hmm is not None else [], progress=progress)
    timings["report"] = time.perf_counter() - t
    timings["total"] = sum(timings.values())
    summary = {
        "settings": dataclasses.asdict(s),
        "festival": use_festival,
        "corpus": {"utterances": len(c), "frames": c.n_frames,
                   "split": {k: len(c.split(k)) for k in ("train", "valid", "test")}},
        "aam": {"n_shape": aam.n_shape_, "n_texture": aam.n_texture_, "n_appearance": aam.n_appearance_},
        "training": {"name": res.name, "best_epoch": res.best_epoch, "n_epochs": res.n_epochs,
                     "stopped_early": res.stopped_early, "n_params": res.n_params, "recipe": res.recipe},
        "hmm": None if hmm is None else {"name": hres.name, "n_models": hres.n_models, "mge_before": hres.mge_before,
                                         "mge_after": hres.mge_after, "seconds": hres.seconds},
        "metrics": rows,
        "demo_video": {"path": "demo.mp4", "utterance": u.id, "n_frames": n_demo, "panels": ["recorded", *systems]},
        "tts_video": tts_info,
        "report": "report.html",
        "timings_s": {k: round(v, 2) for k, v in timings.items()},
    }
    write_json(out / "demo.json", summary)
    return summary
