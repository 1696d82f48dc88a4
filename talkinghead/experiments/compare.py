"""``talkinghead compare``: the Table 3 analogue of Fan et al. (2015) for any number of runs.

Every run (network or HMM baseline, :func:`talkinghead.system.load_run`) is scored on one split
of one corpus with the four metrics of :mod:`talkinghead.evaluate` (Eqs. 16–19), next to the
frame-wise baselines (:func:`talkinghead.system.evaluate`) and the paper's own rows
(:data:`talkinghead.evaluate.PAPER_TABLE3`).  The runs must share one AAM — otherwise their
numbers are in different units — and a comparison across AAMs is refused, naming both
fingerprints.

Output: a Markdown table on stdout and, with ``-o table3.json``, the JSON
``{system name: {metric: value}}`` plus the same table in ``table3.md``.

Example::

    talkinghead compare fbb128/ hmm/ --corpus corpus/ --split test -o table3.json
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

from talkinghead._cliutil import examples
from talkinghead.errors import AAMError

__all__ = ["compare_runs", "markdown_table", "register"]


def compare_runs(runs: Sequence, corpus, split: str = "test", baselines: bool = True, paper: bool = True,
                 progress: bool = False) -> dict[str, dict]:
    """``{system name: {metric: value}}`` for each run directory in ``runs`` (in order), then the
    frame-wise baselines (fitted on the training split with the first run's labels) and the
    paper's rows.  A name used twice gets its run directory appended."""
    import talkinghead.hmm.model  # noqa: F401  (registers the reader of hmm.npz runs with load_run)
    from talkinghead.corpus.features import aam_fingerprint
    from talkinghead.evaluate import METRICS, PAPER_TABLE3
    from talkinghead.system import evaluate, load_run, open_corpus

    if not runs:
        raise ValueError("give at least one run directory")
    c = open_corpus(corpus)
    loaded = [(Path(r), *load_run(r)) for r in runs]
    first_dir, _, first_aam = loaded[0]
    fp0 = aam_fingerprint(first_aam)
    for d, _, aam in loaded[1:]:
        if aam_fingerprint(aam) != fp0:
            raise AAMError(f"{first_dir} uses AAM {fp0} but {d} uses AAM {aam_fingerprint(aam)}: their appearance "
                           "vectors are not comparable (train the baseline on the network run's AAM: 'talkinghead "
                           "baseline train CORPUS --like NET_RUN')")
    rows: dict[str, dict] = {}
    extra: dict[str, dict] = {}
    for k, (d, model, aam) in enumerate(loaded):
        name = ((model.meta or {}).get("pipeline") or {}).get("name") or d.name
        if name in rows:
            name = f"{name} ({d})"
        got = evaluate(model, aam, c, split, baselines=baselines and k == 0, name=name, progress=progress)
        rows[name] = got.pop(name)
        extra.update(got)
    rows.update(extra)
    table = {n: {m: r.get(m) for m in METRICS} for n, r in rows.items()}
    if paper:
        table.update({n: dict(r) for n, r in PAPER_TABLE3.items()})
    for n, r in rows.items():
        table[n]["n_frames"] = r.get("n_frames")
    return table


def markdown_table(table: Mapping[str, Mapping[str, float]]) -> str:
    """The Table 3 layout in Markdown: one row per system, the four metrics to three decimals."""
    from talkinghead.evaluate import METRICS

    heads = ["system", "shape RMSE", "texture RMSE", "appearance RMSE", "correlation"]
    out = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for name, r in table.items():
        cells = []
        for m in METRICS:
            v = r.get(m)
            cells.append("–" if v is None or not math.isfinite(v) else f"{v:.3f}")
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def register(subparsers) -> None:
    p = subparsers.add_parser("compare", help="Table 3 analogue: the metrics of several runs side by side",
                              description="Shape / texture / appearance RMSE and correlation (Eqs. 16-19) of "
                              "each run (network or HMM baseline) on one corpus split, with the frame-wise "
                              "baselines and the paper's Table 3 rows. The runs must share one AAM.",
                              epilog=examples("talkinghead compare fbb128/ hmm/ --corpus corpus/ -o table3.json"))
    p.add_argument("runs", nargs="+", type=Path, help="run directories (talkinghead train / baseline train)")
    p.add_argument("--corpus", required=True, type=Path, help="corpus directory")
    p.add_argument("--split", choices=("train", "valid", "test"), default="test",
                   help="the corpus split to measure (default test)")
    p.add_argument("--no-baselines", action="store_true", help="leave out the frame-wise baselines")
    p.add_argument("--no-paper", action="store_true", help="leave out the paper's rows")
    p.add_argument("-o", "--output", type=Path, help="write the JSON here (and the Markdown beside it, .md)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars (for logs and scripts)")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from talkinghead.fileio import atomic_write, write_json
    from talkinghead.outputs import check_output

    if args.output:
        inputs = {"RUN": [Path(r) for r in args.runs] + [Path(r) / "model.npz" for r in args.runs],
                  "--corpus": args.corpus}
        check_output(args.output, inputs, suffixes=(".json",), kind="comparison table")
        check_output(Path(args.output).with_suffix(".md"), inputs, kind="comparison table")
    table = compare_runs(args.runs, args.corpus, args.split, baselines=not args.no_baselines,
                         paper=not args.no_paper, progress=not args.no_progress)
    md = markdown_table(table)
    n = next(iter(table.values())).get("n_frames")
    print(f"{args.split} split of {args.corpus}: {n} frames (paper rows: the paper's own data)\n")
    print(md)
    if args.output:
        write_json(args.output, {k: {m: v for m, v in r.items() if m != "n_frames"} for k, r in table.items()})
        with atomic_write(Path(args.output).with_suffix(".md"), "w") as fh:
            fh.write(md + "\n")
        print(f"\nwrote {args.output} and {Path(args.output).with_suffix('.md')}")
    return 0
