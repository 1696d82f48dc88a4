"""Put a run's report together: load the run, compute what the page shows, write ``report.html``.

:func:`make_page` gathers the report of a training run directory (:func:`talkinghead.system.train`)
on a corpus into a :class:`~talkinghead.report.page.ReportPage`; :func:`write_report` renders it
and writes the HTML atomically (:func:`talkinghead.fileio.atomic_write`).

The systems compared on the test utterance are the ones of ``demo.mp4``: the AAM resynthesis of
the true V (the AAM projection of the recorded frames: the network's target), the network, any
further runs given on the same AAM (another network, the HMM baseline: :func:`load_systems`), and
the frame-wise (current phone, state) mean of V fitted on the training split
(:class:`talkinghead.evaluate.PhoneMeanBaseline`).
"""

from __future__ import annotations

import datetime
import json
import logging
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from talkinghead import __version__
from talkinghead.errors import AAMError, CorpusError, FileFormatError
from talkinghead.fileio import atomic_write
from talkinghead.report import content, plots
from talkinghead.report.page import Figure, ReportPage, Video, render_page

log = logging.getLogger(__name__)

__all__ = ["DEFAULT_VIDEOS", "load_systems", "make_page", "pick_utterance", "read_metrics", "write_report"]

#: Videos linked when they lie beside the report (``talkinghead demo`` writes them), with captions.
DEFAULT_VIDEOS = {
    "demo.mp4": "a held-out utterance side by side: recorded | AAM resynthesis | each system | baseline, with its audio",
    "tts.mp4": "text through Festival TTS, the network and the renderer, with the TTS audio",
}
BASELINE = "phone-state mean"
RESYNTHESIS = "AAM resynthesis (true V)"
PLOT_SIZE = (600, 330)


def read_metrics(path) -> dict:
    """The ``{system: {metric: value}}`` JSON of ``talkinghead evaluate -o`` / ``demo``'s ``metrics.json``."""
    path = Path(path)
    try:
        rows = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"not JSON ({exc.msg})", path, exc.lineno) from None
    if not isinstance(rows, dict) or not all(isinstance(r, dict) for r in rows.values()):
        raise FileFormatError("expected {system: {metric: value}} (talkinghead evaluate -o)", path)
    for system, row in rows.items():
        for metric, value in row.items():
            if not _number_or_none(value):
                raise FileFormatError(f"system {system!r}: metric {metric!r} is {value!r}, not a number", path)
    return rows


def _number_or_none(value) -> bool:
    """A metric or history value the report can show: a finite or infinite number, a bool, or None."""
    return value is None or isinstance(value, (int, float))


def pick_utterance(corpus, split: str = "test", utterance: str | None = None):
    """The utterance the report (and ``demo.mp4``) shows: ``utterance`` by id, else the longest of
    ``split`` (the validation split, then any, when it is empty)."""
    if utterance is not None:
        if utterance not in {u.id for u in corpus}:
            raise CorpusError(f"the corpus has no utterance {utterance!r}", corpus.root)
        return corpus[utterance]
    pool = corpus.split(split) or corpus.split("valid") or list(corpus)
    return max(pool, key=lambda u: u.n_frames)


def _history(run_dir: Path) -> list:
    path = run_dir / "train" / "history.json"
    if not path.exists():
        log.warning("%s: no training history; the report shows no curves", path)
        return []
    try:
        hist = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"not JSON ({exc.msg})", path, exc.lineno) from None
    if not isinstance(hist, list) or not all(isinstance(h, dict) and "epoch" in h for h in hist):
        raise FileFormatError("expected a list of per-epoch records with an 'epoch' entry", path)
    for k, rec in enumerate(hist):
        bad = next(((key, v) for key, v in rec.items() if not _number_or_none(v)), None)
        if bad is not None:
            raise FileFormatError(f"record {k} (epoch {rec.get('epoch')!r}): {bad[0]!r} is {bad[1]!r}, not a number",
                                  path)
    return hist


def _videos(videos, page_dir: Path) -> list[Video]:
    """``[Video]`` of the given paths (or ``(path, caption)`` pairs), relative to the page; with
    ``videos=None`` the :data:`DEFAULT_VIDEOS` that exist beside the page."""
    if videos is None:
        videos = [(page_dir / name, cap) for name, cap in DEFAULT_VIDEOS.items() if (page_dir / name).is_file()]
    out = []
    for v in videos:
        path, cap = (v if isinstance(v, tuple) else (v, DEFAULT_VIDEOS.get(Path(v).name, "")))
        path = Path(path)
        if not path.is_file():
            raise FileFormatError("no such video", path)
        rel = os.path.relpath(path.resolve(), page_dir.resolve())
        out.append(Video(Path(rel).as_posix(), cap, _poster(path)))
    return out


def _poster(path: Path, at: float = 0.3, width: int = 960):
    """A still of the video ``path`` (the frame ``at`` of the way in, at most ``width`` pixels wide),
    or None when it cannot be decoded (the page then shows the browser's own first frame)."""
    import cv2

    from talkinghead.errors import TalkingHeadError
    from talkinghead.video import iter_frames, video_info

    try:
        n = video_info(path, count_frames=False).n_frames
        frame = None
        for k, frame in enumerate(iter_frames(path)):
            if k >= int(at * max(n - 1, 0)):
                break
    except (TalkingHeadError, OSError) as exc:
        log.warning("%s: no poster (%s)", path, exc)
        return None
    if frame is None:
        return None
    if frame.shape[1] > width:
        frame = cv2.resize(frame, (width, round(frame.shape[0] * width / frame.shape[1])), interpolation=cv2.INTER_AREA)
    return frame


def load_systems(run_dir, others: Sequence = ()) -> tuple[object, dict]:
    """``(aam, {name: model})`` of the run ``run_dir`` and of each run in ``others`` (any run
    :func:`talkinghead.system.load_run` reads: a network, or an HMM system once that exists),
    all on the same AAM (the first run's; another is an :class:`AAMError`).  Names come from the
    models' metadata (``pipeline.name``), made unique with the run directory's name."""
    import talkinghead.hmm.model  # noqa: F401  (registers the reader of hmm.npz runs with load_run)
    from talkinghead.corpus.features import aam_fingerprint
    from talkinghead.system import load_run

    model, aam = load_run(run_dir)
    systems = {_system_name(model, run_dir): model}
    for other in others:
        m, a = load_run(other)
        if aam_fingerprint(a) != aam_fingerprint(aam):
            raise AAMError(f"{other} uses another AAM than {run_dir}: the systems of one report share one AAM")
        name = _system_name(m, other)
        systems[name if name not in systems else f"{name} ({Path(other).name})"] = m
    return aam, systems


def _system_name(model, run_dir) -> str:
    return ((model.meta or {}).get("pipeline") or {}).get("name") or Path(run_dir).name


def _metric_rows(metrics, models: dict, aam, corpus, split: str, progress: bool) -> dict:
    """The table's rows: given (``{system: row}`` or a JSON file of them) or evaluated now
    (the first system with the frame-wise baselines, the others alone)."""
    from talkinghead.system import evaluate

    if isinstance(metrics, (str, Path)):
        return read_metrics(metrics)
    if metrics is not None:
        return {k: dict(v) for k, v in metrics.items()}
    (first, model), *rest = models.items()
    rows = evaluate(model, aam, corpus, split, name=first, progress=progress)
    base = {k: rows.pop(k) for k in list(rows) if k != first}
    for name, m in rest:
        rows.update(evaluate(m, aam, corpus, split, baselines=False, name=name, progress=progress))
    return {**rows, **base}


def _predictions(models: dict, aam, corpus, u) -> tuple[np.ndarray, dict]:
    """``(V (T, n_a), {system: V̂ (T, n_a)})`` for utterance ``u``: the true V, each model's
    prediction and the frame-wise baseline fitted on the training split."""
    from talkinghead.evaluate import PhoneMeanBaseline
    from talkinghead.system import features, label_settings_from_meta, predict

    first = next(iter(models.values()))
    labels = label_settings_from_meta(first.meta, corpus.phone_set)
    _, (L,), (V,) = features(corpus, aam, [u], labels)
    _, trL, trV = features(corpus, aam, "train", labels)
    from talkinghead.audio.inputs import input_settings
    from talkinghead.system.features import model_inputs

    systems = {}
    for name, m in models.items():
        lab = label_settings_from_meta(m.meta, corpus.phone_set)
        if input_settings(getattr(m, "meta", None))[0] != "labels":     # a model reading the audio too
            systems[name] = predict(m, model_inputs(m, corpus, aam, [u])[1])[0]
            continue
        systems[name] = predict(m, [L if lab == labels else features(corpus, aam, [u], lab)[1][0]])[0]
    systems[BASELINE] = PhoneMeanBaseline().fit(trL, trV).predict([L])[0]
    return V, systems


def _lip_openings(aam, V, systems: dict, u, notes: list) -> dict | None:
    """``{"truth", "landmarks", system...: (T,)}`` inner-lip openings, or None (with a note) when
    the AAM's scheme has no inner lips."""
    try:
        lip = {"truth": content.inner_lip_opening(aam, V),
               **{n: content.inner_lip_opening(aam, S) for n, S in systems.items()}}
        lip["landmarks"] = content.landmark_lip_opening(aam, u.load_landmarks()[:u.n_frames])
    except AAMError as exc:
        notes.append(f"no inner-lip plot: {exc}")
        return None
    return lip


def _facts(run_dir: Path, corpus, aam, models: dict, u) -> list[tuple[str, str]]:
    facts = [("run", str(run_dir.resolve())),
             ("corpus", f"{Path(corpus.root).resolve()} ({len(corpus)} utterances, {corpus.n_frames:,} frames at "
                        f"{corpus.fps:g} fps)"),
             ("split", ", ".join(f"{k} {len(corpus.split(k))}" for k in ("train", "valid", "test"))),
             ("AAM", f"{aam.n_shape_} shape, {aam.n_texture_} texture, {aam.n_appearance_} appearance components")]
    for name, m in models.items():
        tr = (m.meta or {}).get("training") or {}
        how = (f": best epoch {tr['best_epoch']} of {tr['n_epochs']}" + (", stopped early" if tr.get("stopped_early")
                                                                        else "")) if "best_epoch" in tr else ""
        facts.append(("system", name + how))
    facts.append(("test utterance", f"{u.id} ({u.n_frames} frames, {u.n_frames / corpus.fps:.2f} s)"))
    return facts


def make_page(run_dir, corpus=None, metrics=None, split: str = "test", utterance: str | None = None,
              videos: Sequence | None = (), page_dir=None, backend: str = "auto", dims: int = 3,
              n_key_frames: int = 4, others: Sequence = (), progress: bool = False) -> ReportPage:
    """The :class:`ReportPage` of training run ``run_dir`` on ``corpus`` (path or opened; default the
    run's training corpus).

    ``metrics``: rows ``{system: {metric: value}}``, a JSON file of them, or None (computed now by
    :func:`talkinghead.system.evaluate` on ``split``).  ``utterance``: the test utterance shown
    (default :func:`pick_utterance`).  ``videos``: paths to link (relative to ``page_dir``), or None
    for the :data:`DEFAULT_VIDEOS` found in ``page_dir``.  ``backend``: ``auto`` / ``matplotlib`` /
    ``opencv`` (:mod:`talkinghead.report.plots`).  ``dims``: appearance dimensions plotted;
    ``n_key_frames``: rows of the key-frame strip.  ``others``: more run directories on the same
    AAM, shown as further systems (:func:`load_systems`).
    """
    from talkinghead.system import background_from_utterance, open_corpus

    run_dir = Path(run_dir)
    page_dir = Path(page_dir) if page_dir is not None else run_dir
    backend = plots.resolve_backend(backend)
    linked = _videos(videos, page_dir)  # a missing video fails before any work
    aam, models = load_systems(run_dir, others)
    name = next(iter(models))
    if corpus is None:
        corpus = ((models[name].meta or {}).get("pipeline") or {}).get("corpus")
        if not corpus or not Path(corpus).exists():
            raise FileFormatError("the run does not name an existing corpus: give the corpus (--corpus)", run_dir)
    c = open_corpus(corpus)
    u = pick_utterance(c, split, utterance)
    rows = _metric_rows(metrics, models, aam, c, split, progress)

    def figure(p):
        return Figure(plots.draw(p, PLOT_SIZE, backend), p.caption or p.title)

    curves = [figure(p) for p in content.history_plots(_history(run_dir))]
    V, systems = _predictions(models, aam, c, u)
    keys = content.key_frame_indices(u.n_frames, n_key_frames)
    notes: list[str] = []
    lip = _lip_openings(aam, V, systems, u, notes)
    traj = [figure(p) for p in content.trajectory_plots(V, systems, c.fps, dims, lip, [k / c.fps for k in keys])]
    bg = background_from_utterance(u, c.fps, aam.scheme_.name)
    sync_plot = content.sync_plot(rows)
    strip = content.key_frame_strip(aam, bg, {"resynthesis": V, **systems}, keys, c.fps, height=200)
    key_fig = Figure(strip, f"utterance {u.id}, frames {', '.join(str(int(k)) for k in keys)} (the dotted lines in "
                            f"the plots above), one row each: {' | '.join(['recorded', RESYNTHESIS, *systems])}, "
                            "each rendered into the recorded frame and cropped to the face")

    n_frames = next((r.get("n_frames") for r in rows.values() if r.get("n_frames")), None)
    n_utts = next((r.get("n_utterances") for r in rows.values() if r.get("n_utterances")), None)
    metrics_note = f"{split} split" + (f", {n_utts} utterances" if n_utts else "") + \
        (f", {n_frames:,} frames" if isinstance(n_frames, int) else "")
    traj_note = (f"Utterance {u.id}. True V is the AAM projection of the recorded frames (the network's target); "
                 f"the first {min(dims, aam.n_appearance_)} of {aam.n_appearance_} appearance dimensions, then the "
                 "inner-lip opening (the mean gap of the three inner-lip pairs, as the lip-sync measure has it) of the "
                 "shapes reconstructed from V by Eq. 7 (and of the recorded "
                 "landmarks, pose-normalised). Dotted vertical lines: the key frames below.")
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return ReportPage(
        title=f"talkinghead report: {name}", facts=_facts(run_dir, c, aam, models, u), metrics=rows,
        metrics_note=metrics_note, curves=curves, sync=None if sync_plot is None else figure(sync_plot),
        trajectories=traj, trajectory_note=traj_note, key_frames=key_fig,
        videos=linked, notes=notes, footer=f"talkinghead {__version__}; plots drawn by {backend}; written {stamp}.")


def write_report(out, run_dir, corpus=None, metrics=None, split: str = "test", utterance: str | None = None,
                 videos: Sequence | None = None, backend: str = "auto", dims: int = 3, n_key_frames: int = 4,
                 others: Sequence = (), progress: bool = False) -> Path:
    """Write the report of ``run_dir`` to ``out`` (an ``.html`` file; images inlined, videos linked
    relative to it; see :func:`make_page`, whose ``page_dir`` is ``out``'s directory).  Returns ``out``."""
    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise FileFormatError("the report is an HTML file: give a name ending in .html", out)
    page = make_page(run_dir, corpus, metrics, split, utterance, videos, out.parent, backend, dims, n_key_frames,
                     others, progress)
    text = render_page(page)
    with atomic_write(out, "wb") as fh:
        fh.write(text.encode("utf-8"))
    log.info("wrote %s (%d kB)", out, len(text) // 1024)
    return out
