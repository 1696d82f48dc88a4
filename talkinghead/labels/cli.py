"""``talkinghead labels FILE``: read an alignment, summarise it, optionally write L to ``.npy``.

Example::

    talkinghead labels arctic_a0001.lab --fps 25 --npy L.npy
"""

from __future__ import annotations

import argparse
import contextlib
import warnings

from talkinghead.errors import PhoneSetError
from talkinghead._cliutil import (examples, float_range, frame_rate, int_range, max_seconds_hint, positive_float)
from talkinghead.fileio import save_npy
from talkinghead.outputs import check_output
from talkinghead.labels.alignment import check_time_unit, scale_alignment
from talkinghead.labels.encode import (MAX_SECONDS, LabelWarning, check_duration, encode_frame_labels, frame_count,
                                       frame_labels)
from talkinghead.labels.phoneset import ALPHABETS, get_phone_set
from talkinghead.labels.readers import FORMATS, read_alignment
from talkinghead.labels.words import spread_words
from talkinghead.labels.writers import write_textgrid


def max_seconds_option(parser) -> None:
    """``--max-seconds``: the cap on one utterance's length (:func:`talkinghead.labels.encode.check_duration`)."""
    parser.add_argument("--max-seconds", type=positive_float, default=MAX_SECONDS,
                        help=f"refuse an alignment longer than this (default {MAX_SECONDS:g} s = 1 hour)")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "labels",
        help="read a phone alignment and encode it as frame-level labels L (Section 3.1)",
        description="Read an alignment (HTK/HTS .lab, Festival/ESPS xlabel or .segs, Praat TextGrid, MBROLA .pho, "
        "MLF), print a summary (phones, frames, warnings) and optionally write the (T, 3K+3) label matrix L.",
        epilog=examples("talkinghead labels arctic_a0001.lab --fps 25 --npy L.npy",
                        "talkinghead labels corpus/alignments/clip.lab --textgrid clip.TextGrid"),
    )
    p.add_argument("file", help="alignment file")
    p.add_argument("--fps", type=frame_rate, default=25.0, help="video frame rate (default 25)")
    p.add_argument("--time-scale", type=positive_float, default=1.0,
                   help="multiply the file's times by this to get 100 ns units (GRID .align: 400)")
    p.add_argument("--word-alignments", action="store_true",
                   help="the file times words (GRID .align): spread each word's phones over its interval")
    p.add_argument("--frames", type=int_range(1), default=None,
                   help="number of video frames T (default: from the alignment by --frame-rule)")
    p.add_argument("--frame-rule", choices=("ceil", "centres"), default="ceil",
                   help="frame count when --frames is not given: ceil(duration*fps) or frame centres inside")
    p.add_argument("--npy", metavar="OUT.npy", default=None, help="write L (float32) to this .npy file")
    p.add_argument("--textgrid", metavar="OUT.TextGrid", default=None,
                   help="write the alignment (after --time-scale / --word-alignments) as a Praat TextGrid: a phones "
                   "tier, and a words tier when the alignment has words")
    p.add_argument("--format", choices=FORMATS, default=None, help="file format (default: detect from content)")
    p.add_argument("--tier", default=None, help="TextGrid tier name (default: phones)")
    p.add_argument("--utterance", default=None, help="MLF entry to read")
    p.add_argument("--encoding", default=None, help="text encoding (default: UTF-8 / UTF-16 detection)")
    p.add_argument("--phone-set", default="arpabet", help="'arpabet' (default) or a phone-set file")
    p.add_argument("--alphabet", choices=ALPHABETS, default="auto", help="symbol alphabet (default: detect)")
    p.add_argument("--map", action="append", default=[], metavar="SYM=PHONE", type=_map_item,
                   help="explicit symbol mapping, repeatable (e.g. --map 'xx=sil')")
    p.add_argument("--states", choices=("auto", "thirds", "hts"), default="auto", help="state rule")
    p.add_argument("--keep-short-phones", action="store_true", help="give phones shorter than a frame one frame")
    max_seconds_option(p)
    p.add_argument("--tolerance", type=float_range(0, low_inclusive=True), default=0.2, help="seconds of length mismatch padded / cut")
    p.set_defaults(func=run)


def _map_item(text: str) -> tuple[str, str]:
    """argparse type of ``--map``: ``"SYM=PHONE"`` -> ``("SYM", "PHONE")``."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected SYM=PHONE, got {text!r}")
    k, v = text.split("=", 1)
    return k, v


@contextlib.contextmanager
def _phone_hint():
    """An unknown phone gets the options of this command that map it."""
    try:
        yield
    except PhoneSetError as exc:
        import re

        m = re.search(r"unknown phone '([^']*)'", str(exc))
        raise PhoneSetError(f"{exc}; map it with --map '{m[1] if m else 'SYM'}=PHONE' or give a phone set "
                            "with --phone-set FILE") from None


def run(args) -> int:
    if args.npy:
        check_output(args.npy, {"FILE": args.file}, suffixes=(".npy",), kind="label matrix", option="--npy")
    if args.textgrid:
        check_output(args.textgrid, {"FILE": args.file}, suffixes=(".textgrid",), kind="TextGrid",
                     option="--textgrid")
    al = read_alignment(args.file, format=args.format, tier=args.tier, utterance=args.utterance,
                        encoding=args.encoding)
    ps = get_phone_set(args.phone_set)
    if args.time_scale != 1:
        al = scale_alignment(al, args.time_scale)
    if args.word_alignments:
        al = spread_words(al, ps)
    if args.frames is None:
        check_time_unit(al)  # too fast to be speech: a unit error, not a 1-frame L
    n = args.frames if args.frames is not None else frame_count(al, args.fps, args.frame_rule)
    with max_seconds_hint():
        check_duration(al, n, args.fps, args.max_seconds)
    with warnings.catch_warnings(record=True) as caught, _phone_hint():
        warnings.simplefilter("always", LabelWarning)
        fl = frame_labels(al, n, args.fps, ps, alphabet=args.alphabet, mapping=dict(args.map),
                          states=args.states, keep_short_phones=args.keep_short_phones, tolerance=args.tolerance,
                          max_seconds=args.max_seconds)
    L = encode_frame_labels(fl)
    phones = [s.phone for s in fl.segments]
    print(f"file:      {args.file}")
    print(f"alignment: {al.summary()}")
    if al.words:
        print(f"words:     {len(al.words)}: " + " ".join(w.phone for w in al.words[:12])
              + (" ..." if len(al.words) > 12 else ""))
    print(f"phone set: {ps.name} (K={ps.K}); mapped: " + " ".join(phones[:20]) + (" ..." if len(phones) > 20 else ""))
    print(f"frames:    {n} at {args.fps:g} fps (ceil rule {frame_count(al, args.fps, 'ceil')}, "
          f"centres rule {frame_count(al, args.fps, 'centres')}); padded {fl.padded_frames}, "
          f"cut {fl.trimmed_seconds:.3f} s")
    print(f"L:         {L.shape[0]} x {L.shape[1]} float32 (3K+3 = {3 * ps.K + 3})")
    for w in caught:
        print(f"warning:   {w.message}")
    if args.npy:
        save_npy(args.npy, L)
        print(f"wrote:     {args.npy}")
    if args.textgrid:
        write_textgrid(al, args.textgrid)
        print(f"wrote:     {args.textgrid}")
    return 0
