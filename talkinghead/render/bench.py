"""Render speed: reconstruct + warp + composite frames per second at 720x576 (vs scikit-image, menpo).

Setup: a GRID clip (``tests/data/faces/grid/bbaf2n.mpg`` of a source checkout, or ``--clip``)
upscaled x2 to 720x576 — the paper's frame size — and a lower-face AAM built on it with
``scale=2`` (about 30k reference pixels).  The appearance vectors of the clip are rendered back
into it, cycling through the clip for ``--frames`` frames.

Printed, per frame, in one process:

* stages of :class:`talkinghead.render.Renderer`: reconstruction (Eqs. 7–8, batched), warp
  (``aam.warp.warp_map_xy`` in the face box + the RGBA reference image + one ``cv2.remap``),
  composite (feathered alpha);
* the whole render loop (excluding encoding) as ``N fps`` (the renderer's default: one BLAS
  thread while reconstructing, :func:`talkinghead.threads.blas_threads`), and again with BLAS at its own
  thread count (``Renderer(blas_threads=None)``);
* the same warp (mean-shape texture -> target mesh in the frame) by scikit-image's
  ``PiecewiseAffineTransform`` + ``warp`` and by menpo's ``PiecewiseAffine`` + ``warp_to_mask``
  when installed, with ratios;
* H.264 encoding (CRF 18) of the already rendered frames by :func:`talkinghead.video.write_video`,
  per x264 preset, with the PSNR of the decoded frames against the rendered ones and the file size;
* **end to end**: ``write_video(path, renderer.render(V))`` — reconstruct + warp + composite +
  encode to a playable H.264 file, the render loop and the encoder overlapped
  (:func:`talkinghead.video.prefetch`) — beside the serial sum of the loop and the encoding
  timed alone (what running them one after the other would take).
"""

from __future__ import annotations

import tempfile
import time
import warnings
from pathlib import Path

import cv2
import numpy as np

from talkinghead._cliutil import int_range, positive_float
from talkinghead.errors import RenderError
from talkinghead.video import DEFAULT_PRESET, check_preset

DEFAULT_CLIP = Path(__file__).resolve().parents[2] / "tests" / "data" / "faces" / "grid" / "bbaf2n.mpg"


def add_arguments(parser) -> None:
    parser.add_argument("--clip", default=str(DEFAULT_CLIP), help="GRID-like clip with a <stem>/ directory of .pts")
    parser.add_argument("--frames", type=int_range(1), default=300, help="frames to render per timing (default 300)")
    parser.add_argument("--upscale", type=positive_float, default=2.0, help="frame upscaling (2: 360x288 -> 720x576)")
    parser.add_argument("--peer-frames", type=int_range(1), default=40, help="frames for the (slow) peer warps")
    parser.add_argument("--no-encode", action="store_true", help="skip the encoding and end-to-end measurements")
    parser.add_argument("--presets", default=f"{DEFAULT_PRESET},veryfast,medium",
                        help="comma-separated x264 presets to time (default: the writer's default, veryfast, medium)")


def _setup(clip: Path, upscale: float):
    from talkinghead.aam.landmarks import read_landmark_sequence
    from talkinghead.aam.model import AAM
    from talkinghead.video import read_frames

    if not clip.exists():
        raise RenderError(f"{clip}: benchmark clip not found (pass --clip; a source checkout has tests/data)")
    frames = read_frames(clip)
    lm = read_landmark_sequence(clip.with_suffix(""))
    if upscale != 1.0:
        h, w = frames.shape[1:3]
        size = (int(round(w * upscale)), int(round(h * upscale)))
        frames = np.stack([cv2.resize(f, size, interpolation=cv2.INTER_CUBIC) for f in frames])
        # pixel centres: x' = s (x + 0.5) - 0.5
        lm = upscale * (lm + 0.5) - 0.5
    aam = AAM(n_shape=None, n_texture=None, n_appearance=None).fit(frames, lm)
    V = aam.project_sequence(frames, lm)
    return frames, lm, aam, V


def _best_of(fn, repeats: int = 3) -> float:
    """Smallest wall time of ``repeats`` calls (the least disturbed by other processes)."""
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def run(args) -> int:
    """Run the benchmark and print it (the peers' own warnings are silenced)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module=r"(menpo|skimage)(\.|$)")
        return _run(args)


def _run(args) -> int:
    from talkinghead.render.background import Background
    from talkinghead.render.composite import Compositor
    from talkinghead.render.renderer import Renderer, blas_threads, reconstruct_batch

    frames, lm, aam, V = _setup(Path(args.clip), args.upscale)
    T = len(frames)
    bg = Background(frames, lm, scheme=aam.scheme_.name)
    n = int(args.frames)
    Vn = V[np.arange(n) % T]
    r = Renderer(aam, bg, Compositor("feather"), selection="loop")
    H, W = bg.size
    print(f"render benchmark: {W}x{H} frames, AAM with {aam.n_pixels_} reference pixels, "
          f"{len(aam.triangles_)} triangles, n_a = {aam.n_appearance_}; {n} frames")

    shapes, tex = reconstruct_batch(aam, Vn)
    idx = r.indices(n)
    targets = [r.target_shape(shapes[k], int(idx[k])) for k in range(n)]

    def rec_all():
        for s in range(0, n, r.chunk):
            with blas_threads(r.blas_threads):
                reconstruct_batch(aam, Vn[s:s + r.chunk])

    t_rec = _best_of(rec_all) / n
    patches = []

    def warp_all():
        patches.clear()
        for k in range(n):
            patches.append(r.warp_patch(tex[k], targets[k], (H, W)))

    t_warp = _best_of(warp_all) / n

    def comp_all():
        for k in range(n):
            p, a, o = patches[k]
            r.compositor(frames[idx[k]], p, a, o)

    t_comp = _best_of(comp_all) / n
    t_total = _best_of(lambda: sum(1 for _ in r.render(Vn))) / n
    fps = 1.0 / t_total
    print(f"  reconstruct  {1e3 * t_rec:7.3f} ms/frame")
    print(f"  warp         {1e3 * t_warp:7.3f} ms/frame  (warp_map_xy in the face box + RGBA image + cv2.remap)")
    print(f"  composite    {1e3 * t_comp:7.3f} ms/frame  (feathered alpha)")
    print(f"  total        {1e3 * t_total:7.3f} ms/frame  -> {fps:.0f} fps (reconstruct + warp + composite, no encoding)")
    # the same loop with BLAS at its own thread count (the renderer's default limits it to one
    # while reconstructing: OpenBLAS's idle workers spin on the cores the per-frame work needs)
    r_free = Renderer(aam, bg, Compositor("feather"), selection="loop", blas_threads=None)
    t_free = _best_of(lambda: sum(1 for _ in r_free.render(Vn))) / n
    print(f"  total        {1e3 * t_free:7.3f} ms/frame  -> {1 / t_free:.0f} fps with BLAS at its own thread count "
          "(blas_threads=None)")

    # ---- peers: the same warp (reference texture image -> target mesh in the frame box), timed
    # frame by frame in turn with ours so that all see the same machine load
    from talkinghead.render.composite import patch_box

    m = min(int(args.peer_frames), n)
    ref_shape = aam.mean_shape_
    tri = np.asarray(aam.triangles_)
    src_imgs = [r.source_image(tex[k])[..., :3].astype(np.float32) for k in range(m)]  # RGB of the RGBA
    boxes = [patch_box(targets[k], (H, W), r.margin) for k in range(m)]
    warps = {"ours (aam.warp.warp_map_xy + cv2.remap)": lambda k: r.warp_patch(tex[k], targets[k], (H, W)),
             "ours, warp + composite": lambda k: r._compose(shapes[k], tex[k], int(idx[k]))}
    try:
        from skimage.transform import PiecewiseAffineTransform, warp as sk_warp
    except ImportError:
        print("  scikit-image: not installed (pip install scikit-image) - peer skipped")
    else:
        def sk_estimate(src, dst):
            # the deprecated estimate(), not from_estimate(): the latter refuses meshes with a
            # degenerate triangle, which a closed mouth (coincident inner-lip points) produces
            tf = PiecewiseAffineTransform()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FutureWarning)
                tf.estimate(src, dst)
            return tf

        def skimage_one(k):
            x0, y0, x1, y1 = boxes[k]
            tf = sk_estimate(targets[k] - (x0, y0), ref_shape)  # output (patch) coords -> texture coords
            return sk_warp(src_imgs[k], tf, output_shape=(y1 - y0, x1 - x0), order=1, preserve_range=True)

        warps["scikit-image PiecewiseAffineTransform + warp"] = skimage_one
        sk_fixed = sk_estimate(targets[0] - boxes[0][:2], ref_shape)

        def skimage_reused(k):
            x0, y0, x1, y1 = boxes[0]
            return sk_warp(src_imgs[k], sk_fixed, output_shape=(y1 - y0, x1 - x0), order=1, preserve_range=True)

        warps["  same, one transform reused (not a render)"] = skimage_reused
    try:
        import menpo.image
        import menpo.shape
        import menpo.transform
    except ImportError:
        print("  menpo: not installed (pip install menpo) - peer skipped")
    else:
        src_menpo = [menpo.image.Image(np.moveaxis(s, -1, 0).copy(), copy=False) for s in src_imgs]
        src_pc = menpo.shape.TriMesh(ref_shape[:, ::-1].copy(), trilist=tri)  # menpo points are (y, x)

        def menpo_one(k):
            x0, y0, x1, y1 = boxes[k]
            dst = menpo.shape.TriMesh((targets[k] - (x0, y0))[:, ::-1].copy(), trilist=tri)
            mask = menpo.image.BooleanImage.init_blank((y1 - y0, x1 - x0))
            mask = mask.constrain_to_pointcloud(dst, point_in_pointcloud="pwa")
            return src_menpo[k].warp_to_mask(mask, menpo.transform.PiecewiseAffine(dst, src_pc), order=1)

        warps["menpo PiecewiseAffine + warp_to_mask"] = menpo_one
        x0, y0, x1, y1 = boxes[0]
        mp_dst = menpo.shape.TriMesh((targets[0] - (x0, y0))[:, ::-1].copy(), trilist=tri)
        mp_mask = menpo.image.BooleanImage.init_blank((y1 - y0, x1 - x0)).constrain_to_pointcloud(
            mp_dst, point_in_pointcloud="pwa")
        mp_pwa = menpo.transform.PiecewiseAffine(mp_dst, src_pc)

        def menpo_reused(k):
            return src_menpo[k].warp_to_mask(mp_mask, mp_pwa, order=1)  # menpo caches the barycentrics

        warps["  same, one cached transform reused (not a render)"] = menpo_reused
    spent = dict.fromkeys(warps, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # peers' deprecation / divide-by-zero chatter
        for fn in warps.values():
            fn(0)  # warm up: first-call set-up (caches, lazy imports) is not timed
        for k in range(m):
            for name, fn in warps.items():
                t = time.perf_counter()
                fn(k)
                spent[name] += time.perf_counter() - t
    ours_warp, ours_frame = list(warps)[:2]
    frame_sec = spent[ours_frame] + m * t_rec  # + the batched reconstruction's share, measured above
    print(f"  the warp, {m} frames, each timed in turn with the others:")
    for name, sec in spent.items():
        ratio = "" if name in (ours_warp, ours_frame) else (
            f"  -> our warp {sec / spent[ours_warp]:.1f}x faster, our whole frame {sec / frame_sec:.1f}x")
        print(f"    {name:50s} {m / sec:7.1f} fps{ratio}")
    print(f"    (our whole frame = warp + composite above + batched reconstruction: {m / frame_sec:.1f} fps)")

    if not args.no_encode:
        _encode_and_end_to_end(r, Vn, t_total, [p.strip() for p in args.presets.split(",") if p.strip()])
    print(f"{fps:.0f} fps")
    return 0


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio of two uint8 image stacks, in dB."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0 ** 2 / mse)


def _encode_and_end_to_end(r, Vn: np.ndarray, t_loop: float, presets: list[str]) -> None:
    """Print, per preset: encoding alone, end to end (render + encode overlapped), PSNR, size."""
    from talkinghead.video import read_frames, write_video

    for preset in presets:
        check_preset(preset)
    n = len(Vn)
    rendered = list(r.render(Vn))
    for preset in presets:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "bench.mp4"
            t_enc = _best_of(lambda: write_video(out, rendered, fps=25, preset=preset), repeats=2) / n
            t_e2e = _best_of(lambda: write_video(out, r.render(Vn), fps=25, preset=preset), repeats=2) / n
            quality = _psnr(read_frames(out), np.stack(rendered))
            size_kb = out.stat().st_size / 1024 / (n / 25.0)
        print(f"  encoding     {1e3 * t_enc:7.3f} ms/frame  -> {1 / t_enc:.0f} fps (H.264 crf 18, preset {preset}; "
              f"PSNR {quality:.1f} dB, {size_kb:.0f} kB per second of video)")
        print(f"  end to end   {1e3 * t_e2e:7.3f} ms/frame  -> {1 / t_e2e:.0f} fps (render + encode overlapped, "
              f"preset {preset}); serial sum {1 / (t_loop + t_enc):.0f} fps -> overlap "
              f"{(t_loop + t_enc) / t_e2e:.2f}x faster")
