"""``talkinghead results``: choose a configuration on validation, and build the results pages.

Two subcommands over the output directories of ``talkinghead sweep`` and the JSON files of
``talkinghead compare``; nothing here trains or measures anything.

``results select DIR...`` — **the choice of configuration uses the validation split alone.**
Each sweep directory is one setting of the training options (recipe, learning rate, epochs...);
each of its cells (topology, nodes) is a candidate.  :func:`choose` takes the candidate with the
best mean *validation* metric over its seeds (appearance RMSE, Eq. 18, by default: the RMSE of raw
V that the tables report) and only then reads the chosen candidate's test metrics.  The epochs are
chosen inside each job by early stopping on the validation split.

``results build DIR... -o docs/results.md`` — the results page as a product: one section per
sweep directory (Table 1/2 analogue with mean ± sd over seeds, its oracle rows and the
configuration chosen on validation) and per comparison (Table 3 analogue with its oracle rows and
paired bootstrap intervals), each under the command(s) that made it with the commit, the date and
a one-line machine description (:mod:`.provenance`), then the verdicts on the paper's claims
(:func:`claims`) computed from the same files.  The page says nothing its files do not.
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from talkinghead.errors import FileFormatError

__all__ = ["choose", "claims", "build_page", "load_source", "register", "select"]

HIGHER_IS_BETTER = {"correlation"}


# ----------------------------------------------------------------------------- reading the runs

def _read_json(path: Path):
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileFormatError("file is missing", path) from None
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"not readable JSON ({exc})", path) from exc


def load_source(path) -> dict:
    """One input of the page: a sweep directory (``sweep.json``, ``results.json``, optional
    ``oracles.json`` and ``provenance.json``) or a ``compare`` JSON file (or a directory holding it
    as ``results.json``) -> ``{"kind": "sweep" | "compare", "name", "path", ...}``."""
    p = Path(path)
    if p.is_dir() and (p / "sweep.json").exists():
        from talkinghead.experiments.sweep import PROVENANCE_NAME, RESULTS_NAME, read_oracles

        settings = _read_json(p / "sweep.json")
        rows = _read_json(p / RESULTS_NAME) if (p / RESULTS_NAME).exists() else []
        prov = _read_json(p / PROVENANCE_NAME) if (p / PROVENANCE_NAME).exists() else []
        aam = _read_json(p / "aam.json") if (p / "aam.json").exists() else {}
        return {"kind": "sweep", "name": p.name, "path": p, "settings": settings.get("settings", {}),
                "rows": rows, "oracles": read_oracles(p), "provenance": prov, "aam": aam}
    f = p / "results.json" if p.is_dir() else p
    doc = _read_json(f)
    if not isinstance(doc, dict) or doc.get("format") != "talkinghead.compare":
        raise FileFormatError("neither a sweep directory nor the JSON of talkinghead compare", p)
    return {"kind": "compare", "name": f.stem if f.name != "results.json" else f.parent.name, "path": f,
            "doc": doc, "provenance": [doc["provenance"]] if doc.get("provenance") else []}


# ----------------------------------------------------------------------------- the choice

def _better(metric: str, a: float, b: float) -> bool:
    return a > b if metric in HIGHER_IS_BETTER else a < b


def candidates(sources: Sequence[Mapping], metric: str = "appearance_rmse") -> list[dict]:
    """Every (sweep directory, topology, nodes) with its seeds' validation and test metrics:
    ``[{"sweep", "topology", "nodes", "seeds", "valid": [..], "test": {metric: [..]}, "train": {...}}]``.
    Jobs without validation metrics (an empty validation split, or made before they were kept)
    are left out."""
    from talkinghead.evaluate import METRICS

    out: dict[tuple, dict] = {}
    for src in sources:
        if src["kind"] != "sweep":
            continue
        for r in src["rows"]:
            vm = r.get("valid_metrics") or {}
            if vm.get(metric) is None:
                continue
            key = (src["name"], r["topology"], int(r["nodes"]))
            c = out.setdefault(key, {"sweep": src["name"], "topology": r["topology"], "nodes": int(r["nodes"]),
                                     "train": src["settings"].get("train", {}), "seeds": [], "valid": [],
                                     "test": {m: [] for m in METRICS}})
            c["seeds"].append(int(r["seed"]))
            c["valid"].append(float(vm[metric]))
            for m in METRICS:
                c["test"][m].append(r["metrics"].get(m))
    return list(out.values())


def choose(cands: Sequence[Mapping], metric: str = "appearance_rmse") -> dict:
    """The candidate with the best mean validation ``metric`` over its seeds (ties: the first).
    Only ``cand["valid"]`` is read to choose; the test metrics are carried along unread."""
    if not cands:
        raise ValueError("no candidate has validation metrics (sweep jobs need a validation split)")
    best = None
    for c in cands:
        mean = float(np.mean(c["valid"]))
        if best is None or _better(metric, mean, best[0]):
            best = (mean, c)
    return {**best[1], "valid_mean": best[0], "metric": metric}


def select(paths: Sequence, metric: str = "appearance_rmse", where=None) -> dict:
    """:func:`choose` over the sweep directories ``paths`` (``where(candidate) -> bool`` narrows
    the candidates, e.g. to one topology)."""
    cands = candidates([load_source(p) for p in paths], metric)
    if where is not None:
        cands = [c for c in cands if where(c)]
    return choose(cands, metric)


# ----------------------------------------------------------------------------- numbers as text

def _mean_sd(values) -> str:
    v = np.array([x for x in values if x is not None], dtype=np.float64)
    if not len(v):
        return "–"
    if len(v) == 1:
        return f"{v[0]:.3f}"
    return f"{v.mean():.3f} ± {v.std(ddof=1):.3f} (n={len(v)})"


def _provenance_lines(prov: Sequence[Mapping]) -> list[str]:
    if not prov:
        return ["(no provenance recorded)"]
    cmds = list(dict.fromkeys(p["command"] for p in prov))
    last = prov[-1]
    return ["```", *cmds, "```", "",
            f"Commit {last.get('commit', 'unknown')}, {last.get('date', '?')}; {last.get('machine', '?')}."]


def _train_text(train: Mapping) -> str:
    keys = ("recipe", "optimizer", "lr", "epochs", "patience", "batch_size", "targets", "stop_on")
    return ", ".join(f"{k} {train[k]}" for k in keys if train.get(k) is not None)


def _sweep_section(src: Mapping) -> list[str]:
    from talkinghead.experiments import table1

    out = [f"## Table 1 / Table 2 analogue: `{src['name']}`", ""]
    out += _provenance_lines(src["provenance"])
    corpus = src["settings"].get("corpus", {})
    facts = [f"Training options: {_train_text(src['settings'].get('train', {}))}."]
    if corpus:
        facts.append(f"Corpus: {corpus.get('utterances')} utterances, {corpus.get('frames'):,} frames at "
                     f"{corpus.get('fps'):g} fps.")
    aam = src.get("aam") or {}
    if aam.get("n_appearance"):
        facts.append(f"AAM: {aam.get('n_shape')} shape, {aam.get('n_texture')} texture, {aam['n_appearance']} "
                     f"appearance components from {aam.get('sample')} training frames.")
    out += ["", " ".join(facts), ""]
    if src["rows"]:
        out.append(table1.to_markdown(table1.summarise(src["rows"])).rstrip())
        out.append(table1.oracle_markdown(src["oracles"]).rstrip())
        out += ["", "| job | parameters | epochs (best) | seconds | valid appear. RMSE |", "|---|---|---|---|---|"]
        for r in src["rows"]:
            vm = (r.get("valid_metrics") or {}).get("appearance_rmse")
            out.append(f"| {r['name']} | {r['n_params']:,} | {r['epochs']} ({r['best_epoch']}) | {r['seconds']:.0f} | "
                       + ("–" if vm is None else f"{vm:.3f}") + " |")
    else:
        out.append("No finished job.")
    return out + [""]


def _compare_section(src: Mapping) -> list[str]:
    from talkinghead.corpus.oracle import CAPTION
    from talkinghead.experiments.compare import intervals_markdown, markdown_table

    doc = src["doc"]
    out = [f"## Table 3 analogue: `{src['name']}`", ""]
    out += _provenance_lines(src["provenance"])
    order = [n for n in doc.get("order", []) if n in doc["systems"]]
    systems = {n: doc["systems"][n] for n in order + [n for n in doc["systems"] if n not in order]}
    out += ["", markdown_table(systems)]
    if any(r.get("oracle") for r in doc["systems"].values()):
        out += ["", CAPTION]
    out += ["", f"Paired bootstrap 95 % intervals of A − B over the {doc['split']} utterances ({doc['n_boot']} "
            f"resamples, seed {doc['seed']}); bold: the interval excludes 0. RMSE: negative = A better; "
            "correlation: positive = A better.", "", intervals_markdown(doc["intervals"])]
    return out + [""]


# ----------------------------------------------------------------------------- the claims

def _cells(sources, nodes=None) -> dict:
    """``{(topology, nodes): [test appearance RMSE per seed]}`` of the sweeps of the fast recipe as
    it stands (z-scored targets, stopping on the loss): the grid the claims are about."""
    out: dict[tuple, list] = {}
    for s in sources:
        train = s["settings"].get("train", {}) if s["kind"] == "sweep" else {}
        if s["kind"] != "sweep" or train.get("recipe", "fast") != "fast" or train.get("targets") not in (None, "z") \
                or train.get("stop_on", "loss") != "loss":
            continue
        for r in s["rows"]:
            if nodes is None or int(r["nodes"]) == nodes:
                out.setdefault((r["topology"], int(r["nodes"])), []).append(r["metrics"]["appearance_rmse"])
    return out


def _stat(v) -> str:
    v = np.asarray(v, dtype=np.float64)
    return f"{v.mean():.3f}" + (f" ± {v.std(ddof=1):.3f} (n={len(v)})" if len(v) > 1 else " (one seed)")


def _separated(a, b) -> str:
    """How sure a difference of two cells' seed means is: 'clear' when the means differ by more than
    twice the larger seed sd (both cells with >= 3 seeds), else 'not separable'."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(a) < 3 or len(b) < 3:
        return "fewer than 3 seeds: not established"
    sd = max(a.std(ddof=1), b.std(ddof=1))
    return "clear (means differ by more than 2 seed sd)" if abs(a.mean() - b.mean()) > 2 * sd else \
        "not separable (within 2 seed sd)"


def claims(sources: Sequence[Mapping]) -> list[str]:
    """The paper's four claims, each checked on the appearance RMSE (Eq. 18) of the test split, from
    the cells and comparisons in ``sources``; a claim whose cells are missing says so."""
    out = []
    nodes = sorted({n for (_, n) in _cells(sources)})
    base = 128 if 128 in nodes else (nodes[0] if nodes else 128)
    c128 = _cells(sources, base)
    if c128:
        best = min(c128, key=lambda k: np.mean(c128[k]))
        fbb = c128.get(("FBB", base))
        if fbb is None:
            out.append(f"- **FBB best** — FBB-{base} was not run.")
        else:
            rival = min((k for k in c128 if k[0] != "FBB"), key=lambda k: np.mean(c128[k]), default=None)
            verdict = "holds on the seed means" if best[0] == "FBB" else "does not hold on the seed means"
            line = f"- **FBB best at {base} nodes: {verdict}.** FBB-{base} {_stat(fbb)}"
            if rival:
                line += (f"; best other {rival[0]}-{base} {_stat(c128[rival])}; the difference is "
                         f"{_separated(fbb, c128[rival])}.")
            out.append(line)
        three = {k: v for k, v in c128.items() if len(k[0]) == 3}
        fewer = {k: v for k, v in c128.items() if len(k[0]) < 3}
        if three and fewer:
            b3 = min(three, key=lambda k: np.mean(three[k]))
            bf = min(fewer, key=lambda k: np.mean(fewer[k]))
            verdict = "holds on the seed means" if np.mean(three[b3]) < np.mean(fewer[bf]) else \
                "does not hold on the seed means"
            out.append(f"- **Three layers better than one or two: {verdict}.** Best three-layer {b3[0]}-{base} "
                       f"{_stat(three[b3])}; best one/two-layer {bf[0]}-{base} {_stat(fewer[bf])}; "
                       f"{_separated(three[b3], fewer[bf])}.")
    call = _cells(sources)
    more = [n for n in nodes if n > base and ("FBB", n) in call]
    f128 = call.get(("FBB", base))
    if f128 and more:
        big = more[0]
        f256 = call[("FBB", big)]
        sep = _separated(f128, f256)
        verdict = "does not hold" if np.mean(f256) < np.mean(f128) and sep.startswith("clear") else "holds"
        out.append(f"- **{base} nodes enough (FBB-{big} not clearly better than FBB-{base}): {verdict}.** "
                   f"FBB-{base} {_stat(f128)}; FBB-{big} {_stat(f256)}; {sep}.")
    for s in sources:
        if s["kind"] != "compare":
            continue
        for iv in s["doc"]["intervals"]:
            if iv["metric"] != "appearance_rmse":
                continue
            a, b = iv["a"], iv["b"]
            if a.startswith(("F", "B")) and b.startswith("HMM"):
                ahead = iv["high"] < 0
                behind = iv["low"] > 0
                verdict = "holds" if ahead else ("does not hold: the HMM is ahead" if behind else "not established")
                out.append(f"- **{a} ahead of {b} ({s['name']}): {verdict}.** Difference {iv['difference']:+.3f}, "
                           f"95 % interval [{iv['low']:+.3f}, {iv['high']:+.3f}] over the test utterances.")
        sys_ = s["doc"]["systems"]
        near = sys_.get("oracle ±1 phone")
        if near:
            parts = []
            for m, label in (("appearance_rmse", "appearance RMSE"), ("shape_rmse", "shape RMSE")):
                beat = [n for n, r in sys_.items() if not r.get("oracle") and "(paper)" not in n
                        and r.get(m) is not None and r[m] < near[m]]
                excl = [iv["a"] for iv in s["doc"]["intervals"] if iv["metric"] == m and iv["b"] == "oracle ±1 phone"
                        and iv["a"] in beat and iv["high"] < 0]
                parts.append(f"{label} {near[m]:.3f}: " + (", ".join(beat) if beat else "none")
                             + (f" (interval excluding 0: {', '.join(excl)})" if excl else ""))
            out.append(f"- **Longer context used ({s['name']}):** systems below the ±1-phone oracle's "
                       + "; ".join(parts) + ".")
    return out or ["- No cells to judge the claims on."]


# ----------------------------------------------------------------------------- the page

def build_page(paths: Sequence, title: str = "Results", intro: str = "", generator: str | None = None) -> str:
    """The Markdown page of the runs ``paths`` (see the module docstring); ``generator`` is the
    command named at the top (default ``talkinghead results build PATHS...``)."""
    sources = [load_source(p) for p in paths]
    generator = generator or "talkinghead results build " + shlex.join(str(p) for p in paths)
    out = [f"# {title}", "",
           f"This page is generated by `{generator}` from the files of the runs below; "
           "edit the runs or the generator, not the page.", ""]
    if intro:
        out += [intro.strip(), ""]
    for src in sources:
        out += _sweep_section(src) if src["kind"] == "sweep" else _compare_section(src)
    sweeps = [s for s in sources if s["kind"] == "sweep"]
    try:
        chosen = choose(candidates(sweeps)) if sweeps else None
    except ValueError:
        chosen = None
    if chosen:
        out += ["## Configuration chosen on the validation split", "",
                f"Among {len(candidates(sweeps))} candidates (sweep directory × topology × nodes) of "
                + ", ".join(f"`{s['name']}`" for s in sweeps)
                + ", the lowest mean validation appearance RMSE is "
                f"**{chosen['topology']}-{chosen['nodes']} in `{chosen['sweep']}`** ({_train_text(chosen['train'])}): "
                f"validation {chosen['valid_mean']:.3f} over seeds {chosen['seeds']}. Its test metrics "
                "(read only after the choice): "
                + "; ".join(f"{m} {_mean_sd(v)}" for m, v in chosen["test"].items()) + ".", ""]
    out += ["## The paper's claims, on these runs", ""] + claims(sources) + [""]
    return "\n".join(out)


# ----------------------------------------------------------------------------- CLI

def register(subparsers) -> None:
    from talkinghead._cliutil import examples

    p = subparsers.add_parser("results", help="select: choose a configuration on validation; build: the results "
                              "page from the runs' files",
                              description="Read sweep directories and compare JSON files: choose the best "
                              "configuration on the validation split alone (select), or write the results page "
                              "with every table under the command that made it (build).",
                              epilog=examples("talkinghead results select sweep-fast/ sweep-paper-lr1e-7/",
                                              "talkinghead results build sweep/ table3.json -o docs/results.md"))
    sub = p.add_subparsers(dest="results_command", required=True, metavar="{select,build}")
    s = sub.add_parser("select", help="the configuration with the best mean validation metric",
                       epilog=examples("talkinghead results select sweep-fast/ sweep-paper-lr1e-7/"))
    s.add_argument("dirs", nargs="+", type=Path, help="sweep directories (one per setting of the options)")
    s.add_argument("--metric", default="appearance_rmse",
                   choices=("shape_rmse", "texture_rmse", "appearance_rmse", "correlation"),
                   help="validation metric to choose on (default appearance_rmse, Eq. 18)")
    s.add_argument("--topology", default=None, help="only cells of this topology (e.g. FBB: a learning rate for it)")
    s.set_defaults(func=_select)
    b = sub.add_parser("build", help="the results page from the runs' files",
                       epilog=examples("talkinghead results build sweep/ table3.json -o docs/results.md"))
    b.add_argument("sources", nargs="+", type=Path, help="sweep directories and compare JSON files, in page order")
    b.add_argument("-o", "--output", required=True, type=Path, help="the Markdown page to write")
    b.add_argument("--title", default="Results", help="the page's heading")
    b.add_argument("--intro", type=Path, default=None, help="a Markdown file whose text goes under the heading")
    b.set_defaults(func=_build)


def _select(args) -> int:
    where = (lambda c: c["topology"] == args.topology.upper()) if args.topology else None
    c = select(args.dirs, args.metric, where)
    print(f"chosen on validation {args.metric}: {c['topology']}-{c['nodes']} in {c['sweep']} "
          f"({_train_text(c['train'])}), validation {c['valid_mean']:.4f} over seeds {c['seeds']}")
    print("its test metrics: " + "; ".join(f"{m} {_mean_sd(v)}" for m, v in c["test"].items()))
    return 0


def _build(args) -> int:
    from talkinghead.fileio import atomic_write

    from talkinghead.experiments.provenance import command

    intro = args.intro.read_text(encoding="utf-8") if args.intro else ""
    argv = ["results", "build", *map(str, args.sources), "-o", str(args.output)]
    if args.title != "Results":
        argv += ["--title", args.title]
    if args.intro:
        argv += ["--intro", str(args.intro)]
    page = build_page(args.sources, args.title, intro, generator=command(argv))
    with atomic_write(args.output, "w") as fh:
        fh.write(page)
    print(f"wrote {args.output} from {len(args.sources)} source(s)")
    return 0
