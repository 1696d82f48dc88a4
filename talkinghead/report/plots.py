"""Line plots as RGB images, drawn by matplotlib when it is installed and by OpenCV otherwise.

A plot is described once, as data (:class:`LinePlot`: title, axis labels, :class:`Series`,
vertical marker lines), and drawn by either backend into an RGB uint8 image ``(H, W, 3)``:

* :func:`draw_matplotlib` — matplotlib's object API on an Agg canvas (no pyplot, no global
  state); the ``plots`` extra (``pip install "talkinghead[plots]"``);
* :func:`draw_opencv` — the same picture with ``cv2`` primitives only (a runtime dependency):
  frame, grid, ticks at "nice" numbers (:func:`nice_ticks`, Heckbert's *Nice numbers for graph
  labels*, Graphics Gems, 1990), tick labels, axis labels (the y label rotated), title, dashed or
  solid anti-aliased lines, point markers for short series, and a legend placed in the corner of
  the axes that hides the fewest data points (matplotlib's ``loc="best"`` idea).

:func:`draw` picks the backend (``"auto"``: matplotlib if importable).  Missing values (NaN)
break a line instead of being joined over.  Nothing here reads or writes files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np

from talkinghead.errors import MissingDependencyError, RenderError

__all__ = ["BACKENDS", "PALETTE", "LinePlot", "Series", "draw", "draw_matplotlib", "draw_opencv",
           "matplotlib_available", "nice_ticks", "resolve_backend", "tick_labels"]

#: The drawing backends, in order of preference for ``backend="auto"``.
BACKENDS = ("matplotlib", "opencv")
#: Line colours (matplotlib's "tab10" cycle), ``#rrggbb``.
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
           "#bcbd22", "#17becf")
#: Series with at most this many points get a marker at each point (one epoch is a point, not a line).
MARKER_MAX_POINTS = 30
STYLES = ("solid", "dashed", "dotted")


@dataclass
class Series:
    """One line: values ``y (n,)`` at ``x (n,)`` (default ``0..n-1``); NaN leaves a gap.
    ``color`` is ``#rrggbb`` (default: the next :data:`PALETTE` colour); ``style`` one of
    ``solid`` / ``dashed`` / ``dotted``."""

    y: np.ndarray
    x: np.ndarray | None = None
    label: str = ""
    color: str | None = None
    style: str = "solid"
    width: float = 1.6

    def __post_init__(self):
        self.y = np.asarray(self.y, dtype=np.float64).reshape(-1)
        self.x = (np.arange(len(self.y), dtype=np.float64) if self.x is None
                  else np.asarray(self.x, dtype=np.float64).reshape(-1))
        if self.x.shape != self.y.shape:
            raise RenderError(f"series {self.label!r}: {len(self.x)} x values for {len(self.y)} y values")
        if self.style not in STYLES:
            raise RenderError(f"series {self.label!r}: style must be one of {', '.join(STYLES)}, got {self.style!r}")


@dataclass
class LinePlot:
    """What to draw: ``series`` in one pair of axes with a ``title``, axis labels and optional
    vertical marker lines at ``vlines`` (x values, e.g. the key frames or the best epoch);
    ``caption`` says in words what the plot shows (not drawn: for the page around it)."""

    series: Sequence[Series]
    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    vlines: Sequence[float] = field(default_factory=tuple)
    integer_x: bool = False
    caption: str = ""

    def colors(self) -> list[str]:
        """The colour of each series: its own, else the next palette colour not yet taken."""
        taken = {s.color for s in self.series if s.color}
        free = iter([c for c in PALETTE if c not in taken] + list(PALETTE))
        return [s.color or next(free) for s in self.series]


# ----------------------------------------------------------------------------- backend choice

def matplotlib_available() -> bool:
    """Whether matplotlib can be imported (the ``plots`` extra)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def resolve_backend(backend: str = "auto") -> str:
    """``"auto"`` -> ``"matplotlib"`` when installed, else ``"opencv"``; a named backend is checked."""
    if backend == "auto":
        return "matplotlib" if matplotlib_available() else "opencv"
    if backend not in BACKENDS:
        raise RenderError(f"unknown plot backend {backend!r} (use auto, {', '.join(BACKENDS)})")
    if backend == "matplotlib" and not matplotlib_available():
        raise MissingDependencyError("matplotlib", "plots drawn by matplotlib", 'pip install "talkinghead[plots]"')
    return backend


def draw(plot: LinePlot, size: tuple[int, int] = (600, 340), backend: str = "auto") -> np.ndarray:
    """``plot`` as an RGB uint8 image ``(H, W, 3)`` of ``size = (W, H)`` pixels, by ``backend``."""
    backend = resolve_backend(backend)
    return draw_matplotlib(plot, size) if backend == "matplotlib" else draw_opencv(plot, size)


# ----------------------------------------------------------------------------- axis arithmetic

def _nice_number(x: float, round_: bool) -> float:
    """Heckbert (1990): the "nice" number 1, 2, 5 or 10 × 10^k closest to (``round_``) or not below ``x``."""
    exp = math.floor(math.log10(x))
    f = x / 10.0 ** exp
    if round_:
        nf = 1.0 if f < 1.5 else 2.0 if f < 3.0 else 5.0 if f < 7.0 else 10.0
    else:
        nf = 1.0 if f <= 1.0 else 2.0 if f <= 2.0 else 5.0 if f <= 5.0 else 10.0
    return nf * 10.0 ** exp


def nice_ticks(lo: float, hi: float, n: int = 5) -> np.ndarray:
    """Tick positions at the multiples of a nice step (1, 2 or 5 × 10^k, Heckbert 1990) that lie in
    ``[lo, hi]``: the step is the nice number closest to ``(hi − lo) / (n − 1)``, halved while fewer
    than three ticks fall in the range."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise RenderError(f"axis range [{lo}, {hi}] is not finite")
    if hi < lo:
        lo, hi = hi, lo
    if hi == lo:
        pad = abs(lo) * 0.05 or 1.0
        lo, hi = lo - pad, hi + pad
    step = _nice_number((hi - lo) / max(n - 1, 1), True)
    while True:
        first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
        if last - first >= 2 or step < (hi - lo) * 1e-6:
            break
        mantissa = round(step / 10.0 ** math.floor(math.log10(step)))
        step *= 0.4 if mantissa == 5 else 0.5  # the next smaller nice step: 5 -> 2 -> 1 -> 0.5
    ticks = step * np.arange(first, last + 1)
    return np.where(np.abs(ticks) < step * 1e-9, 0.0, ticks)  # no "-0.0"


def tick_labels(ticks: np.ndarray) -> list[str]:
    """Labels with as many decimals as the step needs (``0.25`` -> 2); very large or very small
    values in ``%g`` form."""
    ticks = np.asarray(ticks, dtype=np.float64)
    step = float(np.min(np.diff(ticks))) if len(ticks) > 1 else (abs(float(ticks[0])) or 1.0)
    big = float(np.max(np.abs(ticks))) if len(ticks) else 0.0
    if big >= 1e5 or (0 < step < 1e-4):
        return [f"{t:.3g}" for t in ticks]
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    return [f"{t:.{decimals}f}" for t in ticks]


def _data_range(values: list[np.ndarray]) -> tuple[float, float]:
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if v.size]
    if not finite:
        return 0.0, 1.0
    return float(min(v.min() for v in finite)), float(max(v.max() for v in finite))


def _hex_rgb(color: str) -> tuple[int, int, int]:
    c = color.lstrip("#")
    if len(c) != 6:
        raise RenderError(f"colour {color!r} is not #rrggbb")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the runs of True in a boolean ``(n,)`` mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


# ----------------------------------------------------------------------------- matplotlib

def draw_matplotlib(plot: LinePlot, size: tuple[int, int] = (600, 340)) -> np.ndarray:
    """``plot`` drawn by matplotlib (Agg canvas, object API) -> RGB uint8 ``(H, W, 3)``."""
    resolve_backend("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    dpi = 100
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    dashes = {"solid": "-", "dashed": "--", "dotted": ":"}
    for s, color in zip(plot.series, plot.colors()):
        marker = "o" if np.isfinite(s.y).sum() <= MARKER_MAX_POINTS else None
        ax.plot(s.x, s.y, dashes[s.style], color=color, lw=s.width, label=s.label or None, marker=marker, ms=3.5)
    for x in plot.vlines:
        ax.axvline(x, color="0.6", lw=0.8, ls=":", zorder=0)
    ax.set_title(plot.title, fontsize=11)
    ax.set_xlabel(plot.xlabel)
    ax.set_ylabel(plot.ylabel)
    ax.grid(True, color="0.9", lw=0.8)
    ax.set_axisbelow(True)
    if plot.integer_x:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if any(s.label for s in plot.series):
        ax.legend(loc="best", fontsize="small", framealpha=0.9)
    fig.tight_layout(pad=0.6)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    if img.shape[:2] != (size[1], size[0]):  # the canvas rounds inches to pixels
        img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    return img


# ----------------------------------------------------------------------------- OpenCV

FONT = cv2.FONT_HERSHEY_SIMPLEX
INK = (30, 30, 30)
GRID = (228, 228, 228)


class _Canvas:
    """An OpenCV drawing surface ``ss`` times larger than the output (anti-aliasing by
    supersampling: drawn big, shrunk with area averaging); coordinates are output pixels."""

    def __init__(self, size: tuple[int, int], ss: int = 2):
        self.ss = ss
        self.img = np.full((size[1] * ss, size[0] * ss, 3), 255, np.uint8)

    def p(self, x: float, y: float) -> tuple[int, int]:
        return int(round(x * self.ss)), int(round(y * self.ss))

    def text_size(self, text: str, scale: float) -> tuple[float, float]:
        (w, h), _ = cv2.getTextSize(text, FONT, scale * self.ss, self.thick(1.0))
        return w / self.ss, h / self.ss

    def thick(self, t: float) -> int:
        return max(1, int(round(t * self.ss)))

    def text(self, text: str, x: float, y: float, scale: float = 0.42, color=INK, anchor: str = "lb",
             bold: bool = False) -> None:
        """``text`` with its ``anchor`` (``l``/``c``/``r`` then ``b``/``m``/``t``) at ``(x, y)``."""
        w, h = self.text_size(text, scale)
        x -= {"l": 0, "c": w / 2, "r": w}[anchor[0]]
        y += {"b": 0, "m": h / 2, "t": h}[anchor[1]]
        cv2.putText(self.img, text, self.p(x, y), FONT, scale * self.ss, color, self.thick(1.0 if bold else 0.6),
                    cv2.LINE_AA)

    def vertical_text(self, text: str, x: float, y: float, scale: float = 0.42, color=INK) -> None:
        """``text`` rotated 90° anticlockwise (reading upwards), centred at ``(x, y)``."""
        w, h = self.text_size(text, scale)
        pad = 4
        strip = np.full((int((h + 2 * pad) * self.ss), int((w + 2 * pad) * self.ss), 3), 255, np.uint8)
        cv2.putText(strip, text, (pad * self.ss, int((h + pad) * self.ss)), FONT, scale * self.ss, color,
                    self.thick(0.6), cv2.LINE_AA)
        rot = np.ascontiguousarray(np.rot90(strip))
        rh, rw = rot.shape[:2]
        x0, y0 = int(round(x * self.ss - rw / 2)), int(round(y * self.ss - rh / 2))
        x0, y0 = max(x0, 0), max(y0, 0)
        region = self.img[y0:y0 + rh, x0:x0 + rw]
        np.minimum(region, rot[:region.shape[0], :region.shape[1]], out=region)

    def line(self, a, b, color, width: float = 1.0) -> None:
        cv2.line(self.img, self.p(*a), self.p(*b), color, self.thick(width), cv2.LINE_AA)

    def polyline(self, pts: np.ndarray, color, width: float, style: str) -> None:
        """Points ``(n, 2)`` in output pixels joined by a solid, dashed or dotted line."""
        if len(pts) < 2:
            return
        if style == "solid":
            q = np.round(pts * self.ss).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(self.img, [q], False, color, self.thick(width), cv2.LINE_AA)
            return
        on, off = (6.0, 4.0) if style == "dashed" else (1.5, 3.0)
        seg = np.diff(pts, axis=0)
        lens = np.hypot(seg[:, 0], seg[:, 1])
        s = np.concatenate([[0.0], np.cumsum(lens)])
        period = on + off
        for start in np.arange(0.0, s[-1], period):
            stop = min(start + on, s[-1])
            ts = np.concatenate([[start], s[(s > start) & (s < stop)], [stop]])
            xy = np.stack([np.interp(ts, s, pts[:, 0]), np.interp(ts, s, pts[:, 1])], axis=1)
            q = np.round(xy * self.ss).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(self.img, [q], False, color, self.thick(width), cv2.LINE_AA)

    def marker(self, x: float, y: float, color, r: float = 2.6) -> None:
        cv2.circle(self.img, self.p(x, y), self.thick(r), color, -1, cv2.LINE_AA)

    def rect(self, a, b, color, width: float | None = None) -> None:
        cv2.rectangle(self.img, self.p(*a), self.p(*b), color, -1 if width is None else self.thick(width),
                      cv2.LINE_AA if width else cv2.LINE_8)

    def result(self, size: tuple[int, int]) -> np.ndarray:
        return cv2.resize(self.img, size, interpolation=cv2.INTER_AREA)


def _along(P: np.ndarray, step: float = 4.0) -> np.ndarray:
    """Points every ``step`` pixels along the polyline ``P (n, 2)`` (its vertices included), so that
    a legend over a long straight segment is seen to cover it."""
    if len(P) < 2:
        return P
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
    ts = np.union1d(s, np.arange(0.0, s[-1], step))
    return np.stack([np.interp(ts, s, P[:, 0]), np.interp(ts, s, P[:, 1])], axis=1)


def _legend_corner(boxes: dict[str, tuple[float, float, float, float]], points: np.ndarray) -> str:
    """The place whose legend box ``(x0, y0, x1, y1)`` covers the fewest of ``points (n, 2)``
    (ties: the order of ``boxes``, upper right first)."""
    best, fewest = None, None
    for name, (x0, y0, x1, y1) in boxes.items():
        inside = int(np.sum((points[:, 0] >= x0) & (points[:, 0] <= x1) & (points[:, 1] >= y0) & (points[:, 1] <= y1)))
        if fewest is None or inside < fewest:
            best, fewest = name, inside
    return best


def draw_opencv(plot: LinePlot, size: tuple[int, int] = (600, 340), ss: int = 2) -> np.ndarray:
    """``plot`` drawn with OpenCV primitives -> RGB uint8 ``(H, W, 3)`` (see the module docstring)."""
    W, H = size
    cv = _Canvas(size, ss)
    colors = [_hex_rgb(c) for c in plot.colors()]
    xs = [s.x[np.isfinite(s.y)] for s in plot.series] + [np.asarray(plot.vlines, np.float64)]
    ys = [s.y for s in plot.series]
    x_lo, x_hi = _data_range(xs)
    y_lo, y_hi = _data_range(ys)
    y_pad = 0.05 * (y_hi - y_lo) or (abs(y_lo) * 0.05 or 1.0)
    yt = nice_ticks(y_lo - y_pad, y_hi + y_pad, 6)
    xt = nice_ticks(x_lo, x_hi, 7)
    if plot.integer_x:
        xt = np.unique(np.round(xt))
        xt = xt[(xt >= x_lo) & (xt <= x_hi)]
    if x_hi == x_lo:
        x_lo, x_hi = x_lo - 0.5, x_hi + 0.5
        xt = np.array([(x_lo + x_hi) / 2])
    ylab, xlab = tick_labels(yt) if len(yt) else [], tick_labels(xt) if len(xt) else []
    fs = 0.40  # tick label font scale
    label_w = max([cv.text_size(t, fs)[0] for t in ylab] + [0])
    top = 30 if plot.title else 12
    left = 8 + (18 if plot.ylabel else 0) + label_w + 8
    bottom = 8 + 14 + (18 if plot.xlabel else 0) + 4
    x0, y0, x1, y1 = left, top, W - 14, H - bottom
    ylo, yhi = y_lo - y_pad, y_hi + y_pad

    def px(x):
        return x0 + (np.asarray(x, np.float64) - x_lo) / (x_hi - x_lo) * (x1 - x0)

    def py(y):
        return y1 - (np.asarray(y, np.float64) - ylo) / (yhi - ylo) * (y1 - y0)

    # grid, ticks and tick labels
    for t, lab in zip(yt, ylab):
        y = float(py(t))
        cv.line((x0, y), (x1, y), GRID)
        cv.line((x0 - 4, y), (x0, y), INK)
        cv.text(lab, x0 - 7, y, fs, anchor="rm")
    for t, lab in zip(xt, xlab):
        x = float(px(t))
        cv.line((x, y0), (x, y1), GRID)
        cv.line((x, y1), (x, y1 + 4), INK)
        cv.text(lab, x, y1 + 8, fs, anchor="ct")
    for v in plot.vlines:
        x = float(px(v))
        cv.polyline(np.array([[x, y0], [x, y1]]), (160, 160, 160), 0.9, "dotted")
    # the data, clipped to the axes by drawing on a copy and pasting the axes' rectangle back
    under = cv.img.copy()
    all_pts = []
    for s, color in zip(plot.series, colors):
        ok = np.isfinite(s.y) & np.isfinite(s.x)
        P = np.stack([px(s.x), py(s.y)], axis=1)
        for a, b in _runs(ok):
            cv.polyline(P[a:b], color, s.width, s.style)
            all_pts.append(_along(P[a:b]))
        if ok.sum() <= MARKER_MAX_POINTS:
            for x, y in P[ok]:
                cv.marker(x, y, color)
    ax0, ay0, ax1, ay1 = cv.p(x0, y0) + cv.p(x1, y1)
    pad = cv.thick(3)
    keep = under.copy()
    keep[ay0 - pad:ay1 + pad, ax0 - pad:ax1 + pad] = cv.img[ay0 - pad:ay1 + pad, ax0 - pad:ax1 + pad]
    cv.img = keep
    cv.rect((x0, y0), (x1, y1), INK, 1.0)
    # labels and title
    if plot.xlabel:
        cv.text(plot.xlabel, (x0 + x1) / 2, H - 8, 0.45, anchor="cb")
    if plot.ylabel:
        cv.vertical_text(plot.ylabel, 12, (y0 + y1) / 2, 0.45)
    if plot.title:
        cv.text(plot.title, (x0 + x1) / 2, 10, 0.5, anchor="ct", bold=True)
    # legend
    labelled = [(s, c) for s, c in zip(plot.series, colors) if s.label]
    if labelled:
        ls = 0.40
        row = 16
        sw = 26
        lw = 8 + sw + 6 + max(cv.text_size(s.label, ls)[0] for s, _ in labelled) + 8
        lh = 6 + row * len(labelled) + 2
        m = 6
        xc, yc = (x0 + x1 - lw) / 2, (y0 + y1 - lh) / 2
        boxes = {"upper right": (x1 - m - lw, y0 + m), "upper left": (x0 + m, y0 + m),
                 "lower right": (x1 - m - lw, y1 - m - lh), "lower left": (x0 + m, y1 - m - lh),
                 "center right": (x1 - m - lw, yc), "upper center": (xc, y0 + m), "lower center": (xc, y1 - m - lh),
                 "center left": (x0 + m, yc)}
        pts = np.concatenate(all_pts) if all_pts else np.zeros((0, 2))
        corner = _legend_corner({k: (bx, by, bx + lw, by + lh) for k, (bx, by) in boxes.items()}, pts)
        bx, by = boxes[corner]
        cv.rect((bx, by), (bx + lw, by + lh), (255, 255, 255))
        cv.rect((bx, by), (bx + lw, by + lh), (200, 200, 200), 1.0)
        for i, (s, color) in enumerate(labelled):
            yy = by + 6 + row * i + row / 2 - 1
            cv.polyline(np.array([[bx + 8, yy], [bx + 8 + sw, yy]]), color, s.width, s.style)
            cv.text(s.label, bx + 8 + sw + 6, yy, ls, anchor="lm")
    return cv.result(size)
