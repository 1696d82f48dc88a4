"""``talkinghead compare``: the Table 3 analogue of Fan et al. (2015) for any number of runs.

Every run (network or HMM baseline, :func:`talkinghead.system.load_run`) is scored on one split
of one corpus with the four metrics of :mod:`talkinghead.evaluate` (Eqs. 16–19), next to the
frame-wise baselines (:func:`talkinghead.system.evaluate`) and the paper's own rows
(:data:`talkinghead.evaluate.PAPER_TABLE3`).  The runs must share one AAM — otherwise their
numbers are in different units — and a comparison across AAMs is refused, naming both
fingerprints.

Rows marked as oracles ("oracle", "oracle ±1 phone", :mod:`talkinghead.corpus.oracle`) appear
whenever the corpus stores them: they are the synthetic speaker's own label-driven trajectories,
not systems, and a system that beats the ±1-phone oracle has demonstrably used longer context.

**Intervals.** For every pair of rows measured here (runs, baselines and oracles; not the paper's
rows, whose utterances we do not have) and every metric, :func:`pair_intervals` gives the
difference on the split and its paired bootstrap 95 % interval over the split's utterances
(:func:`talkinghead.evaluate.paired_bootstrap`, seeded), and says whether it excludes 0.

Output: the Markdown tables on stdout and, with ``-o table3.json``, the JSON
``{"format": "talkinghead.compare", "systems": {name: {metric: value}}, "intervals": [...], ...}``
plus the same tables in ``table3.md``.

Example::

    talkinghead compare fbb128/ hmm/ --corpus corpus/ --split test -o table3.json
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

from talkinghead._cliutil import examples
from talkinghead.errors import AAMError

__all__ = ["Comparison", "compare", "compare_runs", "intervals_markdown", "markdown_table", "pair_intervals",
           "register"]

FORMAT = "talkinghead.compare"
VERSION = 2


@dataclass
class Comparison:
    """The result of :func:`compare`: ``table`` ``{name: {metric: value, "n_frames", ["oracle": True]}}``
    (runs, baselines, oracles, paper rows) and ``intervals`` (:func:`pair_intervals`)."""

    table: dict
    intervals: list
    split: str
    n_boot: int
    seed: int

    def to_dict(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "split": self.split, "n_boot": self.n_boot,
                "seed": self.seed, "systems": self.table, "order": list(self.table), "intervals": self.intervals}


def compare(runs: Sequence, corpus, split: str = "test", baselines: bool = True, paper: bool = True,
            progress: bool = False, oracles: bool = True, n_boot: int = 2000, seed: int = 0) -> Comparison:
    """Score each run directory in ``runs`` (in order), then the frame-wise baselines (fitted on the
    training split with the first run's labels), the oracles (when the corpus has them) and the
    paper's rows; with the paired bootstrap intervals of every pair of measured rows.  A name used
    twice gets its run directory appended."""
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
        got = evaluate(model, aam, c, split, baselines=baselines and k == 0, name=name, progress=progress,
                       oracles=oracles and k == 0, per_utterance=True)
        rows[name] = got.pop(name)
        extra.update(got)
    rows.update(extra)
    per_utt = {n: r.pop("per_utterance") for n, r in rows.items()}
    table = {n: {m: r.get(m) for m in METRICS} for n, r in rows.items()}
    for n, r in rows.items():
        if r.get("oracle"):
            table[n]["oracle"] = True
    if paper:
        table.update({n: dict(r) for n, r in PAPER_TABLE3.items()})
    for n, r in rows.items():
        table[n]["n_frames"] = r.get("n_frames")
    return Comparison(table, pair_intervals(per_utt, n_boot=n_boot, seed=seed), split, int(n_boot), int(seed))


def compare_runs(runs: Sequence, corpus, split: str = "test", baselines: bool = True, paper: bool = True,
                 progress: bool = False, oracles: bool = True) -> dict[str, dict]:
    """``{system name: {metric: value}}`` of :func:`compare` (without the intervals)."""
    return compare(runs, corpus, split, baselines, paper, progress, oracles, n_boot=1).table


def pair_intervals(per_utterance: Mapping[str, Mapping], n_boot: int = 2000, seed: int = 0,
                   level: float = 0.95) -> list[dict]:
    """For every pair ``(A, B)`` of systems (in order, A before B) and every metric of Table 3: the
    difference ``A − B`` and its paired bootstrap interval over the utterances
    (:func:`talkinghead.evaluate.paired_bootstrap`, the same ``seed`` for each) ->
    ``[{"a", "b", "metric", "difference", "low", "high", "excludes_zero"}]``.

    ``per_utterance`` ``{name: {"n_frames": [T_k], metric: [S_k]}}`` (all on the same utterances).
    For the RMSEs a negative difference means A is better, for the correlation a positive one.
    """
    from talkinghead.evaluate import METRICS, paired_bootstrap

    names = list(per_utterance)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            pa, pb = per_utterance[a], per_utterance[b]
            if pa["n_frames"] != pb["n_frames"]:
                raise ValueError(f"{a} and {b} were not measured on the same utterances")
            for m in METRICS:
                diff, lo, hi = paired_bootstrap(pa[m], pb[m], pa["n_frames"], n_boot=n_boot, seed=seed, level=level)
                out.append({"a": a, "b": b, "metric": m, "difference": diff, "low": lo, "high": hi,
                            "excludes_zero": bool(lo > 0 or hi < 0)})
    return out


def intervals_markdown(intervals: Sequence[Mapping], systems: Sequence[str] | None = None) -> str:
    """The intervals as a Markdown table: one row per pair, per metric ``difference [low, high]``,
    bold where the interval excludes 0.  ``systems``: only pairs of these."""
    from talkinghead.evaluate import METRICS

    heads = ["A − B", "shape RMSE", "texture RMSE", "appearance RMSE", "correlation"]
    out = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    pairs: dict[tuple, dict] = {}
    for iv in intervals:
        if systems is not None and not (iv["a"] in systems and iv["b"] in systems):
            continue
        pairs.setdefault((iv["a"], iv["b"]), {})[iv["metric"]] = iv
    for (a, b), by in pairs.items():
        cells = []
        for m in METRICS:
            iv = by.get(m)
            if iv is None:
                cells.append("–")
                continue
            text = f"{iv['difference']:+.3f} [{iv['low']:+.3f}, {iv['high']:+.3f}]"
            cells.append(f"**{text}**" if iv["excludes_zero"] else text)
        out.append(f"| {a} − {b} | " + " | ".join(cells) + " |")
    return "\n".join(out)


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
        shown = f"*{name}*" if r.get("oracle") else name  # oracles are not systems: set apart
        out.append(f"| {shown} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def register(subparsers) -> None:
    from talkinghead._cliutil import int_range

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
    p.add_argument("--bootstrap", type=int_range(1), default=2000, metavar="N",
                   help="bootstrap resamples of the test utterances for the 95%% intervals (default 2000)")
    p.add_argument("--seed", type=int_range(0), default=0, help="seed of the bootstrap (default 0)")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from talkinghead.fileio import atomic_write, write_json
    from talkinghead.outputs import check_output

    if args.output:
        inputs = {"RUN": [Path(r) for r in args.runs] + [Path(r) / "model.npz" for r in args.runs],
                  "--corpus": args.corpus}
        check_output(args.output, inputs, suffixes=(".json",), kind="comparison table")
        check_output(Path(args.output).with_suffix(".md"), inputs, kind="comparison table")
    res = compare(args.runs, args.corpus, args.split, baselines=not args.no_baselines, paper=not args.no_paper,
                  progress=not args.no_progress, n_boot=args.bootstrap, seed=args.seed)
    md = report_markdown(res)
    n = next(iter(res.table.values())).get("n_frames")
    print(f"{args.split} split of {args.corpus}: {n} frames (paper rows: the paper's own data)\n")
    print(md)
    if args.output:
        from talkinghead.experiments.provenance import provenance

        write_json(args.output, {**res.to_dict(), "provenance": provenance()})
        with atomic_write(Path(args.output).with_suffix(".md"), "w") as fh:
            fh.write(md + "\n")
        print(f"\nwrote {args.output} and {Path(args.output).with_suffix('.md')}")
    return 0


def report_markdown(res: Comparison) -> str:
    """The Table 3 analogue, its caption (oracles), and the table of intervals."""
    from talkinghead.corpus.oracle import CAPTION

    parts = [markdown_table(res.table)]
    if any(r.get("oracle") for r in res.table.values()):
        parts.append(CAPTION)
    parts.append(f"Paired bootstrap 95 % intervals of A − B over the {res.split} utterances ({res.n_boot} "
                 f"resamples, seed {res.seed}); bold: the interval excludes 0. RMSE: negative = A better; "
                 "correlation: positive = A better.")
    parts.append(intervals_markdown(res.intervals))
    return "\n\n".join(parts)
