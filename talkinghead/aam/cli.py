"""``talkinghead aam``: build, inspect and apply lower-face appearance models.

Commands::

    talkinghead aam build --frames VIDEO_OR_DIR --landmarks DIR_OR_NPY [--frames ... --landmarks ...]
                          -o aam.npz [--sample 20000] [--n-shape 66] [--n-texture 100] [--n-appearance 87]
                          [--shape-weight cootes|none|R]
    talkinghead aam show aam.npz -o modes.png [--modes 5] [--sd 2]
    talkinghead aam project aam.npz --frames VIDEO --landmarks DIR_OR_NPY -o V.npy
"""

from __future__ import annotations

import itertools
import logging

import numpy as np

from talkinghead._cliutil import count_or_fraction, examples, float_range, int_range, shape_weight
from talkinghead.errors import AAMError, LandmarkError
from talkinghead.fileio import save_npy
from talkinghead.outputs import check_output

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    p = subparsers.add_parser("aam", help="build, show, project: lower-face AAMs (Section 3.2)",
                              description="Lower-face Active Appearance Models: build one from frames and "
                              "landmarks, show its modes, project a video onto it.",
                              epilog=examples("talkinghead aam build --frames clip.mp4 --landmarks clip/ -o aam.npz",
                                              "talkinghead aam show aam.npz -o modes.png"))
    sub = p.add_subparsers(dest="aam_command", metavar="ACTION", required=True)

    b = sub.add_parser("build", help="build an AAM from video(s) and per-frame 68-point landmarks",
                       epilog=examples("talkinghead aam build --frames a.mp4 --landmarks a/ --frames b.mp4 "
                                       "--landmarks b.npy -o aam.npz --sample 20000"))
    b.add_argument("--frames", action="append", required=True, metavar="VIDEO_OR_DIR",
                   help="video file or image directory (repeat together with --landmarks for several clips)")
    b.add_argument("--landmarks", action="append", required=True, metavar="DIR_OR_NPY",
                   help="directory of per-frame .pts files or a (T, 68, 2) .npy")
    b.add_argument("-o", "--output", required=True, help="output model file (.npz)")
    b.add_argument("--sample", type=int_range(1), default=None, help="build from this many random frames (paper: 20000)")
    b.add_argument("--n-shape", type=count_or_fraction, default=66, help="count, energy fraction or 'all' (66)")
    b.add_argument("--n-texture", type=count_or_fraction, default=100, help="count, fraction or 'all' (100)")
    b.add_argument("--n-appearance", type=count_or_fraction, default=87, help="count, fraction or 'all' (87)")
    b.add_argument("--texture-method", choices=("auto", "exact", "em"), default="auto",
                   help="texture PCA: exact (SVD), em (EM-PCA, Roweis 1998, for many frames) or auto (default)")
    b.add_argument("--photometric", choices=("none", "channel"), default="none",
                   help="per-channel photometric normalisation of textures (default: none)")
    b.add_argument("--shape-weight", type=shape_weight, default="cootes",
                   help="weight r of the shape parameters in the combined PCA (Eq. 6): cootes (default, "
                   "r = sqrt(texture variance / shape variance)), none (r = 1, Eq. 6 as printed) or a number")
    b.add_argument("--seed", type=int_range(0), default=0, help="seed of the frame sample and EM-PCA (default 0)")
    b.add_argument("--tmp-dir", default=None, help="where to spool sampled textures (default: system temp)")
    b.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    b.set_defaults(func=_build)

    s = sub.add_parser("show", help="draw the mean face and +/- modes of a model as an image grid",
                       epilog=examples("talkinghead aam show run/aam.npz -o modes.png --modes 5 --sd 2"))
    s.add_argument("model", help="AAM model file (.npz)")
    s.add_argument("-o", "--output", required=True, help="output image (.png)")
    s.add_argument("--modes", type=int_range(1), default=5, help="number of appearance modes (rows; default 5)")
    s.add_argument("--sd", type=float_range(0, 10), default=2.0,
                   help="standard deviations for the -/+ columns (0 < sd <= 10; default 2)")
    s.set_defaults(func=_show)

    j = sub.add_parser("project", help="appearance vectors V (T, n_app) of a video as .npy",
                       epilog=examples("talkinghead aam project run/aam.npz --frames clip.mp4 --landmarks clip/ -o V.npy"))
    j.add_argument("model", help="AAM model file (.npz)")
    j.add_argument("--frames", required=True, help="video file or image directory")
    j.add_argument("--landmarks", required=True, help="its landmarks: directory of per-frame .pts or a (T, 68, 2) .npy")
    j.add_argument("-o", "--output", required=True, help="output .npy")
    j.set_defaults(func=_project)


def _build(args) -> int:
    from talkinghead.aam.landmarks import locate_frame_error, read_landmark_sequence
    from talkinghead.aam.model import AAM
    from talkinghead.video import iter_frames

    if len(args.frames) != len(args.landmarks):
        raise AAMError(f"give one --landmarks per --frames (got {len(args.frames)} and {len(args.landmarks)})")
    check_output(args.output, {"--frames": args.frames, "--landmarks": args.landmarks},
                 suffixes=(".npz",), kind="model file")
    lms = [read_landmark_sequence(p) for p in args.landmarks]
    # each clip's frame count must match its landmarks: check per clip while streaming
    frames = itertools.chain.from_iterable(_checked(iter_frames(f), len(lm), f) for f, lm in zip(args.frames, lms))
    try:
        aam = AAM.build(frames, np.concatenate(lms), sample=args.sample, n_shape=args.n_shape,
                        n_texture=args.n_texture, n_appearance=args.n_appearance,
                        texture_method=args.texture_method, photometric=args.photometric, seed=args.seed,
                        shape_weight=args.shape_weight,
                        tmp_dir=args.tmp_dir, progress=not args.no_progress)
    except (LandmarkError, AAMError) as exc:  # "frame 80" of all clips -> the clip, its frame, its landmarks
        located = locate_frame_error(exc, [(f"--frames {f}", len(lm), p)
                                           for f, lm, p in zip(args.frames, lms, args.landmarks)])
        if located is exc:
            raise
        raise located from exc
    aam.save(args.output)
    print(f"{args.output}: {aam.n_frames_} frames, {aam.n_shape_} shape / {aam.n_texture_} texture / "
          f"{aam.n_appearance_} appearance components, {aam.n_pixels_} pixels "
          f"({aam.reference_size_[1]}x{aam.reference_size_[0]} reference)")
    return 0


def _checked(frames, n, path):
    t = 0
    for t, f in enumerate(frames, 1):
        if t > n:
            raise AAMError(f"{path}: the video has more frames than its {n} landmark frames")
        yield f
    if t != n:
        raise AAMError(f"{path}: the video has {t} frames but its landmarks have {n}")


def _show(args) -> int:
    from talkinghead.aam.model import AAM
    from talkinghead.aam.viz import modes_grid
    from talkinghead.video import write_image

    from talkinghead.video import IMAGE_SUFFIXES

    check_output(args.output, {"MODEL": args.model}, suffixes=IMAGE_SUFFIXES, kind="image")
    aam = AAM.load(args.model)
    grid = modes_grid(aam, n_modes=args.modes, sd=args.sd)
    write_image(args.output, grid)
    print(f"{args.output}: {grid.shape[1]}x{grid.shape[0]}, mean and -/+{args.sd:g} sd of "
          f"{min(args.modes, aam.n_appearance_)} appearance modes")
    return 0


def _project(args) -> int:
    from talkinghead.aam.landmarks import read_landmark_sequence
    from talkinghead.aam.model import AAM, clip_to_model_range
    from talkinghead.video import iter_frames

    check_output(args.output, {"MODEL": args.model, "--frames": args.frames, "--landmarks": args.landmarks},
                 suffixes=(".npy",), kind="parameter file")
    aam = AAM.load(args.model)
    lm = read_landmark_sequence(args.landmarks)
    v = aam.project_sequence(iter_frames(args.frames), lm)
    # the same range rule as the renderer: a frame this far out is not a face the AAM knows
    v = clip_to_model_range(v, aam, hint=f"frames of --frames {args.frames} that this AAM does not fit: "
                                         "another speaker, or landmarks of another video?")
    save_npy(args.output, v)
    print(f"{args.output}: V {v.shape}")
    return 0
