"""``talkinghead corpus {synth,ingest,info}``: make, import and inspect corpora."""

from __future__ import annotations

import json
import time
from pathlib import Path

from talkinghead._cliutil import examples, float_range, frame_rate, int_range, max_seconds_hint, positive_float
from talkinghead.labels.cli import max_seconds_option


def register(subparsers) -> None:
    p = subparsers.add_parser("corpus", help="synth, ingest, resplit, info, tracker-noise: make, import, "
                              "re-split and inspect A/V corpora; fit the tracker-noise model",
                              description="Audio/visual corpora: the built-in synthetic speaker, ingestion of "
                              "real recordings, a new split, and a summary / validation of a corpus directory.",
                              epilog=examples("talkinghead corpus synth -o corpus/ --utterances 60",
                                              "talkinghead corpus info corpus/"))
    sub = p.add_subparsers(dest="corpus_command", metavar="ACTION", required=True)

    s = sub.add_parser("synth", help="generate the built-in synthetic speaker's corpus (ARCTIC part A)",
                       epilog=examples("talkinghead corpus synth -o corpus/ --utterances 60 --jobs 2"))
    s.add_argument("-o", "--output", required=True, type=Path, help="corpus directory to create")
    s.add_argument("--utterances", type=int_range(1, 593), default=None, help="first N of the 593 prompts (default: all)")
    s.add_argument("--seed", type=int_range(0), default=0, help="seed of every utterance and of the split (default 0)")
    s.add_argument("--jobs", type=int_range(1), default=None,
                   help="worker processes (default and at most: the CPUs, and the utterances)")
    fest = s.add_mutually_exclusive_group()
    fest.add_argument("--festival", dest="festival", action="store_const", const=True, default="auto",
                      help="require Festival (audio + timings); default: use it when installed")
    fest.add_argument("--no-festival", dest="festival", action="store_const", const=False,
                      help="no audio; timings from the shipped slt alignments")
    s.add_argument("--frames", action="store_true", help="write PNG frame directories instead of mp4")
    s.add_argument("--crf", type=int_range(0, 51), default=18, help="x264 quality (default 18, visually lossless)")
    s.add_argument("--no-head-motion", action="store_true", help="keep the head still")
    s.add_argument("--no-blinks", action="store_true", help="no eye blinks")
    s.add_argument("--overwrite", action="store_true",
                   help="replace a corpus, finished or not, in the directory (default: resume an unfinished "
                   "build with the same settings, skipping the utterances it finished)")
    s.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    _add_speech_options(s)
    s.set_defaults(func=_synth)

    n = sub.add_parser("tracker-noise", help="fit the tracker landmark-noise model from tracked clips",
                       description="Fit the per-group AR(1) model of a face tracker's landmark error "
                       "(talkinghead.corpus.tracker_noise) from tracked landmark sequences: .npz files of "
                       "(T, 68, 2) arrays, .npy files or directories of per-frame .pts. The shipped model "
                       "is made by the example below.",
                       epilog=examples("talkinghead corpus tracker-noise tests/data/faces/grid_landmarks.npz -o "
                                       "talkinghead/data/speaker/tracker_noise.json"))
    n.add_argument("clips", nargs="+", type=Path, help="tracked landmark sequences (.npz, .npy or .pts directory)")
    n.add_argument("-o", "--output", type=Path, default=None, help="write the model JSON here (default: print it)")
    n.set_defaults(func=_tracker_noise)

    i = sub.add_parser("ingest", help="build a corpus from recordings + transcripts or alignments + landmarks",
                       epilog=examples("talkinghead corpus ingest clips/*.mp4 -o corpus/ --transcripts txt/ "
                                       "--tracker mediapipe",
                                       "talkinghead corpus ingest grid/*.mpg -o grid/ --alignments align/ --landmarks "
                                       "grid/ --time-scale 400 --word-alignments"))
    i.add_argument("videos", nargs="+", type=Path, help="video files; the file stem is the utterance id")
    i.add_argument("-o", "--output", required=True, type=Path, help="corpus directory to create")
    lab = i.add_mutually_exclusive_group(required=True)
    lab.add_argument("--alignments", type=Path,
                     help="directory of <id>.lab / .TextGrid / .align ... (any format the label reader knows), "
                     "or one HTK master label file (.mlf) holding every utterance")
    lab.add_argument("--transcript", metavar="TEXT",
                     help="what the one VIDEO says: force-align it to the clip's audio (--aligner)")
    lab.add_argument("--transcripts", type=Path, metavar="DIR",
                     help="directory of <id>.txt transcripts: force-align each to its clip's audio (--aligner)")
    i.add_argument("--aligner", choices=["pocketsphinx"], default="pocketsphinx",
                   help="forced aligner for --transcript/--transcripts (default pocketsphinx: the align extra)")
    i.add_argument("--audio", type=Path, metavar="DIR", default=None,
                   help="directory of <id>.wav (any audio ffmpeg reads) to align instead of the clips' own audio")
    i.add_argument("--max-mismatch", type=float_range(0, low_inclusive=True), default=None, metavar="F",
                   help="refuse a transcript whose mismatch with the audio (score per 10 ms frame, a free phone loop "
                   "minus the forced alignment) is above F (default: the value calibrated on GRID clips, see "
                   "docs/real-data.md)")
    src = i.add_mutually_exclusive_group(required=True)
    src.add_argument("--landmarks", type=Path, help="directory of <id>.npy (T, 68, 2) or <id>/ of per-frame .pts")
    src.add_argument("--tracker", choices=["mediapipe"], help="compute landmarks (optional extra)")
    i.add_argument("--pose", choices=["3d", "2d"], default="3d",
                   help="with --tracker: 3d (default) stores each frame's 3D head pose and its frontal shape, which "
                   "the AAM's shape model then uses; 2d keeps the 2D similarity normalisation of the AAM alone")
    i.add_argument("--max-angle", type=float_range(0, 90), default=None, metavar="DEG",
                   help="warn, naming the frames, where the head turns (yaw or pitch) past DEG degrees (default 20)")
    i.add_argument("--time-scale", type=positive_float, default=1.0,
                   help="multiply alignment times by this to get 100 ns units (GRID .align: 400)")
    max_seconds_option(i)
    i.add_argument("--tier", default=None, help="TextGrid tier of the phones (default: phones, phone, ... or the "
                   "only interval tier)")
    i.add_argument("--encoding", default=None, help="text encoding of the alignments (default: UTF-8 / UTF-16)")
    i.add_argument("--word-alignments", action="store_true",
                   help="the alignments time words, not phones (GRID .align): spread each word's phones over "
                   "its interval by the phone duration model (lexicon, Festival when installed)")
    i.add_argument("--cut", action="store_true",
                   help="one long video: cut it into one utterance per alignment file (absolute times)")
    i.add_argument("--fps", type=frame_rate, default=None, help="override the video frame rate")
    i.add_argument("--name", default="recording", help="corpus name in the manifest")
    i.add_argument("--seed", type=int_range(0), default=0, help="seed of the stored train/valid/test split")
    i.add_argument("--fractions", type=_fractions, default=None, metavar="TRAIN,VALID,TEST",
                   help="split fractions (default 0.8,0.1,0.1, the paper's)")
    i.add_argument("--overwrite", action="store_true",
                   help="replace a corpus, finished or not, in the directory (default: resume an unfinished "
                   "ingest of the same videos, skipping those it finished)")
    i.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    i.set_defaults(func=_ingest)

    r = sub.add_parser("resplit", help="draw a new train/valid/test split and store it in the manifest",
                       description="Draw a new random 80/10/10 split of the corpus's utterances from --seed "
                       "(talkinghead.corpus.format.make_split) and store it in corpus.json: needed after "
                       "utterances were added to or removed from the manifest by hand.",
                       epilog=examples("talkinghead corpus resplit corpus/ --seed 1"))
    r.add_argument("corpus", type=Path, help="corpus directory")
    r.add_argument("--seed", type=int_range(0), required=True, help="seed of the new split")
    r.add_argument("--fractions", type=_fractions, default=None, metavar="TRAIN,VALID,TEST",
                   help="split fractions (default 0.8,0.1,0.1, the paper's)")
    r.set_defaults(func=_resplit)

    f = sub.add_parser("info", help="summarise and validate a corpus",
                       epilog=examples("talkinghead corpus info corpus/ --check full"))
    f.add_argument("corpus", type=Path, help="corpus directory")
    f.add_argument("--check", choices=["none", "fast", "full"], default="fast",
                   help="validation level (full decodes every video)")
    f.add_argument("--json", action="store_true", help="print the summary as JSON")
    f.set_defaults(func=_info)


def _add_speech_options(s) -> None:
    """The options of :class:`talkinghead.corpus.presets.SpeakerOptions`, each defaulting to the preset's."""
    from talkinghead.corpus.presets import PRESETS

    g = s.add_argument_group("speech and landmarks (each overrides the preset's value)")
    g.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="a named set of the options below; paper: the paper's corpus size (~82k frames for all "
                   "593 prompts), slower speech with lead-in/tail silences, tempo variation, prosody, tracker noise")
    g.add_argument("--duration-stretch", type=positive_float, default=None, metavar="F",
                   help="multiply every duration (Festival speaks slower; default 1, paper 1.4)")
    g.add_argument("--tempo-sd", type=nonnegative_float, default=None, metavar="SD",
                   help="per-utterance tempo spread, log-normal sd (default 0, paper 0.07)")
    g.add_argument("--lead-in", type=nonnegative_float, default=None, metavar="S",
                   help="mean silence before the speech in seconds, mouth at rest (default 0, paper 0.5)")
    g.add_argument("--tail", type=nonnegative_float, default=None, metavar="S",
                   help="mean silence after the speech in seconds (default 0, paper 0.65)")
    pro = g.add_mutually_exclusive_group()
    pro.add_argument("--prosody", dest="prosody", action="store_const", const=True, default=None,
                     help="prosodic emphasis (declination, pitch accents, brow raises) and slow expression drift")
    pro.add_argument("--no-prosody", dest="prosody", action="store_const", const=False, help="no prosody")
    g.add_argument("--landmark-noise", type=_landmark_noise, default=None, metavar="none|tracker|PX",
                   help="noise on the stored landmarks: none (exact), tracker (fitted from dlib on GRID clips) "
                   "or PX pixels of i.i.d. jitter; exact landmarks stay in truth/ (default none, paper tracker)")
    g.add_argument("--tracker", choices=["mediapipe"], default=None,
                   help="store the landmarks a real tracker finds on the rendered frames (optional extra)")
    from talkinghead.corpus.coarticulation import COARTICULATION

    g.add_argument("--coarticulation", choices=COARTICULATION, default=None,
                   help="articulation model: cohen-massaro (dominance blending, reach about two phones; the "
                   "default) or lookahead (look-ahead lip rounding over any number of consonants, vowel-to-vowel "
                   "carrier, speaking rate, phrase position; the paper preset's)")
    var = g.add_mutually_exclusive_group()
    var.add_argument("--variation", dest="variation", action="store_const", const=True, default=None,
                     help="label-independent variation: style, AR(1) noise, smile, accents, blinks, head motion "
                     "(the default)")
    var.add_argument("--no-variation", dest="variation", action="store_const", const=False,
                     help="none of it: the truth is the trajectory the labels alone determine")


def _landmark_noise(text: str) -> str:
    import argparse

    from talkinghead.corpus.presets import parse_landmark_noise

    try:
        return str(parse_landmark_noise(text))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def nonnegative_float(text: str) -> float:
    import argparse

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 <= v < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return v


def speech_from_args(args):
    """:class:`SpeakerOptions` of the parsed speech options (preset, then overrides)."""
    from talkinghead.corpus.presets import speaker_options

    noise = args.landmark_noise
    if args.tracker is not None and noise is None:
        noise = "none"  # the tracker's own landmarks replace the preset's noise model
    return speaker_options(args.preset, duration_stretch=args.duration_stretch, tempo_sd=args.tempo_sd,
                           lead_in=args.lead_in, tail=args.tail, prosody=args.prosody, landmark_noise=noise,
                           tracker=args.tracker, coarticulation=args.coarticulation, variation=args.variation)


def _synth(args) -> int:
    from talkinghead.corpus.build import synthesize_corpus

    t0 = time.perf_counter()
    try:
        speech = speech_from_args(args)
    except ValueError as exc:
        print(f"talkinghead: error: {exc}")
        return 2
    m = synthesize_corpus(args.output, n_utterances=args.utterances, seed=args.seed, use_festival=args.festival,
                          jobs=args.jobs, video_format="frames" if args.frames else "mp4", crf=args.crf,
                          head_motion=not args.no_head_motion, blinks=not args.no_blinks,
                          overwrite=args.overwrite, resume=not args.overwrite, speech=speech,
                          progress=not args.no_progress)
    n = sum(u["n_frames"] for u in m["utterances"])
    dt = time.perf_counter() - t0
    print(f"wrote {len(m['utterances'])} utterances, {n} frames ({n / m['fps']:.1f} s) to {args.output} "
          f"in {dt:.1f} s ({n / dt:.0f} frames/s; audio: {'festival slt' if m['source']['festival'] else 'none'})")
    return 0


def _ingest(args) -> int:
    from talkinghead.corpus.ingest import cut_recording, ingest, read_alignment_file

    if args.cut:
        if args.alignments is None:
            print("talkinghead: error: --cut needs --alignments DIR (absolute sentence times)")
            return 2
        if len(args.videos) != 1:
            print("talkinghead: error: --cut takes exactly one video")
            return 2
        from talkinghead.aam.landmarks import read_landmark_sequence
        from talkinghead.corpus.ingest import ALIGNMENT_SUFFIXES, find_landmarks

        video = args.videos[0]
        files = sorted(p for p in args.alignments.iterdir() if p.suffix in ALIGNMENT_SUFFIXES)
        sentences = [(p.stem, read_alignment_file(p, args.time_scale, args.word_alignments)) for p in files]
        if args.landmarks is None:
            from talkinghead.corpus.trackers import get_tracker
            from talkinghead.video import iter_frames

            lm = get_tracker(args.tracker).track(iter_frames(video), str(video))
        else:
            lm = read_landmark_sequence(find_landmarks(args.landmarks, video.stem), n_points=68)
        m = cut_recording(video, sentences, args.output, lm, fps=args.fps, name=args.name, seed=args.seed,
                          overwrite=args.overwrite)
        print(f"cut {video} into {len(m['utterances'])} utterances in {args.output}")
        return 0
    if args.transcript is not None and len(args.videos) != 1:
        print(f"talkinghead: error: --transcript is the text of one video ({len(args.videos)} given): use "
              "--transcripts DIR of <id>.txt")
        return 2
    transcripts = args.transcript if args.transcript is not None else args.transcripts
    with max_seconds_hint():
        rep = ingest(args.videos, args.output, args.alignments, landmarks_dir=args.landmarks, tracker=args.tracker,
                     time_scale=args.time_scale, fps=args.fps, name=args.name, seed=args.seed,
                     overwrite=args.overwrite, resume=not args.overwrite, progress=not args.no_progress,
                     word_alignments=args.word_alignments, transcripts=transcripts, audio_dir=args.audio,
                     tier=args.tier, encoding=args.encoding, aligner=args.aligner,
                     max_mismatch="default" if args.max_mismatch is None else args.max_mismatch,
                     pose=args.pose, max_angle=args.max_angle, max_seconds=args.max_seconds)
    for line in rep.notes:
        print(line)
    from talkinghead.corpus.format import Corpus, read_manifest

    c = Corpus(args.output, read_manifest(args.output))
    if args.fractions is not None and tuple(c.manifest["split"].get("fractions") or ()) != args.fractions:
        c.resplit(args.seed, args.fractions)
        rep.manifest = c.manifest
    print(f"wrote {len(rep.manifest['utterances'])} utterances to {args.output}")
    for line in rep.summary(args.output).lines():
        print(line)
    _warn_empty_splits(c)
    return 0


def _resplit(args) -> int:
    from talkinghead.corpus.format import DEFAULT_FRACTIONS, Corpus, read_manifest

    c = Corpus(args.corpus, read_manifest(args.corpus))
    c.resplit(args.seed, args.fractions or DEFAULT_FRACTIONS)
    sizes = {k: len(c.manifest["split"][k]) for k in ("train", "valid", "test")}
    print(f"new split (seed {args.seed}) of {len(c)} utterances: train {sizes['train']}, valid {sizes['valid']}, "
          f"test {sizes['test']}")
    _warn_empty_splits(c)
    return 0


def _fractions(text: str) -> tuple[float, float, float]:
    """argparse type of ``--fractions``: ``"0.6,0.2,0.2"`` -> three non-negative numbers summing to 1."""
    import argparse
    import math

    try:
        parts = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected TRAIN,VALID,TEST fractions, got {text!r}") from None
    if len(parts) != 3 or not all(math.isfinite(p) and p >= 0 for p in parts) or abs(sum(parts) - 1) > 1e-6:
        raise argparse.ArgumentTypeError(f"expected three fractions >= 0 summing to 1, got {text!r}")
    return parts


def _warn_empty_splits(c) -> None:
    """A warning line for each empty split: a corpus too small for its fractions has no test
    (or validation) utterance, and evaluate (or early stopping) would have nothing to use."""
    import sys

    fr = c.manifest["split"].get("fractions") or [0.8, 0.1, 0.1]
    for k, use in (("test", "evaluate and compare have nothing to measure"),
                   ("valid", "early stopping watches the training loss")):
        if not c.split(k):
            print(f"warning: the {k} split of {c.root} is empty ({len(c)} utterances, fractions "
                  f"{'/'.join(f'{f:g}' for f in fr)}): {use}; give more utterances or other --fractions "
                  f"(corpus resplit {c.root} --seed N --fractions ...)", file=sys.stderr)


def _tracker_noise(args) -> int:
    from talkinghead.corpus.tracker_noise import TrackerNoiseModel, read_tracked_clips
    from talkinghead.fileio import write_json

    names, seqs = read_tracked_clips(args.clips)
    model = TrackerNoiseModel().mismatch(seqs, source=", ".join(str(c) for c in args.clips))
    obj = model.to_json()
    if args.output is None:
        print(json.dumps(obj, indent=2, sort_keys=True))
        return 0
    write_json(args.output, obj)
    print(f"fitted {len(seqs)} clips ({model.n_frames_} frames) -> {args.output}")
    for g, p in obj["groups"].items():
        print(f"  {g:9s} common sd {p['sigma_common']:.4f} rho {p['rho_common']:.2f}   "
              f"point sd {p['sigma_point']:.4f} rho {p['rho_point']:.2f}  (inter-ocular units)")
    return 0


def _info(args) -> int:
    from talkinghead.corpus.format import Corpus

    c = Corpus.open(args.corpus, validate=args.check)
    d = c.describe()
    if args.json:
        print(json.dumps(d, indent=2, sort_keys=True))
        return 0
    print(f"{d['name']}: {d['utterances']} utterances, {d['frames']} frames ({d['duration_s']} s) at {d['fps']} fps, "
          f"{d['frame_size'][0]}x{d['frame_size'][1]}, phone set {d['phone_set']}, {d['with_audio']} with audio")
    print(f"split (seed {d['split_seed']}): train {d['split']['train']}, valid {d['split']['valid']}, "
          f"test {d['split']['test']}")
    print(f"source: {d['source'].get('kind', '?')}; validation: {args.check} — OK")
    return 0
