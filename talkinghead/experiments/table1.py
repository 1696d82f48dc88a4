"""Table 1 of Fan et al. (2015) from a sweep's results: the table (Markdown, CSV) and the figure.

Table 1 has one row per topology and, for each node count, the four objective metrics
(Eqs. 16–19).  :func:`summarise` turns the rows of ``results.json`` (one per job) into cells
``(topology, nodes) -> metric -> (mean, sd, n)`` over the seeds, and marks the best mean of each
metric over the whole table (lowest RMSE, highest correlation).  :func:`to_markdown`,
:func:`to_csv` and :func:`plot` lay the cells out; nothing here trains anything.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from talkinghead.evaluate import METRICS

__all__ = ["TABLE1_NODES", "TABLE2_TOPOLOGIES", "Summary", "plot", "summarise", "to_csv", "to_markdown",
           "topology_rank"]

#: Table 2 of the paper: the 14 topologies, read from input to output (F feed-forward, B BLSTM).
TABLE2_TOPOLOGIES = ("F", "B", "BB", "BF", "FB", "FF", "BBB", "BBF", "BFB", "BFF", "FBB", "FBF", "FFB", "FFF")
#: The node counts per layer of Table 1.
TABLE1_NODES = (128, 256, 512)

#: Column heads of the metrics, as in the paper's tables.
HEADS = {"shape_rmse": "shape", "texture_rmse": "texture", "appearance_rmse": "appear.", "correlation": "corr."}
#: Whether a larger value is better.
HIGHER_IS_BETTER = {"shape_rmse": False, "texture_rmse": False, "appearance_rmse": False, "correlation": True}


@dataclass
class Summary:
    """The cells of Table 1: ``cells[(topology, nodes)][metric] = (mean, sd or None, n seeds)``;
    ``best[metric] = (topology, nodes)``; rows and columns in the order of the table."""

    topologies: list
    nodes: list
    cells: dict = field(default_factory=dict)
    best: dict = field(default_factory=dict)
    n_params: dict = field(default_factory=dict)


def topology_rank(topology: str) -> tuple:
    """Sort key of a topology: the order of Table 2, then any other topology by name."""
    return (TABLE2_TOPOLOGIES.index(topology), "") if topology in TABLE2_TOPOLOGIES else (len(TABLE2_TOPOLOGIES),
                                                                                          topology)


def summarise(rows: Sequence[Mapping], metrics: Sequence[str] = METRICS) -> Summary:
    """Mean and sample standard deviation (``ddof=1``; None for one seed) of each metric over the
    seeds of each (topology, nodes); a metric that is None in a job (undefined) is left out."""
    tops = sorted({r["topology"] for r in rows}, key=topology_rank)
    nodes = sorted({int(r["nodes"]) for r in rows})
    s = Summary(tops, nodes)
    for t in tops:
        for n in nodes:
            mine = [r for r in rows if r["topology"] == t and int(r["nodes"]) == n]
            if not mine:
                continue
            s.n_params[(t, n)] = mine[0]["n_params"]
            cell = {}
            for m in metrics:
                vals = np.array([r["metrics"][m] for r in mine if r["metrics"].get(m) is not None], dtype=np.float64)
                if len(vals):
                    cell[m] = (float(vals.mean()), float(vals.std(ddof=1)) if len(vals) > 1 else None, len(vals))
            s.cells[(t, n)] = cell
    for m in metrics:
        scored = [(c[m][0], key) for key, c in s.cells.items() if m in c]
        if scored:
            s.best[m] = (max if HIGHER_IS_BETTER.get(m, False) else min)(scored)[1]
    return s


def _fmt(value: tuple | None, digits: int = 3) -> str:
    if value is None:
        return "—"
    mean, sd, _ = value
    return f"{mean:.{digits}f}" + ("" if sd is None else f" ± {sd:.{digits}f}")


def to_markdown(s: Summary, metrics: Sequence[str] = METRICS) -> str:
    """Table 1 as a Markdown table: a row per topology, per node count the metrics as
    ``mean ± sd`` over seeds (the seed count in brackets when above 1); the best of each metric
    in bold; ``—`` for a missing cell."""
    head = ["topology"] + [f"{n}: {HEADS.get(m, m)}" for n in s.nodes for m in metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for t in s.topologies:
        cells = [t]
        for n in s.nodes:
            c = s.cells.get((t, n), {})
            for m in metrics:
                text = _fmt(c.get(m))
                if m in c and c[m][2] > 1:
                    text += f" (n={c[m][2]})"
                if s.best.get(m) == (t, n):
                    text = f"**{text}**"
                cells.append(text)
        lines.append("| " + " | ".join(cells) + " |")
    best = ", ".join(f"{HEADS.get(m, m)} {s.best[m][0]}-{s.best[m][1]}" for m in metrics if m in s.best)
    lines += ["", f"Best (bold): {best}. Mean ± sd over seeds where n > 1; — = not run."]
    return "\n".join(lines) + "\n"


def to_csv(s: Summary, metrics: Sequence[str] = METRICS) -> str:
    """Table 1 as CSV: a row per topology; per node count and metric the columns
    ``<metric>@<nodes>``, ``<metric>@<nodes>_sd``, ``<metric>@<nodes>_n``; then ``params@<nodes>``,
    and ``best``: the ``<metric>@<nodes>`` cells of this row that are the best of the table."""
    cols = ["topology"]
    for n in s.nodes:
        for m in metrics:
            cols += [f"{m}@{n}", f"{m}@{n}_sd", f"{m}@{n}_n"]
        cols.append(f"params@{n}")
    cols.append("best")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for t in s.topologies:
        row = [t]
        for n in s.nodes:
            c = s.cells.get((t, n), {})
            for m in metrics:
                mean, sd, k = c.get(m, ("", None, 0))
                row += [mean if mean == "" else repr(mean), "" if sd is None else repr(sd), k or ""]
            row.append(s.n_params.get((t, n), ""))
        row.append(";".join(f"{m}@{n}" for m, (bt, n) in s.best.items() if bt == t))
        w.writerow(row)
    return buf.getvalue()


# ----------------------------------------------------------------------------- the figure

def _series(s: Summary, metric: str):
    """Per node count: x positions (index of the topology), means, sds (0 for one seed)."""
    for n in s.nodes:
        xs, ys, es = [], [], []
        for i, t in enumerate(s.topologies):
            v = s.cells.get((t, n), {}).get(metric)
            if v is not None:
                xs.append(i)
                ys.append(v[0])
                es.append(v[1] or 0.0)
        yield n, np.array(xs), np.array(ys), np.array(es)


def plot(s: Summary, path, metrics: Sequence[str] = METRICS) -> None:
    """``sweep.png``: one panel per metric, the metric against topology, one line per node count
    (error bars: sd over seeds).  matplotlib when installed (extra ``[plots]``), else drawn with
    OpenCV; written atomically."""
    try:
        import matplotlib
    except ImportError:
        _plot_cv2(s, path, metrics)
    else:
        _plot_matplotlib(s, path, metrics, matplotlib)


def _plot_matplotlib(s: Summary, path, metrics, matplotlib) -> None:
    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    from talkinghead.fileio import atomic_path

    fig = Figure(figsize=(11, 7), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    for ax, m in zip(axes, metrics):
        for n, xs, ys, es in _series(s, m):
            if len(xs):
                ax.errorbar(xs, ys, yerr=es, marker="o", capsize=3, label=f"{n} nodes")
        ax.set_xticks(range(len(s.topologies)), s.topologies, rotation=45)
        ax.set_title(HEADS.get(m, m) + (" (higher is better)" if HIGHER_IS_BETTER.get(m) else " RMSE"))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Sweep of Tables 1-2: metric against topology")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)


# OpenCV drawing, for installs without matplotlib: BGR colours of the node-count lines
_COLOURS = [(180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148)]


def _panel_cv2(s: Summary, metric: str, size=(540, 340)) -> np.ndarray:
    """One panel (H, W, 3) uint8 BGR: axes, y ticks, topology labels, a polyline per node count."""
    import cv2

    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    left, right, top, bottom = 70, 15, 30, 60
    font = cv2.FONT_HERSHEY_SIMPLEX
    series = [x for x in _series(s, metric) if len(x[1])]
    vals = np.concatenate([np.r_[ys - es, ys + es] for _, _, ys, es in series]) if series else np.r_[0.0, 1.0]
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
    lo, hi = lo - pad, hi + pad
    nx = max(len(s.topologies) - 1, 1)

    def pt(i, v):
        return (int(round(left + (w - left - right) * i / nx)), int(round(top + (h - top - bottom) * (hi - v) / (hi - lo))))

    cv2.rectangle(img, (left, top), (w - right, h - bottom), (0, 0, 0), 1)
    for v in np.linspace(lo, hi, 5):
        y = pt(0, v)[1]
        cv2.line(img, (left - 4, y), (w - right, y), (225, 225, 225), 1)
        cv2.putText(img, f"{v:.3g}", (4, y + 4), font, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    for i, t in enumerate(s.topologies):
        x = pt(i, lo)[0]
        cv2.putText(img, t, (x - 4 * len(t), h - bottom + 18 + 14 * (i % 2)), font, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    for k, (n, xs, ys, es) in enumerate(series):
        colour = _COLOURS[k % len(_COLOURS)]
        pts = [pt(i, v) for i, v in zip(xs, ys)]
        for a, b in zip(pts, pts[1:]):
            cv2.line(img, a, b, colour, 2, cv2.LINE_AA)
        for (x, y), i, v, e in zip(pts, xs, ys, es):
            cv2.circle(img, (x, y), 4, colour, -1, cv2.LINE_AA)
            if e > 0:
                cv2.line(img, pt(i, v - e), pt(i, v + e), colour, 1, cv2.LINE_AA)
        cv2.putText(img, f"{n} nodes", (w - right - 90, top + 16 + 16 * k), font, 0.42, colour, 1, cv2.LINE_AA)
    title = HEADS.get(metric, metric) + (" (higher is better)" if HIGHER_IS_BETTER.get(metric) else " RMSE")
    cv2.putText(img, title, (left, top - 10), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def _plot_cv2(s: Summary, path, metrics) -> None:
    import cv2

    from talkinghead.fileio import atomic_path

    panels = [_panel_cv2(s, m) for m in metrics]
    while len(panels) % 2:
        panels.append(np.full_like(panels[0], 255))
    img = np.vstack([np.hstack(panels[i:i + 2]) for i in range(0, len(panels), 2)])
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            from talkinghead.errors import RenderError

            raise RenderError(f"could not write {path}")


def oracle_markdown(oracles: Mapping[str, Mapping]) -> str:
    """The oracle rows of a sweep (``DIR/oracles.json``) as a Markdown table with its caption, to go
    under Table 1 ("" without oracles): one row per oracle, the four metrics to three decimals."""
    if not oracles:
        return ""
    from talkinghead.corpus.oracle import CAPTION

    out = ["", "| oracle (test split) | " + " | ".join(HEADS[m] for m in METRICS) + " |",
           "|" + "---|" * (len(METRICS) + 1)]
    for name, r in oracles.items():
        cells = ["–" if r.get(m) is None else f"{r[m]:.3f}" for m in METRICS]
        out.append(f"| *{name}* | " + " | ".join(cells) + " |")
    out += ["", CAPTION, ""]
    return "\n".join(out)
