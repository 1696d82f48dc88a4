"""``talkinghead train | synthesize | evaluate``: the subcommands of :mod:`talkinghead.system`.

Examples::

    talkinghead train corpus/ -o run/ --topology FBB --hidden 128
    talkinghead evaluate run/ --split test
    talkinghead synthesize run/ --text "Hello there." -o hello.mp4
    talkinghead synthesize run/ --alignment a0001.lab --audio a0001.wav --background bg.mp4 -o a0001.mp4

``talkinghead demo`` is :mod:`talkinghead.demo.cli`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from talkinghead._cliutil import examples, int_range, max_seconds_hint, positive_float
from talkinghead.labels.cli import max_seconds_option
from talkinghead.outputs import check_output
from talkinghead.system.rundir import run_corpus
from talkinghead.system.settings import TrainSettings
from talkinghead.video import DEFAULT_PRESET, X264_PRESETS


def register(subparsers) -> None:
    t = subparsers.add_parser("train", help="build the AAM, extract L/V and train the network on a corpus",
                              description="Section 4: AAM on the training split (or --aam), contextual labels L "
                              "and appearance vectors V (cached), a deep F/B network trained with early stopping on "
                              "the validation split. Writes aam.npz, model.npz, run.json and train/ (checkpoint, "
                              "history) into the run directory; an interrupted run resumes.",
                              epilog=examples("talkinghead train corpus/ -o run/ --topology FBB --hidden 128"))
    t.add_argument("corpus", type=Path, help="corpus directory (talkinghead corpus synth / ingest)")
    t.add_argument("-o", "--output", required=True, type=Path, help="run directory")
    t.add_argument("--aam", type=Path, default=None, help="use this AAM file instead of building one")
    TrainSettings.add_arguments(t.add_argument_group("training settings (talkinghead.system.TrainSettings)"))
    t.add_argument("--overwrite", action="store_true", help="replace a run with other settings in the directory")
    t.add_argument("--no-resume", action="store_true", help="start afresh even if a checkpoint exists")
    t.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    t.set_defaults(func=_train)

    s = subparsers.add_parser("synthesize",
                              help="text, an alignment or a recording -> talking-head video (with audio)",
                              description="Section 2: text -> Festival TTS -> alignment -> L -> network -> V -> "
                              "AAM reconstruction -> warp + stitch into a background video of the speaker.",
                              epilog=examples('talkinghead synthesize run/ --text "Hello there." -o hello.mp4',
                                              "talkinghead synthesize run/ --alignment a0001.lab --audio a0001.wav "
                                              "-o a0001.mp4"))
    s.add_argument("run", type=Path, help="run directory written by 'talkinghead train' (model.npz + aam.npz) or "
                   "'talkinghead baseline train' (hmm.npz + aam.npz)")
    src = s.add_mutually_exclusive_group()
    src.add_argument("--text", help="text to speak (Festival; without it mean phone durations and no audio)")
    src.add_argument("--alignment", type=Path, help="phone alignment file of natural speech (.lab, TextGrid, ...)")
    s.add_argument("--time-scale", type=positive_float, default=1.0,
                   help="multiply --alignment times by this to get 100 ns units (GRID .align: 400)")
    s.add_argument("--word-alignments", action="store_true",
                   help="--alignment times words (GRID .align): spread each word's phones over its interval")
    max_seconds_option(s)
    s.add_argument("--audio", type=Path, help="audio to mux (default: the TTS audio for --text); alone, without "
                   "--text/--alignment: speech-driven synthesis from this recording (a model trained with --input audio)")
    s.add_argument("--background", type=Path,
                   help="background video/image with landmarks beside it (default: the longest training "
                   "utterance of the run's corpus)")
    s.add_argument("--corpus", type=Path, help="corpus for the background (default: the run's training corpus)")
    s.add_argument("--utterance", help="corpus utterance id to use as background")
    s.add_argument("--tts", choices=("auto", "festival", "durations"), default="auto",
                   help="timings for --text: festival (speech + timings), durations (mean phone durations, no "
                   "audio) or auto (festival when installed; default)")
    s.add_argument("--truth", type=Path, help="a video shown as a left panel (side by side)")
    s.add_argument("--blend", default="feather", choices=("feather", "colour", "poisson", "paste"),
                   help="how to stitch the face in (default: feather)")
    s.add_argument("-o", "--output", required=True, type=Path,
                   help="output .mp4/.mkv/.mov (with audio), .gif, or a directory for PNG frames")
    s.add_argument("--save-params", type=Path, help="also write the predicted V (T, n_a) as .npy")
    s.add_argument("--crf", type=int_range(0, 51), default=18, help="x264 quality, 0..51 (default 18, visually lossless)")
    s.add_argument("--preset", default=DEFAULT_PRESET, choices=X264_PRESETS, metavar="PRESET",
                   help=f"x264 preset: encoding speed against file size (default {DEFAULT_PRESET})")
    s.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    s.set_defaults(func=_synthesize)

    e = subparsers.add_parser("evaluate", help="Table 3 metrics of a trained run on a corpus split",
                              description="Shape / texture / appearance RMSE and correlation (Eqs. 16-19 as printed: "
                              "per-frame roots and per-frame correlations averaged over frames; see docs/guide.md) "
                              "of the network and of frame-wise baselines, with the pooled readings beside them.",
                              epilog=examples("talkinghead evaluate run/ --split test",
                                              "talkinghead evaluate run/ --json -o metrics.json"))
    e.add_argument("run", type=Path, help="run directory (model.npz or hmm.npz, + aam.npz)")
    e.add_argument("--corpus", type=Path, help="corpus (default: the run's training corpus)")
    e.add_argument("--split", choices=("train", "valid", "test"), default="test",
                   help="the corpus split to measure (default test)")
    e.add_argument("--no-baselines", action="store_true", help="only the network")
    e.add_argument("--chunk", type=int_range(1), default=None,
                   help="run the network latency-controlled with chunks of this many frames, as streaming "
                   "would (default: the model's own setting; with --lookahead alone: 1)")
    e.add_argument("--lookahead", type=int_range(0), default=None,
                   help="with --chunk: future frames the reverse direction reads past each chunk (default 0)")
    e.add_argument("--split-from-corpus", action="store_true",
                   help="measure the corpus's split even when it holds utterances the run was trained on "
                   "(after 'corpus resplit'; a warning says so)")
    e.add_argument("--json", action="store_true", help="print the metrics as JSON")
    e.add_argument("-o", "--output", type=Path, help="also write the metrics to this JSON file")
    e.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    e.set_defaults(func=_evaluate)


#: The other readings of the metrics, printed under the table of Eqs. 16-19 (see talkinghead.evaluate).
OTHER_READINGS = ("pooled_shape_rmse", "pooled_texture_rmse", "pooled_appearance_rmse", "correlation_per_dim",
                  "shape_param_rmse", "texture_param_rmse")


def print_sync(rows) -> None:
    """The lip-sync measure of each system (rows of :func:`talkinghead.system.evaluate`), if any."""
    rows = {n: r for n, r in rows.items() if r.get("sync_offset_ms") is not None}
    if not rows:
        return
    rec = next(iter(rows.values())).get("sync_recorded_offset_ms")
    print("lip sync (mouth opening of V by Eq. 7 against the audio's MFCCs; offset > 0: the video lags; "
          "medians over the utterances):")
    width = max(len(n) for n in rows)
    for n, r in rows.items():
        print(f"  {n.ljust(width)}  offset {r['sync_offset_ms']:+5.0f} ms  confidence {r['sync_confidence']:.3f}")
    if rec is not None:
        print(f"  {'(recorded video)'.ljust(width)}  offset {rec:+5.0f} ms")


def print_table(rows) -> None:
    from talkinghead.evaluate import format_table

    print("Eqs. 16-19 per frame (shape: pixels of the normalised frame; texture: 8-bit units; "
          "RMSE lower is better, correlation higher):")
    print(format_table(rows))
    print("other readings (pooled RMSE, per-dimension correlation, RMSE of the AAM parameters):")
    print(format_table(rows, OTHER_READINGS))
    from talkinghead.corpus.oracle import CAPTION, is_oracle_row

    if any(is_oracle_row(n, r) for n, r in rows.items()):
        print(CAPTION)


def _train(args) -> int:
    from talkinghead.system import train

    settings = TrainSettings.from_args(args)
    res = train(args.corpus, args.output, settings, aam=args.aam, resume=not args.no_resume,
                overwrite=args.overwrite, progress=not args.no_progress)
    best = res.history[res.best_epoch - 1] if res.history and res.best_epoch else {}
    print(f"trained {res.name} on {res.n_train} utterances ({res.n_valid} validation): best epoch "
          f"{res.best_epoch} of {res.n_epochs}" + (f", validation RMSE of V {best['val_rmse']:.4g} (AAM parameter "
                                                   "units)"
                                                   if best.get("val_rmse") is not None else "")
          + f"; {res.n_params} parameters, recipe {settings.recipe}; {res.seconds:.1f} s")
    print(f"wrote {res.model_path}, {res.aam_path}, {res.history_path}")
    return 0


def _synthesize(args) -> int:
    from talkinghead.fileio import save_npy
    from talkinghead.system import load_run, open_corpus, synthesize

    run_files = [args.run / n for n in ("model.npz", "hmm.npz", "aam.npz", "aam.json", "run.json")]
    inputs = {"RUN": run_files, "--background": args.background, "--alignment": args.alignment,
              "--audio": args.audio, "--truth": args.truth}
    check_output(args.output, inputs)
    if args.save_params:
        check_output(args.save_params, inputs, suffixes=(".npy",), kind="parameter file", option="--save-params")
    model, aam = load_run(args.run)
    if args.background is not None:
        background = args.background
    else:
        c = open_corpus(run_corpus(model, args.corpus))
        if args.utterance and args.utterance not in {u.id for u in c}:
            from talkinghead.errors import CorpusError

            raise CorpusError(f"the corpus has no utterance {args.utterance!r}", c.root)
        background = c[args.utterance] if args.utterance else max(c.split("train") or list(c),
                                                                   key=lambda u: u.n_frames)
        check_output(args.output, {"--corpus": c.root})  # not over (or into) the background's corpus
    source = args.text if args.text is not None else args.alignment
    t0 = time.perf_counter()
    if source is None:
        if args.audio is None:
            from talkinghead.errors import TalkingHeadError

            raise TalkingHeadError("give --text, --alignment or --audio (a recording, for a model trained on audio)")
        from talkinghead.system.synthesis import synthesize_from_audio

        r = synthesize_from_audio(model, aam, args.audio, background, args.output, blend=args.blend, crf=args.crf,
                                  preset=args.preset, progress=not args.no_progress)
        if args.save_params:
            save_npy(args.save_params, r.V)
        print(f"wrote {r.path}: {r.n_frames} frames ({r.n_frames / 25.0:.2f} s at 25 fps) from the recording "
              f"{args.audio}, in {time.perf_counter() - t0:.1f} s")
        return 0
    with max_seconds_hint():
        r = synthesize(model, aam, source, background, args.output, audio=args.audio, tts=args.tts,
                       truth=args.truth, blend=args.blend, crf=args.crf, preset=args.preset,
                       progress=not args.no_progress, time_scale=args.time_scale,
                       word_alignments=args.word_alignments, max_seconds=args.max_seconds)
    if args.save_params:
        save_npy(args.save_params, r.V)
    print(f"wrote {r.path}: {r.n_frames} frames ({r.n_frames / 25.0:.2f} s at 25 fps), "
          f"{'with' if r.audio else 'without'} audio, in {time.perf_counter() - t0:.1f} s")
    return 0


def _evaluate(args) -> int:
    from talkinghead.fileio import write_json
    from talkinghead.system import evaluate, load_run

    model, aam = load_run(args.run)
    if args.output:
        check_output(args.output, {"RUN": [args.run / n for n in ("model.npz", "hmm.npz", "aam.npz", "run.json")],
                                   "--corpus": args.corpus}, suffixes=(".json",), kind="metrics file")
    rows = evaluate(model, aam, run_corpus(model, args.corpus), args.split, baselines=not args.no_baselines,
                    progress=not args.no_progress, split_from_corpus=args.split_from_corpus,
                    chunking=None if args.chunk is None and args.lookahead is None
                    else (args.chunk or 1, args.lookahead or 0))
    if args.output:
        write_json(args.output, rows)
    if args.json:
        print(json.dumps(rows, indent=2, sort_keys=True))
    else:
        n = next(iter(rows.values()))
        print(f"{args.split} split: {n['n_utterances']} utterances, {n['n_frames']} frames")
        print_table(rows)
        print_sync(rows)
    return 0

