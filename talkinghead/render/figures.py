"""Frame grids for inspecting renders, and the pictures of ``docs/render.md``.

:func:`frame_grid` stacks rows of frames (one row per system, one column per time step) with
captions; :func:`face_crop` cuts the lower-face box out of a frame so that details are visible.

``python -m talkinghead.render.figures --out docs/img`` regenerates the documentation figures
from the GRID fixture of a source checkout (``tests/data/faces/grid/bbaf2n``):

* ``render_resynthesis.png`` — the clip, its resynthesis from its own projected AAM parameters
  (all components, and a truncated model), and the same parameters rendered onto other
  background frames (a different head pose per frame);
* ``render_blends.png`` — the four stitching methods on a background with a colour cast;
* ``render_closed_lips.png`` — closed lips of the built-in speaker before and after the two
  fixes of the closed-lip seam (the photograph's open mouth sealed before warping; the mesh
  rasterised thinnest triangle first), each alone and both.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from talkinghead.errors import RenderError
from talkinghead.render.sidebyside import compose_panels

GRID_CLIP = Path(__file__).resolve().parents[2] / "tests" / "data" / "faces" / "grid" / "bbaf2n.mpg"


def face_crop(frame: np.ndarray, points: np.ndarray, margin: float = 0.15) -> np.ndarray:
    """The box around ``points (N, 2)`` grown by ``margin`` of its size on each side, from ``frame (H, W, 3)``."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = margin * (hi - lo)
    x0, y0 = np.maximum(np.floor(lo - pad).astype(int), 0)
    x1, y1 = np.ceil(hi + pad).astype(int) + 1
    return frame[y0:min(y1, frame.shape[0]), x0:min(x1, frame.shape[1])]


def frame_grid(rows: Sequence[Sequence[np.ndarray]], row_captions: Sequence[str],
               column_captions: Sequence[str] | None = None, height: int | None = None, gap: int = 4) -> np.ndarray:
    """One image: ``rows[r][c]`` at a common ``height``; each panel is captioned
    ``"<row caption> <column caption>"``.  Rows of unequal width are padded with black."""
    if len(rows) != len(row_captions):
        raise RenderError(f"{len(row_captions)} row captions for {len(rows)} rows")
    height = height or max(f.shape[0] for r in rows for f in r)
    images = []
    for r, cap in zip(rows, row_captions):
        caps = [f"{cap} {column_captions[c]}" if column_captions else cap for c in range(len(r))]
        images.append(compose_panels(list(r), caps, height=height, gap=gap))
    width = max(im.shape[1] for im in images)
    out = []
    for i, im in enumerate(images):
        out.append(np.pad(im, ((0, gap if i < len(images) - 1 else 0), (0, width - im.shape[1]), (0, 0))))
    return np.concatenate(out, axis=0)


def make_doc_figures(out_dir, clip=GRID_CLIP, columns=(6, 18, 30, 42, 54, 66)) -> list[Path]:
    """Write the documentation figures into ``out_dir``; returns their paths."""
    from talkinghead.aam.landmarks import read_landmark_sequence
    from talkinghead.aam.model import AAM
    from talkinghead.render.background import Background
    from talkinghead.render.composite import Compositor
    from talkinghead.render.renderer import Renderer
    from talkinghead.video import read_frames, write_image

    clip = Path(clip)
    out_dir = Path(out_dir)
    frames = read_frames(clip)
    lm = read_landmark_sequence(clip.with_suffix(""))
    cols = list(columns)
    colcap = [f"t={t}" for t in cols]
    full = AAM(n_shape=None, n_texture=None, n_appearance=None).fit(frames, lm)
    small = AAM(n_shape=0.99, n_texture=0.87, n_appearance=0.98).fit(frames, lm)
    V_full = full.project_sequence(frames, lm)
    V_small = small.project_sequence(frames, lm)
    lower = full.model_indices_

    def crops(fs, pts_per_frame):
        return [face_crop(fs[k], pts_per_frame[k]) for k in range(len(fs))]

    own = Background(frames, lm, scheme="ibug68")
    r_full = Renderer(full, own, Compositor("feather"), selection="segment")
    r_small = Renderer(small, own, Compositor("feather"), selection="segment")
    res_full = [r_full.render_frame(V_full[t], t) for t in cols]
    res_small = [r_small.render_frame(V_small[t], t) for t in cols]
    # other background frames: frame t's mouth on frame (74 - t)'s head
    other = [74 - t for t in cols]
    res_other = [r_small.render_frame(V_small[t], b) for t, b in zip(cols, other)]
    pts = lambda idx: [np.concatenate([lm[i, lower], lm[i, lower]]) for i in idx]  # noqa: E731
    rows = [
        crops([frames[t] for t in cols], pts(cols)),
        crops(res_full, pts(cols)),
        crops(res_small, pts(cols)),
        crops(res_other, pts(other)),
    ]
    grid = frame_grid(rows, ["original", "all comps", f"{small.n_appearance_} comps", "other bg"], colcap, height=120)
    paths = [out_dir / "render_resynthesis.png"]
    write_image(paths[0], grid)

    # blends on a background with a colour cast (as if lit differently)
    cast = np.clip(frames.astype(np.int16) + np.array([28, 6, -18], np.int16), 0, 255).astype(np.uint8)
    castbg = Background(cast, lm, scheme="ibug68")
    t = 30
    blends = []
    for name in ("paste", "feather", "colour", "poisson"):
        r = Renderer(small, castbg, Compositor(name))
        blends.append(face_crop(r.render_frame(V_small[t], t), lm[t, lower], margin=0.35))
    grid2 = frame_grid([blends], [""], ["paste", "feather", "colour (Reinhard)", "poisson"], height=220)
    paths.append(out_dir / "render_blends.png")
    write_image(paths[1], grid2)
    paths.append(out_dir / "render_closed_lips.png")
    write_image(paths[2], closed_lips_figure())
    return paths


@contextlib.contextmanager
def _index_draw_order():
    """Rasterise meshes in triangle-index order (the order before :func:`aam.warp.draw_order`)."""
    from talkinghead.aam import warp

    thin_first = warp.draw_order
    warp.draw_order = lambda shape, tri: np.flatnonzero(np.abs(warp._signed_areas(shape, tri)) > 1e-9)
    try:
        yield
    finally:
        warp.draw_order = thin_first


def closed_lips_figure(utterance: str = "arctic_a0007", n: int = 4, height: int = 110) -> np.ndarray:
    """Crops of the ``n`` most closed frames (smallest inner-lip gap) of an utterance of the
    built-in speaker (shipped timings, seed 0) rendered by
    :class:`~talkinghead.corpus.synthetic.SpeakerRenderer` four ways: as before the fix, with
    each of its two parts alone, and as now -> one RGB image."""
    from talkinghead.corpus.arctic import arctic_alignments
    from talkinghead.corpus.synthetic import SpeakerRenderer, SyntheticSpeaker

    speaker = SyntheticSpeaker(head_motion=False)
    utt = speaker.trajectory(arctic_alignments()[utterance], rng=np.random.default_rng(0))
    gap = utt.posefree[:, 66, 1] - utt.posefree[:, 62, 1]
    frames = np.argsort(gap, kind="stable")[:n]
    lips = utt.posefree[:, 48:68]
    sealed = SpeakerRenderer(speaker.face, seal_mouth=True)
    photo = SpeakerRenderer(speaker.face, seal_mouth=False)

    def crops(renderer, index_order: bool):
        with _index_draw_order() if index_order else contextlib.nullcontext():
            return [face_crop(renderer.render(utt.posefree[k], None, utt.params[k]), lips[k], margin=0.4)
                    for k in frames]

    rows = [crops(photo, True), crops(sealed, True), crops(photo, False), crops(sealed, False)]
    return frame_grid(rows, ["before", "sealed mouth only", "thin-first only", "now (both)"],
                      [f"t={k} gap {gap[k]:.2f}px" for k in frames], height=height)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Regenerate the render documentation figures.")
    p.add_argument("--out", default="docs/img", help="output directory (default docs/img)")
    p.add_argument("--clip", default=str(GRID_CLIP), help="GRID clip with a <stem>/ directory of .pts")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO)
    for path in make_doc_figures(args.out, args.clip):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
