"""A real voice through the speech-driven and the label-driven networks: do the predicted lips
follow the real speaker's?

Usage::

    python examples/real_data/real_voice.py GRID_DIR --audio-run RUN [--audio-run RUN2 ...] [--labels-run RUN] [-o OUT.json]

GRID_DIR holds GRID clips (``<name>.mpg``, 25 fps, the speaker's own voice in the audio track) with
their per-frame landmarks (``<name>/frame_NNN.pts``).  The networks were trained on another,
synthetic speaker, so their lips can only be compared with the real ones in *shape over time*:

* ``r``: Pearson correlation, over the clip's frames, of the predicted mouth opening (the inner-lip
  gap of the shapes Eq. 7 rebuilds from V̂, :func:`talkinghead.audio.sync.mouth_opening_from_appearance`)
  with the real speaker's (the same gap of the clip's landmarks) — scale-free;
* ``lag``: the shift of the predicted opening against the real one (frames, ±4) where the correlation
  is largest (positive: the prediction is late);
* ``sync``: the lip-sync offset and confidence of the predicted mouth against the clip's own MFCCs
  (:func:`talkinghead.audio.sync.measure_sync`), beside the same measure of the real mouth;
* ``chance``: the mean correlation of each clip's prediction with the *other* clips' real openings,
  the floor a prediction that ignores the audio would reach;
* for every pair of systems, the paired bootstrap 95 % interval of the mean difference of ``r``
  over the clips (2000 resamples, seed 0).

``--audio-run``: a run trained with ``--input audio`` (the recording alone, no text, no aligner).
``--labels-run``: a label-driven run; its labels come from a pocketsphinx forced alignment of the
clip to its GRID transcript (the file name spells the sentence, :func:`talkinghead.align.grid_transcript`;
needs the ``align`` extra).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from talkinghead.aam.landmarks import read_landmark_sequence
from talkinghead.audio.features import AudioFeatureSettings, audio_features
from talkinghead.audio.inputs import recording_features
from talkinghead.audio.sync import measure_sync, mouth_opening, mouth_opening_from_appearance
from talkinghead.system import load_run, predict
from talkinghead.system.rundir import label_settings_from_meta
from talkinghead.video import read_audio


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    den = np.sqrt((a @ a) * (b @ b))
    return float(a @ b / den) if den > 0 else 0.0


def best_lag(pred: np.ndarray, real: np.ndarray, max_lag: int = 4) -> tuple[int, float]:
    """The lag k in −K ... K maximising r(pred[t + k], real[t]) and that r."""
    T = min(len(pred), len(real))
    best = (0, -2.0)
    for k in range(-max_lag, max_lag + 1):
        t = np.arange(max(0, -k), min(T, T - k))
        r = pearson(pred[t + k], real[t])
        if r > best[1]:
            best = (k, r)
    return best


def paired_interval(d: np.ndarray, n_boot: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of the mean of the per-clip differences ``d (n,)``."""
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), (n_boot, len(d)))].mean(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def label_inputs(model, clip: Path, n_frames: int, fps: float) -> np.ndarray:
    """L (T, 3K+3) of ``clip`` from a pocketsphinx alignment to its GRID transcript."""
    from talkinghead.align import align_clip, grid_transcript
    from talkinghead.labels import encode

    alignment = align_clip(clip, grid_transcript(clip.name)).alignment
    return encode(alignment, n_frames, fps, **label_settings_from_meta(model.meta).encode_kwargs())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("grid_dir", type=Path)
    p.add_argument("--audio-run", type=Path, action="append", required=True,
                   help="a run trained with --input audio (may be given more than once)")
    p.add_argument("--labels-run", type=Path)
    p.add_argument("-o", "--output", type=Path)
    args = p.parse_args(argv)
    fps = 25.0
    systems = {f"audio ({r.name})": load_run(r) for r in args.audio_run}
    if args.labels_run:
        systems["labels (pocketsphinx)"] = load_run(args.labels_run)
    clips = sorted(c for c in args.grid_dir.glob("*.mpg") if c.with_suffix("").is_dir())
    real, preds, mfcc = {}, {name: {} for name in systems}, {}
    for clip in clips:
        lm = read_landmark_sequence(clip.with_suffix(""))
        T = len(lm)
        real[clip.stem] = mouth_opening(lm)
        wave, sr = read_audio(clip)
        mfcc[clip.stem] = audio_features(wave, sr, fps, n_frames=T, settings=AudioFeatureSettings())
        for name, (model, aam) in systems.items():
            X = (recording_features(wave, sr, fps, model.meta, n_frames=T) if name.startswith("audio")
                 else label_inputs(model, clip, T, fps))
            preds[name][clip.stem] = mouth_opening_from_appearance(aam, predict(model, [X])[0])
    out = {"clips": {}, "summary": {}}
    ids = list(real)
    real_sync = {i: measure_sync(real[i], mfcc[i], fps, max_shift=6) for i in ids}
    for name in systems:
        rows = {}
        for i in ids:
            m = preds[name][i]
            lag, r_lag = best_lag(m, real[i])
            s = measure_sync(m, mfcc[i], fps, max_shift=6)
            rows[i] = {"r": pearson(m, real[i]), "lag_frames": lag, "r_at_lag": r_lag,
                       "sync_offset_ms": s.offset_ms, "sync_confidence": s.confidence,
                       "chance_r": float(np.mean([pearson(m[:min(len(m), len(real[j]))],
                                                          real[j][:min(len(m), len(real[j]))])
                                                  for j in ids if j != i]))}
        out["clips"][name] = rows
        r = np.array([v["r"] for v in rows.values()])
        ch = np.array([v["chance_r"] for v in rows.values()])
        out["summary"][name] = {"mean_r": float(r.mean()), "min_r": float(r.min()), "max_r": float(r.max()),
                                "mean_chance_r": float(ch.mean()), "clips_above_chance": int((r > ch).sum()),
                                "median_lag_frames": float(np.median([v["lag_frames"] for v in rows.values()])),
                                "median_sync_offset_ms": float(np.median([v["sync_offset_ms"] for v in rows.values()]))}
    names = list(systems)
    out["paired"] = {}
    for a_i, a in enumerate(names):
        for b in names[a_i + 1:]:
            d = np.array([out["clips"][a][i]["r"] - out["clips"][b][i]["r"] for i in ids])
            lo, hi = paired_interval(d)
            out["paired"][f"{a} - {b}"] = {"mean": float(d.mean()), "low": lo, "high": hi,
                                           "clips_a_higher": int((d > 0).sum())}
    out["summary"]["real speaker"] = {
        "median_sync_offset_ms": float(np.median([s.offset_ms for s in real_sync.values()])),
        "median_sync_confidence": float(np.median([s.confidence for s in real_sync.values()]))}
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent).stdout.strip()
    except OSError:
        commit = ""
    out["provenance"] = {"command": " ".join(["python", *sys.argv]), "commit": commit,
                         "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                         "machine": f"{platform.node()} {platform.machine()}"}
    print("per clip: r (lag of the best r, frames) and the sync offset in ms against the clip's MFCCs")
    print(f"{'clip':16s} " + " ".join(f"{n:>28s}" for n in systems) + f" {'real mouth':>12s}")
    for i in ids:
        cols = " ".join(f"{out['clips'][n][i]['r']:+14.2f} ({out['clips'][n][i]['lag_frames']:+d}) "
                        f"{out['clips'][n][i]['sync_offset_ms']:+6.0f} ms" for n in systems)
        print(f"{i:16s} {cols} {real_sync[i].offset_ms:+9.0f} ms")
    for n in systems:
        s = out["summary"][n]
        print(f"{n}: mean r {s['mean_r']:+.3f} (range {s['min_r']:+.2f} ... {s['max_r']:+.2f}), chance "
              f"{s['mean_chance_r']:+.3f}, above chance {s['clips_above_chance']}/{len(ids)}, median lag "
              f"{s['median_lag_frames']:+.0f} frames, median sync offset {s['median_sync_offset_ms']:+.0f} ms")
    for k, v in out["paired"].items():
        print(f"r of {k}: {v['mean']:+.3f} [{v['low']:+.3f}, {v['high']:+.3f}] (paired bootstrap 95 %), "
              f"higher on {v['clips_a_higher']}/{len(ids)} clips")
    print(f"real speaker: median sync offset {out['summary']['real speaker']['median_sync_offset_ms']:+.0f} ms")
    if args.output:
        args.output.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
