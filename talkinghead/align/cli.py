"""``talkinghead align CLIP --transcript TEXT -o OUT``: force-align one recording to its transcript.

Writes the phone alignment as HTK ``.lab`` or, for ``.TextGrid``, a Praat TextGrid with a phones and
a words tier; prints the words, the pauses and the mismatch of transcript and audio (see :mod:`talkinghead.align.sphinx`).
"""

from __future__ import annotations

from pathlib import Path

from talkinghead._cliutil import examples, float_range


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "align", help="force-align a recording's audio to its transcript (pocketsphinx; the align extra)",
        description="Align the audio of a video or audio file to what it says (pocketsphinx 5.1.1 with its "
        "US English model and CMUdict; Festival pronounces other words), write the phones as .lab or "
        "Praat .TextGrid, and report the mismatch of the transcript and the audio.",
        epilog=examples('talkinghead align clip.mp4 --transcript "set white with p two soon" -o clip.TextGrid',
                        "talkinghead align clip.mp4 --transcript-file clip.txt -o clip.lab"))
    p.add_argument("clip", type=Path, help="video or audio file (any rate and channel count ffmpeg reads)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--transcript", metavar="TEXT", help="what the clip says")
    src.add_argument("--transcript-file", type=Path, metavar="FILE", help="a UTF-8 text file of what it says")
    p.add_argument("-o", "--output", type=Path, required=True, help="alignment to write: .lab or .TextGrid")
    p.add_argument("--max-mismatch", type=float_range(0, low_inclusive=True), default=None, metavar="F",
                   help="refuse a transcript whose mismatch with the audio is above F (default: the calibrated threshold)")
    p.set_defaults(func=run)


def run(args) -> int:
    from talkinghead.align import DEFAULT_MAX_MISMATCH, PocketsphinxAligner, align_clip, read_transcript
    from talkinghead.labels import write_lab, write_textgrid
    from talkinghead.outputs import check_output

    check_output(args.output, {"CLIP": args.clip, "--transcript-file": args.transcript_file},
                 suffixes=(".lab", ".textgrid"), kind="alignment")
    words = read_transcript(args.transcript_file) if args.transcript_file else args.transcript
    aligner = PocketsphinxAligner(max_mismatch=DEFAULT_MAX_MISMATCH if args.max_mismatch is None else args.max_mismatch)
    r = align_clip(args.clip, words, aligner)
    if args.output.suffix.lower() == ".textgrid":
        write_textgrid(r.alignment, args.output)
    else:
        write_lab(r.alignment, args.output)
    print(f"{args.clip}: {r.summary()} ({r.n_frames / 100:.2f} s of audio, {r.cpu_s:.2f} s CPU)")
    print("words: " + " ".join(f"{w.phone}[{w.start / 1e7:.2f}-{w.end / 1e7:.2f}]" for w in r.alignment.words))
    print(f"wrote {args.output}")
    return 0
