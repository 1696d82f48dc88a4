"""What the report shows, computed from a run: curves, trajectories, lip opening, key frames.

Each function turns arrays into one of the report's pictures (a :class:`~talkinghead.report.plots.LinePlot`
or an RGB image); none reads or writes files:

* :func:`history_plots` — the training and validation loss per epoch and the validation RMSE
  (``train/history.json`` of :class:`talkinghead.nn.train.Trainer`), the best epoch marked;
* :func:`trajectory_plots` — predicted against true trajectories ``v_d(t)`` of the first
  appearance dimensions (the network's targets, Section 3.2) and of the inner-lip opening;
* :func:`inner_lip_opening` — the mouth opening of the shapes reconstructed from V by Eq. 7: the
  mean gap of the three inner-lip pairs of the iBUG 68-point scheme, in pixels of the AAM's
  pose-normalised frame, the very measure of the lip-sync offset
  (:func:`talkinghead.audio.sync.mouth_opening_from_appearance`); :func:`landmark_lip_opening` is the
  same opening of the recorded landmarks (no AAM truncation);
* :func:`key_frame_strip` — a few frames of the utterance, each as a row recorded | AAM
  resynthesis of the true V | network | baseline, rendered into the recording itself as
  ``demo.mp4`` is (:func:`talkinghead.system.render_comparison`) and cropped to the face.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from talkinghead.audio.sync import INNER_LIP_PAIRS, mouth_opening, mouth_opening_from_appearance
from talkinghead.errors import AAMError, RenderError
from talkinghead.report.plots import LinePlot, Series

__all__ = ["LIP_POINTS", "TRUTH_COLOR", "history_plots", "inner_lip_opening", "key_frame_indices",
           "key_frame_strip", "landmark_lip_opening", "lip_positions", "trajectory_plots"]

#: The inner-lip points of the iBUG 68-point scheme, 0-based (60-67 but the corners 60 and 64 are
#: not in a pair): those of :data:`talkinghead.audio.sync.INNER_LIP_PAIRS`.
LIP_POINTS = tuple(sorted(p for pair in INNER_LIP_PAIRS for p in pair))
#: The colour of the true trajectory in every plot.
TRUTH_COLOR = "#000000"


# ----------------------------------------------------------------------------- training curves

def _column(history: Sequence[Mapping], key: str) -> np.ndarray:
    return np.array([np.nan if h.get(key) is None else float(h[key]) for h in history])


def history_plots(history: Sequence[Mapping]) -> list[LinePlot]:
    """Two plots from the per-epoch records ``[{"epoch", "train_loss", "val_loss", "val_rmse",
    "best"}, ...]``: the losses (SSE of Eq. 10 per frame, on z-scored targets) of the training and
    validation splits, and the validation RMSE in AAM units (the last only when it was measured).
    The best epoch (the weights kept) is a dotted vertical line."""
    if not history:
        return []
    ep = _column(history, "epoch")
    best = [float(h["epoch"]) for h in history if h.get("best")]
    vlines = best[-1:]
    loss = [Series(_column(history, "train_loss"), ep, "training")]
    val = _column(history, "val_loss")
    if np.isfinite(val).any():
        loss.append(Series(val, ep, "validation"))
    mark = f"; dotted: the best epoch ({int(vlines[0])}), whose weights are kept" if vlines else ""
    plots = [LinePlot(loss, "loss per frame (Eq. 10, z-scored targets)", "epoch", "loss", vlines, integer_x=True,
                      caption="training and validation loss: the SSE of Eq. 10 per frame, on targets z-scored by "
                              "the training statistics" + mark)]
    rmse = _column(history, "val_rmse")
    if np.isfinite(rmse).any():
        plots.append(LinePlot([Series(rmse, ep, "validation", color="#ff7f0e")],
                              "validation RMSE of V (AAM units)", "epoch", "RMSE", vlines, integer_x=True,
                              caption="RMSE of the appearance vectors of the validation split, in AAM units" + mark))
    return plots


# ----------------------------------------------------------------------------- lip opening

def lip_positions(aam) -> tuple[int, ...]:
    """Where :data:`LIP_POINTS` sit among the AAM's modelled points ``model_indices_``.

    An AAM whose scheme is not the 68-point one, or that does not model all the inner-lip points,
    is an :class:`AAMError` (the report then leaves the lip plot out)."""
    scheme = aam.scheme_
    if scheme.n_points != 68:
        raise AAMError(f"the inner-lip opening needs the 68-point scheme; the AAM uses {scheme.name!r}")
    idx = [int(i) for i in aam.model_indices_]
    missing = [p for p in LIP_POINTS if p not in idx]
    if missing:
        raise AAMError(f"the AAM does not model landmark(s) {missing} of the inner lips")
    return tuple(idx.index(p) for p in LIP_POINTS)


def inner_lip_opening(aam, V: np.ndarray) -> np.ndarray:
    """``V (T, n_a)`` -> ``(T,)``: the mouth opening of the shapes ``s = s̄ + P_s W_s⁻¹ Q_s v``
    (Eq. 7) in the AAM's normalised frame (pixels; ~0 = closed lips), as the lip-sync measure
    computes it (:func:`talkinghead.audio.sync.mouth_opening_from_appearance`)."""
    lip_positions(aam)
    return mouth_opening_from_appearance(aam, V)


def landmark_lip_opening(aam, landmarks: np.ndarray) -> np.ndarray:
    """Recorded landmarks ``(T, 68, 2)`` -> ``(T,)``: the same opening as :func:`inner_lip_opening`
    after the AAM's pose normalisation (:meth:`talkinghead.aam.AAM.normalised_shape`)."""
    lip_positions(aam)
    shapes = np.stack([aam.normalised_shape(f) for f in np.asarray(landmarks, np.float64)])
    return mouth_opening(shapes, aam.model_indices_)


# ----------------------------------------------------------------------------- lip sync

def sync_plot(rows: Mapping[str, Mapping]) -> LinePlot | None:
    """The offset curve of each system (``sync_curve`` over ``sync_lags_ms`` of
    :func:`talkinghead.system.evaluate`'s rows): mean distance 1 − r over the test utterances
    at each lag of the video against the audio; the offset is the lag of the minimum, and the
    recorded video's offset is the dotted line.  None when no row has a curve."""
    have = {n: r for n, r in rows.items() if r.get("sync_curve")}
    if not have:
        return None
    series = [Series(np.asarray(r["sync_curve"], float), np.asarray(r["sync_lags_ms"], float),
                     f"{n} ({r['sync_offset_ms']:+.0f} ms)") for n, r in have.items()]
    rec = next(iter(have.values())).get("sync_recorded_offset_ms")
    return LinePlot(series, "lip sync: distance over the video's lag", "video lag against the audio (ms)",
                    "1 − r (mean over utterances)", () if rec is None else (float(rec),),
                    caption="Lip sync of each system: mean distance 1 − r between the mouth opening of V "
                            "(Eq. 7) and the audio's MFCCs (canonical correlation) at each lag; the offset in the "
                            "legend is the median over the utterances of each one's best lag (positive: the video "
                            "lags the audio)" + ("" if rec is None else "; dotted: the recorded video's offset"))


# ----------------------------------------------------------------------------- trajectories

def trajectory_plots(truth: np.ndarray, systems: Mapping[str, np.ndarray], fps: float, dims: int = 3,
                     lip: Mapping[str, np.ndarray] | None = None, vlines: Sequence[float] = (),
                     truth_label: str = "true (AAM projection)") -> list[LinePlot]:
    """Plots of ``truth (T, n_a)`` against each system's ``V̂ (T, n_a)``: one per appearance
    dimension ``d < dims``, then (with ``lip``: ``{"truth": (T,), "landmarks": (T,) or absent,
    system: (T,), ...}``) the inner-lip opening.  Time in seconds (``fps``); the truth is black,
    a system whose name contains "mean" is dashed."""
    truth = np.asarray(truth, np.float64)
    T = len(truth)
    t = np.arange(T) / float(fps)
    for name, V in systems.items():
        if np.shape(V) != truth.shape:
            raise RenderError(f"{name}: predictions of shape {np.shape(V)} for a truth of shape {truth.shape}")

    def lines(true_y, per_system, extra=()):
        out = [Series(true_y, t, truth_label, TRUTH_COLOR, width=2.0), *extra]
        for name, y in per_system.items():
            out.append(Series(y, t, name, style="dashed" if "mean" in name.lower() else "solid"))
        return out

    plots = []
    for d in range(min(int(dims), truth.shape[1])):
        plots.append(LinePlot(lines(truth[:, d], {n: np.asarray(V)[:, d] for n, V in systems.items()}),
                              f"appearance dimension {d + 1}", "time (s)", f"v{d + 1} (AAM units)", vlines,
                              caption=f"appearance dimension {d + 1} (mode {d + 1} of the combined AAM, largest "
                                      f"variance first): {truth_label} against {', '.join(systems)}"))
    if lip is not None:
        extra = []
        if lip.get("landmarks") is not None:
            extra.append(Series(lip["landmarks"], t, "recorded landmarks", "#7f7f7f", "dotted", 1.4))
        per = {n: lip[n] for n in systems if n in lip}
        plots.append(LinePlot(lines(lip["truth"], per, extra), "inner-lip opening (Eq. 7 shapes)",
                              "time (s)", "opening (px, normalised frame)", vlines,
                              caption="inner-lip opening of the shapes reconstructed from V by Eq. 7: the mean gap "
                                      "of the inner-lip pairs 61-67, 62-66, 63-65 (0-based), the lip-sync measure's "
                                      "(pixels of the AAM's pose-normalised frame; about 0 = closed lips)"))
    return plots


# ----------------------------------------------------------------------------- key frames

def key_frame_indices(n_frames: int, k: int = 4, edge: float = 0.15) -> np.ndarray:
    """``k`` frame indices spread evenly over ``[edge, 1 − edge]`` of an utterance of ``n_frames``
    (away from the leading and trailing silence); fewer when the utterance is shorter than ``k``."""
    if n_frames < 1:
        raise RenderError("an utterance without frames has no key frames")
    pos = np.linspace(edge, 1.0 - edge, max(int(k), 1)) * (n_frames - 1)
    return np.unique(np.round(pos).astype(int))


def key_frame_strip(aam, background, systems: Mapping[str, np.ndarray], indices: Sequence[int], fps: float,
                    blend: str = "feather", height: int = 150, recorded: str = "recorded") -> np.ndarray:
    """One RGB image: for each frame index ``t`` a row ``recorded | system 1 | system 2 | ...``,
    each system's ``V[t]`` rendered into background frame ``t`` (a
    :class:`talkinghead.render.Background` of the utterance itself, so pose and upper face are the
    recording's), all panels of a row cropped to the face box of that frame and scaled to ``height``."""
    from talkinghead.render import Compositor, Renderer
    from talkinghead.render.figures import face_crop, frame_grid

    renderers = {}
    for name, V in systems.items():
        if len(V) != background.n_frames:
            raise RenderError(f"{name}: {len(V)} frames of parameters for a background of {background.n_frames}")
        renderers[name] = Renderer(aam, background, Compositor(blend), selection="segment")
    rows, captions = [], []
    for t in indices:
        t = int(t)
        pts = background.landmarks[t]
        row = [face_crop(background.frames[t], pts, 0.2)]
        for name, r in renderers.items():
            b = int(r.indices(background.n_frames)[t])
            row.append(face_crop(r.render_frame(np.asarray(systems[name], np.float64)[t], b), pts, 0.2))
        rows.append(row)
        captions.append(f"{t / fps:.2f}s")
    return frame_grid(rows, captions, [recorded, *systems], height=height)
