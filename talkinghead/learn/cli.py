"""``talkinghead learn``: the BPTT exercises with their grader, and the bug hunt.

    talkinghead learn start DIR [--solutions]                 write DIR/lstm_exercises.py
    talkinghead learn check [EXERCISE ...] [--file F | --solutions]
    talkinghead learn list
    talkinghead learn hunt start DIR [--seed N] | report DIR | hint DIR | answer DIR LINE | reveal DIR
    talkinghead learn hunt next DIR [--seed N] | status DIR       the next round; every round's score

``check`` exits with 0 when every graded exercise passes and 1 otherwise; ``hunt answer`` with 0
for the right line and 1 for a wrong one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from talkinghead._cliutil import examples, int_range

EXAMPLES = examples("talkinghead learn start my_bptt/", "talkinghead learn hunt start hunt/ --seed 7")


def register(subparsers) -> None:
    from talkinghead.learn.grader import EXERCISES
    from talkinghead.learn.workspace import FILENAME

    p = subparsers.add_parser(
        "learn", help="BPTT exercises to start, check and list, graded by the library; hunt: find a bug planted in a copy of the reference",
        description="Exercises: write an LSTM step forward and backward, the reverse direction over a padded "
        "batch, a BLSTM layer's concatenated output, the dense layer with the SSE loss and a momentum step; the grader compares every tensor with "
        "the expected values and central differences and says what is wrong.  Bug hunt: find the line of a "
        "hidden bug in a copy of talkinghead/nn/reference.py from its gradient-check report.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="learn_command", metavar="ACTION", required=True)

    s = sub.add_parser("start", help=f"write the exercise file DIR/{FILENAME}",
                       epilog=examples("talkinghead learn start my_bptt/", "talkinghead learn start --solutions key/"))
    s.add_argument("directory", type=Path, metavar="DIR", help="directory for the exercise file (created if needed)")
    s.add_argument("--solutions", action="store_true", help="the instructor's copy, with the solutions")
    s.add_argument("--force", action="store_true", help="overwrite an existing exercise file")
    s.set_defaults(func=_start)

    c = sub.add_parser("check", help="grade exercises (default: all)", epilog=examples(
        "talkinghead learn check --file my_bptt/lstm_exercises.py",
        "talkinghead learn check step_backward --file my_bptt/lstm_exercises.py"))
    c.add_argument("exercises", nargs="*", metavar="EXERCISE",
                   help=f"one or more of {', '.join(EXERCISES)} (default: all)")
    src = c.add_mutually_exclusive_group()
    src.add_argument("--file", type=Path, default=Path(FILENAME),
                     help=f"the student's exercise file (default ./{FILENAME})")
    src.add_argument("--solutions", action="store_true", help="grade the built-in solutions (for instructors)")
    c.set_defaults(func=_check)

    ls = sub.add_parser("list", help="the exercises, in order", epilog=examples("talkinghead learn list"))
    ls.set_defaults(func=_list)

    h = sub.add_parser("hunt", help="the bug hunt: start, report, hint, answer, reveal, next, status",
                       epilog=examples("talkinghead learn hunt start hunt/ --seed 7", "talkinghead learn hunt report hunt/"))
    hs = h.add_subparsers(dest="hunt_command", metavar="STEP", required=True)
    a = hs.add_parser("start", help="plant a hidden bug in DIR/reference.py",
                      epilog=examples("talkinghead learn hunt start hunt/ --seed 7"))
    a.add_argument("directory", type=Path, metavar="DIR", help="directory of the hunt (created if needed)")
    a.add_argument("--seed", type=int_range(0), default=None, help="the seed that picks the bug (default: a fresh one, recorded)")
    a.add_argument("--force", action="store_true", help="start over in a directory with a hunt")
    a.set_defaults(func=_hunt_start)
    n = hs.add_parser("next", help="the next round: plant a new bug in DIR/reference.py (the current round must be over)",
                      epilog=examples("talkinghead learn hunt next hunt/"))
    n.add_argument("directory", type=Path, metavar="DIR", help="directory of the hunt")
    n.add_argument("--seed", type=int_range(0), default=None,
                   help="the seed that picks the bug (default: drawn from the seeds played, a bug not played yet)")
    n.set_defaults(func=_hunt_next)
    for name, text in [("report", "the gradient-check report of DIR/reference.py"),
                       ("hint", "a hint (20 points)"), ("reveal", "give up: show the bug (score 0)"),
                       ("status", "every round's seed, answers, hints and score, and the total")]:
        q = hs.add_parser(name, help=text, epilog=examples(f"talkinghead learn hunt {name} hunt/"))
        q.add_argument("directory", type=Path, metavar="DIR", help="directory of the hunt")
        q.set_defaults(func=globals()[f"_hunt_{name}"])
    q = hs.add_parser("answer", help="answer with a line number of DIR/reference.py",
                      epilog=examples("talkinghead learn hunt answer hunt/ 93"))
    q.add_argument("directory", type=Path, metavar="DIR", help="directory of the hunt")
    q.add_argument("line", type=int_range(1), metavar="LINE", help="the line of DIR/reference.py with the bug")
    q.set_defaults(func=_hunt_answer)


def _start(args) -> int:
    from talkinghead.learn.workspace import write_workspace

    path = write_workspace(args.directory, solutions=args.solutions, overwrite=args.force)
    what = "the exercises with their solutions" if args.solutions else "the exercises"
    print(f"wrote {path} ({what}); grade it with: talkinghead learn check --file {path}")
    return 0


def _check(args) -> int:
    from talkinghead.learn.grader import grade_all
    from talkinghead.learn.workspace import load_module, solutions_module

    from talkinghead.errors import ExerciseError
    from talkinghead.learn.grader import EXERCISES

    unknown = [e for e in args.exercises if e not in EXERCISES]
    if unknown:
        raise ExerciseError(f"unknown exercise {unknown[0]!r}; the exercises are {', '.join(EXERCISES)}")
    module = solutions_module() if args.solutions else load_module(args.file)
    results = grade_all(module, args.exercises or None)
    for r in results:
        print(r, end="\n\n")
    done = sum(r.passed for r in results)
    print(f"{done} of {len(results)} exercises passed")
    return 0 if done == len(results) else 1


def _list(args) -> int:
    from talkinghead.learn.grader import EXERCISES

    for ex in EXERCISES.values():
        print(f"{ex.name:<14} {ex.title} [{', '.join(ex.functions)}]")
    return 0


def _hunt_start(args) -> int:
    from talkinghead.learn import hunt

    state = hunt.start(args.directory, seed=args.seed, overwrite=args.force)
    print(f"planted one bug in {args.directory / 'reference.py'} (seed {state['seed']}).\n"
          f"  see what is wrong:  talkinghead learn hunt report {args.directory}\n"
          f"  answer with a line: talkinghead learn hunt answer {args.directory} LINE")
    return 0


def _hunt_next(args) -> int:
    from talkinghead.learn import hunt

    r = hunt.next_round(args.directory, seed=args.seed)
    n = len(hunt.status(args.directory)["rounds"])
    print(f"round {n}: planted a new bug in {args.directory / 'reference.py'} (seed {r['seed']}).\n"
          f"  see what is wrong:  talkinghead learn hunt report {args.directory}")
    return 0


def _hunt_report(args) -> int:
    from talkinghead.learn import hunt

    print(hunt.report(args.directory))
    return 0


def _hunt_hint(args) -> int:
    from talkinghead.learn import hunt

    print(hunt.hint(args.directory))
    return 0


def _hunt_reveal(args) -> int:
    from talkinghead.learn import hunt

    print(hunt.reveal(args.directory))
    return 0


def _hunt_status(args) -> int:
    from talkinghead.learn import hunt

    s = hunt.status(args.directory)
    for r in s["rounds"]:
        print(f"round {r['round']}: seed {r['seed']}, {r['status']}, wrong answers {r['wrong'] or 'none'}, "
              f"hints {r['hints']}, score {r['score']}")
    print(hunt.total_text(s["rounds"]))
    return 0


def _hunt_answer(args) -> int:
    from talkinghead.learn import hunt

    right, text = hunt.answer(args.directory, args.line)
    print(text)
    return 0 if right else 1
