"""The ``talkinghead`` command line.

Each subcommand lives next to the code it drives: a module listed in
:data:`COMMANDS` defines ``register(subparsers)``, which adds its parser and
sets ``func`` (a callable taking the parsed ``args`` and returning an exit code).
Benchmarks are subcommands of ``talkinghead bench``: each module in
:data:`BENCHMARKS` defines ``add_arguments(parser)`` and ``run(args) -> int``.

Errors of the library (:class:`talkinghead.errors.TalkingHeadError`), of the
file system (:class:`OSError`: a directory where a file was expected, no permission,
disk full) and of memory (:class:`MemoryError`: sizes too large for this machine) are
printed as one readable line and exit with status 2; ``--debug`` shows the traceback.
Ctrl-C prints ``talkinghead: interrupted`` and exits with status 130; SIGTERM (``kill``,
``timeout``) and SIGHUP (a closed terminal) stop a command the same way, with the same clean-up
(no temporary files left), print ``talkinghead: terminated (SIGTERM)`` and exit with 143 (129).

:func:`main` returns the status (for tests and for callers that embed the CLI);
:func:`run` is the console entry point, which exits with it.
"""

from __future__ import annotations

import argparse
import atexit
import importlib
import logging
import os
import signal
import sys
from pathlib import Path

from talkinghead import __version__
from talkinghead._cliutil import apply_formatter, examples
from talkinghead.errors import TalkingHeadError
from talkinghead.workers import TRACE_ENV, replaced_signal_handlers, trace

#: Modules that define ``register(subparsers)`` for one top-level subcommand each.
COMMANDS: list[str] = [
    "talkinghead.labels.cli",
    "talkinghead.align.cli",
    "talkinghead.aam.cli",
    "talkinghead.render.cli",
    "talkinghead.corpus.cli",
    "talkinghead.system.cli",
    "talkinghead.demo.cli",
    "talkinghead.experiments.sweep",
    "talkinghead.hmm.cli",
    "talkinghead.experiments.compare",
    "talkinghead.experiments.abtest",
    "talkinghead.experiments.results",
    "talkinghead.report.cli",
    "talkinghead.learn.cli",
    "talkinghead.stream.cli",
]

#: ``talkinghead bench NAME`` -> module defining ``add_arguments(parser)`` and ``run(args)``.
BENCHMARKS: dict[str, str] = {
    "aam": "talkinghead.aam.bench",
    "nn": "talkinghead.nn.bench",
    "render": "talkinghead.render.bench",
    "stream": "talkinghead.stream.bench",
}


def _add_bench(subparsers) -> None:
    p = subparsers.add_parser(
        "bench",
        help=f"run a benchmark ({', '.join(BENCHMARKS)}; timings are printed as ratios against a peer run in "
        "the same process)",
        epilog=examples("talkinghead bench nn --hidden 128", "talkinghead bench render --frames 300"),
        description="Benchmarks: each prints its timings and the ratio against a peer implementation "
        "(torch, menpo, scikit-image) measured in the same process when that peer is installed.",
    )
    sub = p.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name, modname in BENCHMARKS.items():
        mod = importlib.import_module(modname)
        bp = sub.add_parser(name, help=(mod.__doc__ or "").strip().splitlines()[0] if mod.__doc__ else None,
                            epilog=getattr(mod, "EXAMPLES", None) or examples(f"talkinghead bench {name}"))
        mod.add_arguments(bp)
        bp.set_defaults(func=mod.run)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (exposed for tests and documentation)."""
    parser = argparse.ArgumentParser(
        prog="talkinghead",
        description="Photo-real talking heads with deep bidirectional LSTMs (Fan et al., ICASSP 2015).",
        epilog=examples("talkinghead demo -o demo/", 'talkinghead synthesize demo/run --text "Hello there." -o hi.mp4'),
    )
    parser.add_argument("--version", action="version", version=f"talkinghead {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks for errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for modname in COMMANDS:
        importlib.import_module(modname).register(subparsers)
    if BENCHMARKS:
        _add_bench(subparsers)
    apply_formatter(parser)
    return parser


#: Options that set a size, named in the out-of-memory advice when the command has them.
SIZE_OPTIONS = (("--hidden", "hidden"), ("--batch-size", "batch_size"), ("--sample", "sample"),
                ("--aam-sample", "aam_sample"), ("--max-seconds", "max_seconds"),
                ("--max-background-frames", "max_background_frames"), ("--utterances", "utterances"))


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised like Ctrl-C's :class:`KeyboardInterrupt` so that the same unwinding
    (temporary files removed, workers killed: :mod:`talkinghead.fileio`, :mod:`talkinghead.workers`)
    runs; ``signum`` says which signal.  The exit status is ``128 + signum`` (143, 129), the shell's."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The signals that stop a command as Ctrl-C does (each only when not ignored, e.g. by ``nohup``).
STOP_SIGNALS = ("SIGTERM", "SIGHUP")


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def _stop_signals_as_interrupts():
    """While the command runs, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread (a
    signal ignored, e.g. by ``nohup``, stays ignored); the previous handlers come back afterwards
    (``main`` may run inside another program)."""
    return replaced_signal_handlers(STOP_SIGNALS, _raise_terminated, lambda old: old is not signal.SIG_IGN)


def _trace_exception(exc: BaseException) -> None:
    """:func:`talkinghead.workers.trace` the exception that ends the command and where it was raised."""
    if not os.environ.get(TRACE_ENV):
        return
    import traceback

    where = " <- ".join(f"{Path(f.filename).name}:{f.lineno} {f.name}"
                        for f in reversed(traceback.extract_tb(exc.__traceback__)[-4:]))
    trace(f"main: {type(exc).__name__}: {str(exc)[:200]!r} at {where}")


def main(argv: list[str] | None = None) -> int:
    import talkinghead.hmm.model  # noqa: F401  (registers the reader of hmm.npz: evaluate, synthesize take HMM runs)

    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if args.verbose < 2:  # libav's own lines ("moov atom not found") would print before our one-line error
        os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET, read when a capture opens
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        with _stop_signals_as_interrupts():
            return int(args.func(args) or 0)
    except TalkingHeadError as exc:
        _trace_exception(exc)
        if args.debug:
            raise
        print(f"talkinghead: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the file system refused: a directory given as a file, no permission, disk full
        _trace_exception(exc)
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"talkinghead: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError as exc:  # e.g. --hidden 100000: a (4H, H) weight matrix of 300 GB
        if args.debug:
            raise
        detail = f" ({exc})" if str(exc) else ""
        sizes = [opt for opt, dest in SIZE_OPTIONS if hasattr(args, dest)]
        hint = f"use smaller sizes ({', '.join(sizes)})" if sizes else "the input asks for more than this machine has"
        print(f"talkinghead: error: out of memory{detail}; {hint}", file=sys.stderr)
        return 2
    except Terminated as exc:
        _trace_exception(exc)
        print(f"talkinghead: terminated ({signal.Signals(exc.signum).name})", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt as exc:
        _trace_exception(exc)
        print("talkinghead: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    """The ``talkinghead`` executable: :func:`main`, then exit with its status.

    After Ctrl-C (status 130) the process leaves as soon as its exit handlers have run
    (:func:`atexit._run_exitfuncs`, which also ends what :mod:`multiprocessing` started),
    without the interpreter's finalisation.  By then the unwinding of the interrupted
    command has removed its temporary files and killed its workers
    (:mod:`talkinghead.workers`); what finalisation would still do is free memory and
    unload modules, which takes 0.1 s on a quiet machine and 1-4 s on a loaded one, longer
    than the 2 s a user waits for Ctrl-C to take effect.
    """
    status = main()
    if status == 130 or status in (128 + getattr(signal, n, 0) for n in STOP_SIGNALS):
        trace(f"run: status {status}, flushing")
        logging.shutdown()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing more can be said
                pass
        run_exitfuncs = getattr(atexit, "_run_exitfuncs", None)  # CPython's; absent elsewhere
        if run_exitfuncs is not None:
            trace("run: exit handlers")
            run_exitfuncs()
            trace("run: exit handlers done, leaving")
            os._exit(status)
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    run()
