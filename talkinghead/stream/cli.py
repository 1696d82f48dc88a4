"""``talkinghead stream``: a talking head streamed from text, from alignment lines on stdin or from
speech, with the measured latency (input frame in -> video frame out) and real-time factor printed.

    talkinghead stream run/ --text "Hello there." -o hello.mp4 --realtime
    cat a0001.lab | talkinghead stream run/ --labels - --audio a0001.wav -o a0001.mp4
    talkinghead stream run-audio/ --speech me.wav -o me.mp4 --realtime
"""

from __future__ import annotations

import sys
from pathlib import Path

from talkinghead._cliutil import examples, int_range


def register(subparsers) -> None:
    s = subparsers.add_parser(
        "stream", help="stream a talking head from text, alignment lines or speech (latency-controlled BLSTM)",
        description="Frames are rendered as soon as their chunk plus the lookahead frames have arrived (Zhang et "
        "al. 2016's latency-controlled BLSTM): the video is written while the input still arrives. Prints the "
        "latency from each label frame in to its video frame out and the real-time factor of the compute.",
        epilog=examples('talkinghead stream run/ --text "Hello there." -o hello.mp4 --realtime',
                        "talkinghead stream run-audio/ --speech me.wav -o me.mp4 --realtime"))
    s.add_argument("run", type=Path, help="run directory (talkinghead train)")
    src = s.add_mutually_exclusive_group(required=True)
    src.add_argument("--text", help="text to speak (Festival; its audio is muxed)")
    src.add_argument("--labels", metavar="FILE|-",
                     help="HTK alignment lines 'start end phone' (100 ns), read as they arrive; - reads stdin")
    src.add_argument("--speech", type=Path, metavar="FILE",
                     help="a recording (WAV or any file with an audio track) for a model trained with --input "
                          "audio: fed in 10 ms blocks, at the microphone's rate with --realtime; the latency is "
                          "measured from the moment each frame's audio is in")
    s.add_argument("-o", "--output", type=Path, required=True, help="video (.mp4/.mkv/.mov/.gif) or PNG directory")
    s.add_argument("--audio", type=Path, default=None, help="audio to mux (with --labels)")
    s.add_argument("--chunk", type=int_range(1), default=None,
                   help="chunk in frames (default: the model's, or 1 for a whole-utterance model)")
    s.add_argument("--lookahead", type=int_range(0), default=None,
                   help="lookahead in frames (default: the model's, or 2 = 80 ms at 25 fps)")
    s.add_argument("--realtime", action="store_true",
                   help="feed text's label frames at 25 per second, as a live source would (latency then "
                        "includes the wait for the lookahead)")
    s.add_argument("--background", type=Path, default=None, help="background video/image with landmarks beside it")
    s.add_argument("--corpus", type=Path, default=None, help="corpus for the background (default: the model's)")
    s.set_defaults(func=_stream)


def _stream(args) -> int:
    from talkinghead.stream.run import stream
    from talkinghead.system import load_run, open_corpus
    from talkinghead.system.rundir import run_corpus
    from talkinghead.system.synthesis import as_background

    model, aam = load_run(args.run)
    if args.background is not None:
        background = args.background
    else:
        c = open_corpus(run_corpus(model, args.corpus))
        background = max(c.split("train") or list(c), key=lambda u: u.n_frames)
    bg = as_background(background, aam, 25.0)
    lines = None
    if args.labels is not None:
        lines = sys.stdin if args.labels == "-" else open(args.labels, encoding="utf-8")
    speech = None
    if args.speech is not None:
        from talkinghead.video import read_audio

        speech = read_audio(args.speech)
    try:
        r = stream(model, aam, bg, args.output, text=args.text, lab_lines=lines, audio=args.audio,
                   chunk=args.chunk, lookahead=args.lookahead, realtime=args.realtime, speech=speech)
    finally:
        if lines is not None and lines is not sys.stdin:
            lines.close()
    print(f"wrote {r.path}: {r.n_frames} frames")
    print(r.stats.summary())
    if not args.realtime and (args.text is not None or speech is not None):
        wait = ""
        if speech is not None:
            from talkinghead.audio.inputs import input_settings

            st = input_settings(model.meta)[1]
            wait = (f"; speech also waits for the audio its features' deltas read, "
                    f"{st.delta_window * st.order * 40} ms at 25 fps" if st.order else "")
        print("(input fed as fast as it was taken: the latency is compute only; --realtime adds the wait for "
              f"the lookahead, {r.stats.lookahead * 40} ms at 25 fps{wait})")
    return 0
