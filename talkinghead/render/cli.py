"""``talkinghead render``: appearance parameters + AAM + background (+ audio) -> video.

Example::

    talkinghead render --aam aam.npz --params V.npy --background bg.mp4 --audio a.wav -o out.mp4
    talkinghead render ... --truth recorded.mp4 --compare hmm_V.npy --captions "real,BLSTM,HMM" -o ab.mp4

The output kind follows the name: ``.mp4`` / ``.mkv`` / ``.mov`` (H.264, audio muxed), ``.gif``, or
a directory (PNG frames; a name without a suffix or ending in ``/``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from talkinghead._cliutil import examples, float_range, frame_rate, int_range
from talkinghead.errors import FileFormatError, LandmarkError, RenderError
from talkinghead.video import DEFAULT_PRESET, X264_PRESETS, output_kind, write_output  # noqa: F401  (output_kind: public here too)

logger = logging.getLogger(__name__)



def load_params(path) -> np.ndarray:
    """Appearance parameters ``(T, n_a)`` from a ``.npy`` file or an ``.npz`` holding one array
    (or an array named ``V``, ``params`` or ``appearance``)."""
    path = Path(path)
    if not path.exists():
        raise FileFormatError("no such parameter file", path)
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic != b"\x93NUMPY" and not magic.startswith(b"PK"):
        raise FileFormatError("not a .npy or .npz file (no NumPy or zip header)", path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise FileFormatError(f"not a readable .npy/.npz file ({exc})", path) from exc
    if isinstance(data, np.lib.npyio.NpzFile):
        with data:
            names = [n for n in data.files if not n.startswith("__")]
            pick = next((n for n in ("V", "params", "appearance") if n in names), None)
            if pick is None and len(names) == 1:
                pick = names[0]
            if pick is None:
                raise FileFormatError(
                    f"holds arrays {names}; expected one array or one named V / params / appearance", path)
            data = data[pick]
    arr = np.asarray(data)
    if arr.ndim != 2 or arr.dtype.kind not in "fiu":
        raise FileFormatError(f"appearance parameters must be a numeric (T, n_a) array, got {arr.dtype} {arr.shape}",
                              path)
    return arr.astype(np.float64)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "render",
        help="render appearance parameters into a background video (with audio)",
        description="Reconstruct each frame's lower face from AAM appearance parameters (Eqs. 7-8), "
        "warp it onto the background frame's head pose and stitch it in; write mp4 (+ audio), GIF or PNG frames. "
        "Optionally put ground truth and other systems side by side.",
        epilog=examples("talkinghead render --aam run/aam.npz --params V.npy --background bg.mp4 --audio a.wav -o out.mp4",
                        "talkinghead render --aam run/aam.npz --params V.npy --background corpus/ --utterance "
                        "arctic_a0001 -o out.gif"),
    )
    p.add_argument("--aam", required=True, help="AAM model file (.npz written by talkinghead)")
    p.add_argument("--params", required=True, help="appearance parameters V, (T, n_a) .npy or .npz")
    p.add_argument("--background", required=True,
                   help="background video, image directory or one image - or a corpus directory with --utterance")
    p.add_argument("--utterance", help="with a corpus directory as --background: the utterance id to use")
    p.add_argument("--landmarks", help="background landmarks: (T, 68, 2) .npy, a directory of .pts, or one .pts "
                   "(default: <background stem>/, .npy or .pts beside it)")
    p.add_argument("--audio", help="audio to mux (WAV or any file with an audio track); fitted to the frame count")
    p.add_argument("-o", "--output", required=True, help="output .mp4/.mkv/.mov, .gif, or a directory for PNG frames")
    p.add_argument("--blend", default="feather", choices=("feather", "colour", "poisson", "paste"),
                   help="how to stitch the face in (default: feather)")
    p.add_argument("--erode", type=float_range(0, 1000, low_inclusive=True), default=2.0, help="mask erosion in reference pixels (default 2)")
    p.add_argument("--feather", type=float_range(0, 1000, low_inclusive=True), default=6.0, help="feather half-width in reference pixels (default 6)")
    p.add_argument("--selection", default="auto", choices=("auto", "segment", "pingpong", "loop"),
                   help="which background frames to use (default auto: stillest segment, else ping-pong)")
    p.add_argument("--fps", type=frame_rate, default=25.0,
                   help="frame rate of the parameters = of the output (default 25, the label frame rate)")
    p.add_argument("--crf", type=int_range(0, 51), default=18,
                   help="x264 constant rate factor, 0 (lossless) .. 51 (default 18, visually lossless)")
    p.add_argument("--preset", default=DEFAULT_PRESET, choices=X264_PRESETS, metavar="PRESET",
                   help=f"x264 preset: encoding speed against file size at the same quality (default {DEFAULT_PRESET})")
    p.add_argument("--max-background-frames", type=int_range(1), help="read at most this many background frames")
    p.add_argument("--truth", help="ground-truth video shown as the first panel of a side-by-side output")
    p.add_argument("--compare", action="append", default=[], metavar="PARAMS",
                   help="another system's appearance parameters, rendered as an extra panel (repeatable)")
    p.add_argument("--captions", help="comma-separated panel captions for side-by-side output")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=True,
                     help="show a progress bar (the default)")
    bar.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.set_defaults(func=run)


def _aam_corpus(aam_path):
    """The training corpus recorded beside an AAM by ``talkinghead train`` (``aam.json``), or None."""
    import json

    spec = Path(aam_path).with_suffix(".json")
    try:
        return json.loads(spec.read_text(encoding="utf-8")).get("corpus")
    except (OSError, ValueError, AttributeError):
        return None


def run(args) -> int:
    from talkinghead.aam.model import AAM
    from talkinghead.outputs import check_output
    from talkinghead.render.background import Background, warn_if_other_speaker
    from talkinghead.render.composite import Compositor
    from talkinghead.render.renderer import Renderer
    from talkinghead.render.sidebyside import side_by_side
    from talkinghead.video import iter_frames

    output_kind(args.output)  # fail on a bad output name before any work
    check_output(args.output, {"--aam": args.aam, "--params": args.params, "--background": args.background,
                               "--landmarks": args.landmarks, "--audio": args.audio, "--truth": args.truth,
                               "--compare": args.compare})
    aam = AAM.load(args.aam)
    V = load_params(args.params)
    if args.utterance:
        from talkinghead.corpus.format import open_corpus

        corpus = open_corpus(args.background)
        try:
            utt = corpus[args.utterance]
        except KeyError:
            raise RenderError(f"{args.background}: the corpus has no utterance {args.utterance!r}") from None
        bg = Background.from_utterance(utt, max_frames=args.max_background_frames, fps=corpus.fps)
    else:
        try:
            bg = Background.load(args.background, args.landmarks, fps=None, scheme=aam.scheme_.name,
                                 max_frames=args.max_background_frames)
        except LandmarkError as exc:
            if args.landmarks is None and "has no landmarks" in str(exc):
                raise LandmarkError(f"{exc.reason}, or name them with --landmarks", exc.path) from None
            raise
    fps = float(args.fps)
    if fps <= 0:
        raise RenderError(f"--fps must be positive, got {fps:g}")
    if bg.n_frames > 1 and abs(bg.fps - fps) > 1e-3:
        logger.warning("background %s runs at %g fps, the parameters at %g fps: its head motion will play %s",
                       args.background, bg.fps, fps, "slower" if bg.fps > fps else "faster")
    warn_if_other_speaker(bg, _aam_corpus(args.aam), f"the AAM {args.aam}")
    renderer = Renderer(aam, bg, Compositor(args.blend, args.erode, args.feather), selection=args.selection)
    streams = [renderer.render(V, progress=args.progress)]
    names = ["prediction"]
    for i, other in enumerate(args.compare):
        W = load_params(other)
        if len(W) != len(V):
            raise RenderError(f"{other}: {len(W)} frames, but {args.params} has {len(V)}")
        streams.append(Renderer(aam, bg, Compositor(args.blend, args.erode, args.feather),
                                selection=args.selection).render(W, progress=args.progress))
        names.append(f"system {i + 2}")
    if args.truth:
        streams.insert(0, iter_frames(args.truth))
        names.insert(0, "ground truth")
    if args.captions:
        captions = [c.strip() for c in args.captions.split(",")]
        if len(captions) != len(streams):
            raise RenderError(f"--captions gives {len(captions)} names for {len(streams)} panels ({', '.join(names)})")
    else:
        captions = names
    frames = streams[0] if len(streams) == 1 else side_by_side(streams, captions)
    n = write_output(args.output, frames, fps=fps, audio=args.audio, crf=args.crf, preset=args.preset)
    print(f"wrote {args.output}: {n} frames at {fps:g} fps ({n / fps:.2f} s)"
          + (f", audio from {args.audio}" if args.audio and output_kind(args.output) == "video" else ""))
    return 0
