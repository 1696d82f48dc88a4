"""AAM benchmark: warp + projection frames/s and build time / peak memory at 720x576 (peers: menpo, scikit-image).

(a) warp to the mean shape + projection onto 100 texture components, frames/s, one
    thread (:func:`talkinghead.threads.limit_threads`: BLAS and ``cv2.setNumThreads(1)``),
    against a bare precomputed ``cv2.remap``, menpo's cached piecewise-affine warp and
    scikit-image's ``PiecewiseAffineTransform`` + ``warp`` in the same process.
(b) building an AAM from ``--build-frames`` frames: wall time and peak traced memory
    (``tracemalloc``; numpy and OpenCV arrays are traced) for the streaming EM-PCA
    path, the in-memory exact path (when it fits) and menpofit's ``HolisticAAM``.

Frames are synthetic but realistic: real GRID frames (with their landmarks) upscaled
2x to 720x576 with a random similarity jitter (±3 % scale, ±2°, ±8 px) and a ±5 %
brightness gain, generated on the fly so no large data set is needed.
"""

from __future__ import annotations

import logging
import os
import resource
import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np

from talkinghead._cliutil import int_range, positive_float
from talkinghead.errors import AAMError
from talkinghead.threads import limit_threads

log = logging.getLogger(__name__)

SIZE = (576, 720)  # (H, W)
DEFAULT_CLIPS = Path(__file__).resolve().parents[2] / "tests" / "data" / "faces" / "grid"


# --------------------------------------------------------------------------- workload


class SyntheticFaces:
    """Jittered 2x upscales of real GRID frames: ``landmarks (n, 68, 2)`` up front and
    ``frames()`` a generator of RGB uint8 ``(576, 720, 3)`` — the frames are made lazily."""

    def __init__(self, clips_dir, n: int, seed: int = 0):
        from talkinghead.aam.landmarks import read_landmark_sequence
        from talkinghead.video import read_frames

        clips_dir = Path(clips_dir)
        videos = sorted(p for p in clips_dir.glob("*.mpg") if (clips_dir / p.stem).is_dir())
        if not videos:
            raise AAMError(f"{clips_dir}: no GRID clips (<name>.mpg with a <name>/ directory of .pts files)")
        frames, lms = [], []
        for v in videos:
            f = read_frames(v)
            lm = read_landmark_sequence(clips_dir / v.stem)
            if len(f) != len(lm):
                raise AAMError(f"{v}: {len(f)} frames but {len(lm)} landmark files")
            frames.append(f)
            lms.append(lm)
        self.source_frames = np.concatenate(frames)
        source_lm = np.concatenate(lms)
        rng = np.random.default_rng(seed)
        self.index = rng.integers(0, len(self.source_frames), size=n)
        h, w = self.source_frames.shape[1:3]
        sx, sy = SIZE[1] / w, SIZE[0] / h
        self.matrices = np.empty((n, 2, 3))
        for i in range(n):
            s = rng.uniform(0.97, 1.03)
            th = np.deg2rad(rng.uniform(-2, 2))
            c = np.array([w / 2, h / 2])
            lin = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]) @ np.diag([sx, sy])
            t = np.array([SIZE[1] / 2, SIZE[0] / 2]) + rng.uniform(-8, 8, 2) - lin @ c
            self.matrices[i] = np.hstack([lin, t[:, None]])
        self.gains = rng.uniform(0.95, 1.05, size=n)
        src = source_lm[self.index]
        self.landmarks = np.einsum("nij,nkj->nki", self.matrices[:, :, :2], src) + self.matrices[:, None, :, 2]
        self.n = n
        self._lut = {}

    def frame(self, i: int) -> np.ndarray:
        img = cv2.warpAffine(self.source_frames[self.index[i]], self.matrices[i], (SIZE[1], SIZE[0]),
                             flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        g = round(float(self.gains[i]), 2)
        lut = self._lut.get(g)
        if lut is None:
            lut = self._lut[g] = np.clip(np.arange(256) * g, 0, 255).astype(np.uint8)
        return cv2.LUT(img, lut)

    def frames(self):
        for i in range(self.n):
            yield self.frame(i)


def one_thread():
    return limit_threads(1)


def _patch_for_menpo():
    """menpo 0.11 / menpofit 0.7.1 on current numpy / scipy need two removed names back."""
    import scipy.integrate

    if not hasattr(np, "Inf"):
        np.Inf = np.inf
    if not hasattr(scipy.integrate, "simps"):
        scipy.integrate.simps = scipy.integrate.simpson


def machine_yardstick() -> dict:
    """How fast this machine is right now: single-thread float32 512x512 GEMM GFLOP/s and
    the 1-minute load average (the reference machine is shared; scale absolute numbers by it)."""
    a = np.random.default_rng(0).random((512, 512), dtype=np.float32)
    a @ a
    t0 = time.perf_counter()
    for _ in range(10):
        a @ a
    gflops = 10 * 2 * 512**3 / (time.perf_counter() - t0) / 1e9
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {"sgemm_GFLOPs_1thread": round(gflops, 1), "load_average_1min": round(load, 2),
            "cpus": os.cpu_count()}


# --------------------------------------------------------------------------- (a) warp + projection


def _per_frame(fn):
    """Wrap a per-frame ``fn(frame, landmarks)`` as a function of a list of items."""
    def run(items):
        for f, l in items:
            fn(f, l)
    return run


def interleaved_rates(methods: dict, rounds: int = 5) -> dict:
    """Time each method on its own items, in ``rounds`` interleaved rounds (method A, B, C,
    A, B, C, ...), so that a change of machine load hits all methods alike.

    ``methods``: name -> ``(run(items_slice), items)``.  Returns name -> ``{"best": fps,
    "median": fps}`` over the rounds (best = least disturbed round)."""
    out = {}
    slices = {k: [items[r::rounds] for r in range(rounds)] for k, (_, items) in methods.items()}
    times: dict = {k: [] for k in methods}
    for name, (run, items) in methods.items():   # warm up (first calls allocate, import, cache)
        run(items[:1])
    for r in range(rounds):
        for name, (run, _) in methods.items():
            part = slices[name][r]
            if not part:
                continue
            t0 = time.perf_counter()
            run(part)
            times[name].append(len(part) / (time.perf_counter() - t0))
    for name, rates in times.items():
        out[name] = {"best": float(np.max(rates)), "median": float(np.median(rates))}
    return out


def bench_warp(faces: SyntheticFaces, aam, n_frames: int, peer_frames: int, peers: bool, rounds: int = 5) -> dict:
    """Frames/s of warp + projection for our AAM and the peers (interleaved rounds)."""
    pool = min(faces.n, 100)
    frames = [faces.frame(i) for i in range(pool)]
    lms = [faces.landmarks[i] for i in range(pool)]
    items = [(frames[i % pool], lms[i % pool]) for i in range(n_frames)]
    peer_items = items[:peer_frames]
    pt = aam.texture_components_
    res: dict = {"pixels": int(aam.n_pixels_), "n_texture": int(aam.n_texture_), "frames": n_frames,
                 "rounds": rounds}
    lower = aam.model_indices_
    with one_thread() as how:
        res["threads"] = how
        res["machine"] = machine_yardstick()

        def seq(part):
            aam.project_sequence(iter([f for f, _ in part]), np.stack([l for _, l in part]))

        # bare lower bound: remap with maps precomputed once (fixed shape), then the same projection
        coords = aam.warp_.source_coords(lms[0][lower])
        shp = aam.warp_._remap_shape
        mx = np.zeros(shp[0] * shp[1], np.float32)
        my = np.zeros_like(mx)
        mx[: len(coords)], my[: len(coords)] = coords[:, 0], coords[:, 1]
        mx, my = mx.reshape(shp), my.reshape(shp)
        n_px = aam.n_pixels_

        def bare(f, _l):
            return cv2.remap(f, mx, my, cv2.INTER_LINEAR).reshape(-1, 3)[:n_px]

        def bare_proj(f, _l):
            return bare(f, _l).reshape(-1).astype(np.float32) @ pt

        methods = {
            "talkinghead project_sequence (batched)": (seq, items),
            "talkinghead project (per frame)": (_per_frame(aam.project), items),
            "talkinghead warp only (sample)": (_per_frame(lambda f, l: aam.warp_.sample(f, l[lower])), items),
            "bare cv2.remap, maps precomputed once (warp only)": (_per_frame(bare), items),
            "bare cv2.remap, maps precomputed once + per-frame projection": (_per_frame(bare_proj), items),
        }
        notes = {}
        if peers:
            for name, fn, n, note in (_menpo_warp(aam, pt), _skimage_warp(aam, pt)):
                if fn is None:
                    notes[name] = note
                else:
                    methods[name] = (_per_frame(fn), peer_items[:n] if n else peer_items)
                    if note:
                        notes[name + " note"] = note
        rates = interleaved_rates(methods, rounds)
        res["fps"] = rates
        res.update(notes)
    return res


def _menpo_warp(aam, pt, dry: bool = False):
    """(name, per-frame fn or None, max frames or 0, note) for menpo's cached warp + projection."""
    name = "menpo CachedPWA warp_to_mask + projection"
    try:
        _patch_for_menpo()
        from menpo.image import BooleanImage, Image
        from menpo.shape import PointCloud, TriMesh
        from menpo.transform.piecewiseaffine.base import CachedPWA
    except ImportError:
        return name, None, 0, "not installed (pip install menpo)"
    if dry:
        return name, None, 0, None
    lower = aam.model_indices_
    # menpo points are (y, x)
    ref = TriMesh(aam.mean_shape_[:, ::-1].copy(), aam.triangles_)
    mask = BooleanImage(aam.warp_.mask_.copy())
    tf = CachedPWA(ref, PointCloud(aam.mean_shape_[:, ::-1].copy()))

    def one(f, l):
        tf.set_target(PointCloud(l[lower][:, ::-1].copy()))
        img = Image.init_from_channels_at_back(f)
        w = img.warp_to_mask(mask, tf, warp_landmarks=False)
        return w.as_vector().astype(np.float32) @ pt

    return name, one, 0, None


def _skimage_warp(aam, pt, dry: bool = False):
    """(name, per-frame fn or None, max frames, note) for scikit-image's piecewise-affine warp."""
    name = "scikit-image PiecewiseAffineTransform + warp + projection"
    try:
        from skimage.transform import PiecewiseAffineTransform, warp
    except ImportError:
        return name, None, 0, "not installed (pip install scikit-image)"
    if dry:
        return name, None, 0, None
    lower = aam.model_indices_
    mask = aam.warp_.mask_
    ref = aam.mean_shape_

    def one(f, l):
        if hasattr(PiecewiseAffineTransform, "from_estimate"):
            tf = PiecewiseAffineTransform.from_estimate(ref, l[lower])
        else:
            tf = PiecewiseAffineTransform()
            tf = tf if tf.estimate(ref, l[lower]) else None
        if not tf:  # a triangle collapsed in this frame (e.g. closed lips): skimage cannot invert it
            return None
        w = warp(f, tf, output_shape=aam.reference_size_, order=1, preserve_range=True)
        return w[mask].reshape(-1).astype(np.float32) @ pt

    return name, one, 25, ("frames whose mesh has a collapsed triangle (closed lips) fail skimage's "
                           "estimate and are skipped, which flatters its rate")


# --------------------------------------------------------------------------- (b) build


def _measure(fn) -> dict:
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        out = fn()
    finally:
        dt = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return {"seconds": dt, "peak_traced_GB": peak / 2**30, "result": out}


def bench_build(clips, n: int, seed: int, n_texture: int, methods=("em", "exact"), exact_limit_gb: float = 6.0,
                peer_frames: int = 0, tmp_dir=None, em_tol: float = 1e-6, em_max_iter: int = 30) -> dict:
    """Time and peak memory of building from ``n`` synthetic 720x576 frames."""
    from talkinghead.aam.model import AAM

    faces = SyntheticFaces(clips, n, seed)
    res: dict = {"frames": n}
    for method in methods:
        if method == "exact":
            est = n * 3 * 32000 * 8 / 2**30
            if est > exact_limit_gb:
                res["talkinghead exact (in-memory Gram)"] = f"skipped: would need ~{est:.0f} GB"
                continue
        m = _measure(lambda: AAM.build(faces.frames(), faces.landmarks, n_texture=n_texture,
                                       texture_method=method, seed=seed, tmp_dir=tmp_dir, em_tol=em_tol,
                                       em_max_iter=em_max_iter))
        aam = m.pop("result")
        m["n_pixels"] = aam.n_pixels_
        m["components"] = [aam.n_shape_, aam.n_texture_, aam.n_appearance_]
        m["texture_info"] = {k: v for k, v in getattr(aam, "texture_info_", {}).items() if k != "history"}
        m["stages_s"] = {k: round(v, 1) for k, v in aam.timings_.items()}
        res[f"talkinghead {method}" + (" (streaming EM-PCA)" if method == "em" else " (in-memory Gram)")] = m
    if peer_frames:
        res["menpofit HolisticAAM"] = _menpofit_build(clips, peer_frames, seed, n_texture)
    res["ru_maxrss_GB (whole process so far)"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    return res


def _menpofit_build(clips, n: int, seed: int, n_texture: int):
    try:
        _patch_for_menpo()
        from menpo.image import Image
        from menpo.shape import PointCloud
        from menpofit.aam import HolisticAAM
    except ImportError:
        return "not installed (pip install menpo menpofit)"
    from talkinghead.aam.landmarks import IBUG68

    faces = SyntheticFaces(clips, n, seed)
    lower = IBUG68.lower_face

    def build():
        images = []
        for i, f in enumerate(faces.frames()):
            img = Image.init_from_channels_at_back(f)
            img.landmarks["lower"] = PointCloud(faces.landmarks[i][lower][:, ::-1].copy())
            images.append(img)
        return HolisticAAM(images, group="lower", scales=(1.0,), max_shape_components=66,
                           max_appearance_components=n_texture, verbose=False)

    m = _measure(build)
    m.pop("result")
    m["frames"] = n
    return m


# --------------------------------------------------------------------------- CLI


def add_arguments(p) -> None:
    p.add_argument("--clips", default=str(DEFAULT_CLIPS), help="directory of GRID clips + .pts dirs")
    p.add_argument("--warp-frames", type=int_range(0), default=1000, help="frames for (a) (0: skip)")
    p.add_argument("--peer-frames", type=int_range(1), default=100, help="frames for the (a) peers")
    p.add_argument("--model-frames", type=int_range(1), default=400, help="frames the (a) model is built from")
    p.add_argument("--frames", "--build-frames", dest="build_frames", type=int_range(1), default=2000,
                   help="frames for (b), the build benchmark (0: skip; paper: 20000)")
    p.add_argument("--peer-build-frames", type=int_range(0), default=200, help="frames for the menpofit build (0: skip)")
    p.add_argument("--methods", default="em,exact", help="texture PCA paths to time in (b)")
    p.add_argument("--n-texture", type=int_range(1), default=100, help="texture components to build (default 100)")
    p.add_argument("--no-peers", action="store_true", help="skip menpo / scikit-image")
    p.add_argument("--threads", type=int_range(1), default=1, help="BLAS / OpenCV threads outside (a) ((a) always uses 1)")
    p.add_argument("--em-tol", type=positive_float, default=1e-6, help="EM-PCA stopping tolerance for (b)")
    p.add_argument("--em-max-iter", type=int_range(1), default=30, help="EM-PCA iteration cap for (b)")
    p.add_argument("--seed", type=int_range(0), default=0, help="random seed (default 0)")
    p.add_argument("--tmp-dir", default=None, help="where to spool sampled textures (default: system temp)")
    p.add_argument("--json", default=None, help="also write the results as JSON here")


def run(args) -> int:
    with limit_threads(args.threads):
        return _run(args)


def _run(args) -> int:
    from talkinghead.aam.model import AAM
    from talkinghead.fileio import write_json

    out: dict = {}
    if args.warp_frames:
        faces = SyntheticFaces(args.clips, args.model_frames, args.seed)
        aam = AAM.build(faces.frames(), faces.landmarks, n_texture=args.n_texture, seed=args.seed)
        r = bench_warp(faces, aam, args.warp_frames, args.peer_frames, not args.no_peers)
        out["warp_projection_fps"] = r
        print(f"(a) warp to the mean shape + projection onto {r['n_texture']} texture components, "
              f"720x576 frames, {r['pixels']} lower-face pixels, one thread ({r['threads']}); machine now: "
              f"{r['machine']['sgemm_GFLOPs_1thread']} GFLOP/s sgemm, load {r['machine']['load_average_1min']} "
              f"on {r['machine']['cpus']} CPUs:")
        ours = r["fps"]["talkinghead project_sequence (batched)"]["best"]
        print(f"    {'(frames/s: best and median of ' + str(r['rounds']) + ' interleaved rounds)':58s}")
        for k, v in r["fps"].items():
            print(f"    {k:62s} {v['best']:8.1f} ({v['median']:8.1f})   batched talkinghead / this = "
                  f"{ours / v['best']:6.2f}")
        for k, v in r.items():
            if isinstance(v, str) and k != "threads":
                print(f"    {k}: {v}")
    if args.build_frames:
        methods = tuple(m for m in args.methods.split(",") if m)
        with limit_threads(args.threads) as how:
            r = bench_build(args.clips, args.build_frames, args.seed, args.n_texture, methods,
                            peer_frames=0 if args.no_peers else args.peer_build_frames, tmp_dir=args.tmp_dir,
                            em_tol=args.em_tol, em_max_iter=args.em_max_iter)
        r["threads"] = how
        r["machine"] = machine_yardstick()
        out["build"] = r
        print(f"(b) building an AAM from {args.build_frames} synthetic 720x576 frames ({how}):")
        for k, v in r.items():
            if k == "machine":
                print(f"    machine now: {v['sgemm_GFLOPs_1thread']} GFLOP/s sgemm (1 thread), "
                      f"load {v['load_average_1min']} on {v['cpus']} CPUs")
            elif isinstance(v, dict):
                extra = f" ({v['frames']} frames)" if "frames" in v else ""
                print(f"    {k:40s} {v['seconds']:8.1f} s   peak {v['peak_traced_GB']:.2f} GB{extra}"
                      + (f"   {v.get('texture_info')}" if v.get("texture_info") else "")
                      + (f"   stages {v['stages_s']}" if v.get("stages_s") else ""))
            elif k not in ("frames", "threads", "machine"):
                print(f"    {k:40s} {v}")
    if args.json:
        write_json(args.json, out)
    return 0
