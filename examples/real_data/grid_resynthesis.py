"""AAM resynthesis of a real GRID clip: build the lower-face AAM from the clip, project every frame,
reconstruct it (Eqs. 7-8) and stitch it back into the same frame; lower-face PSNR and a picture.

Usage::

    python examples/real_data/grid_resynthesis.py GRID_DIR/id2_vcd_swwp2s.mpg OUT.png [--tracker]

Landmarks: the clip's dlib points (``GRID_DIR/<clip>/frame_NNN.pts``, 2D similarity normalisation),
or with ``--tracker`` MediaPipe's with the 3D head pose (``--pose 3d``).  Each frame is rendered on
itself (background frame t for frame t) by a hard paste of the reconstructed mesh (no feathering,
which would mix original pixels back in).  PSNR is over the pixels inside the convex hull of the
frame's own lower-face points (jaw, nose base, lips), peak 255, RGB.  The picture shows frames 20
and 45, the lower face enlarged 2x: original | resynthesis | |difference| x 4.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from talkinghead.aam import AAM
from talkinghead.aam.landmarks import read_landmark_sequence
from talkinghead.render import Background, Compositor, Renderer
from talkinghead.render.renderer import reconstruct_batch
from talkinghead.video import read_frames


def lower_face_mask(points: np.ndarray, shape) -> np.ndarray:
    mask = np.zeros(shape[:2], np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(points).astype(np.int32)), 1)
    return mask.astype(bool)


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    mse = np.mean((a[mask].astype(np.float64) - b[mask].astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0 ** 2 / mse))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("clip", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--tracker", action="store_true")
    args = p.parse_args(argv)
    frames = read_frames(args.clip)
    pose = None
    if args.tracker:
        from talkinghead.corpus.ingest import head_poses
        from talkinghead.corpus.trackers import MediaPipeTracker

        track = MediaPipeTracker().track_clip(frames, str(args.clip))
        lm = track.landmarks
        arrays = head_poses(track, None, [])
        R, t, sc = arrays["pose_rotation"], arrays["pose_translation"], arrays["pose_scale"]
        local = np.einsum("tji,tnj->tni", R, arrays["points3d"] - t[:, None, :]) / sc[:, None, None]
        pose = {"scale": sc, "rotation": R, "translation": t, "frontal": arrays["frontal"], "depth": local[..., 2]}
        aam = AAM.build(frames, lm, shape_landmarks=pose["frontal"])
        V = aam.project_sequence(frames, lm, shape_landmarks=pose["frontal"])
    else:
        lm = read_landmark_sequence(args.clip.with_suffix(""))
        aam = AAM.build(frames, lm)
        V = aam.project_sequence(frames, lm)
    r = Renderer(aam, Background(frames, lm, scheme="ibug68", pose3d=pose), compositor=Compositor("paste"))
    shapes, tex = reconstruct_batch(aam, V)
    out = np.stack([r._compose(shapes[t], tex[t], t) for t in range(len(V))])
    vals = [psnr(out[t], frames[t], lower_face_mask(lm[t, aam.model_indices_], frames[t].shape))
            for t in range(len(V))]
    print(f"{args.clip.name}: {'tracker + 3D pose' if args.tracker else 'dlib points, 2D pose'}; AAM "
          f"{aam.n_shape_} shape / {aam.n_texture_} texture / {aam.n_appearance_} appearance components, "
          f"{aam.warp_.n_pixels} pixels; lower-face PSNR mean {np.mean(vals):.2f} dB (min {np.min(vals):.2f}, "
          f"max {np.max(vals):.2f}) over {len(vals)} frames")
    rows = []
    pts = lm[:, aam.model_indices_].reshape(-1, 2)
    x0, y0 = np.floor(pts.min(0)).astype(int) - 8
    x1, y1 = np.ceil(pts.max(0)).astype(int) + 8
    for t in (20, 45):
        diff = np.clip(np.abs(out[t].astype(int) - frames[t].astype(int)) * 4, 0, 255).astype(np.uint8)
        row = np.hstack([im[y0:y1, x0:x1] for im in (frames[t], out[t], diff)])
        rows.append(cv2.resize(row, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
