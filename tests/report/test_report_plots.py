"""talkinghead.report.plots: nice ticks, and both drawing backends give readable plots."""

import math
import sys

import numpy as np
import pytest

from talkinghead.errors import MissingDependencyError, RenderError
from talkinghead.report import plots
from talkinghead.report.plots import LinePlot, Series, draw, draw_opencv, nice_ticks, tick_labels

SIZE = (600, 330)


def _is_nice_step(step):
    m = step / 10.0 ** math.floor(math.log10(step))
    return any(abs(m - k) < 1e-6 for k in (1, 2, 5, 10))


@pytest.mark.parametrize("lo,hi,n", [(-1720, 3170, 6), (0, 2.68, 7), (685.3, 686.3, 6), (1, 2, 7), (3.98, 4.6, 6),
                                     (-0.013, 22.7, 6), (5, 5, 5), (0.0001, 0.00035, 5), (-3e6, 1e6, 6)])
def test_nice_ticks_are_nice_inside_the_range_and_enough(lo, hi, n):
    t = nice_ticks(lo, hi, n)
    lo_, hi_ = (lo, hi) if hi > lo else (lo - abs(lo) * 0.05, hi + abs(hi) * 0.05)
    assert len(t) >= 3
    assert t[0] >= lo_ - 1e-9 * max(1, abs(lo_)) and t[-1] <= hi_ + 1e-9 * max(1, abs(hi_))
    steps = np.diff(t)
    assert np.allclose(steps, steps[0]) and _is_nice_step(steps[0])
    assert len(t) <= 2 * n + 1
    labels = tick_labels(t)
    assert len(set(labels)) == len(labels), labels          # enough decimals to tell the ticks apart


def test_tick_labels_decimals_follow_the_step():
    assert tick_labels(np.array([0.0, 0.5, 1.0])) == ["0.0", "0.5", "1.0"]
    assert tick_labels(np.array([-1000.0, 0.0, 1000.0])) == ["-1000", "0", "1000"]
    assert tick_labels(np.array([685.4, 685.6])) == ["685.4", "685.6"]
    with pytest.raises(RenderError, match="not finite"):
        nice_ticks(0, float("inf"))


def _plot(n=80, labels=True):
    t = np.arange(n) / 25
    y = np.sin(3 * t) * 400
    y2 = np.cos(3 * t) * 300
    y2[10:14] = np.nan                                         # a gap, not a line across it
    return LinePlot([Series(y, t, "truth" if labels else "", "#000000"), Series(y2, t, "net" if labels else ""),
                     Series(y * 0.5, t, "mean" if labels else "", style="dashed")],
                    "a title", "time (s)", "value", vlines=[1.0, 2.0])


def _close(img, rgb, tol=40):
    return np.abs(img.astype(int) - np.array(rgb)).sum(axis=2) < tol


@pytest.mark.parametrize("backend", ["opencv", "matplotlib"])
def test_both_backends_draw_axes_lines_labels_and_legend(backend):
    if backend == "matplotlib":
        pytest.importorskip("matplotlib", reason="matplotlib is not installed (the plots extra)")
    img = draw(_plot(), SIZE, backend)
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8
    assert (img > 245).all(axis=2).mean() > 0.5                 # a white page ...
    blue, orange = plots._hex_rgb(plots.PALETTE[0]), plots._hex_rgb(plots.PALETTE[1])
    assert _close(img, blue).sum() > 200 and _close(img, orange).sum() > 100   # ... with each series' colour
    # the axes frame: long dark horizontal runs in some rows (top and bottom of the axes)
    dark = (img < 80).all(axis=2)
    assert (dark.sum(axis=1) > 0.6 * SIZE[0]).sum() >= 2
    # text: dark ink left of the axes (y tick labels, the rotated y label) and below them (x labels)
    cols = np.flatnonzero(dark.sum(axis=0) > 0.6 * SIZE[1])
    assert len(cols) and cols[0] > 25, "no room for y tick labels left of the axes"
    assert dark[:, :cols[0] - 3].sum() > 100
    rows = np.flatnonzero(dark.sum(axis=1) > 0.6 * SIZE[0])
    assert dark[rows[-1] + 3:].sum() > 100
    # the legend's text is ink: without labels (no legend) there is less of it
    plain = draw(_plot(labels=False), SIZE, backend)
    assert (plain < 80).all(axis=2).sum() < dark.sum() - 100


def test_opencv_legend_goes_where_the_data_is_not():
    t = np.linspace(0, 1, 200)
    rising = LinePlot([Series(t, t, "rising line")], "", "x", "y")          # fills the lower-left / upper-right
    img = draw_opencv(rising, SIZE)
    blue = _close(img, plots._hex_rgb(plots.PALETTE[0]))
    # the line runs from lower left to upper right; the legend's sample line is in the empty upper left
    h, w = blue.shape
    assert blue[: h // 3, : w // 3].sum() > 20
    assert blue[: h // 3, 2 * w // 3:].sum() > 20                    # the data line itself, upper right
    assert blue[2 * h // 3:, 2 * w // 3:].sum() == 0


def test_opencv_short_series_get_markers_and_single_points_show():
    one = LinePlot([Series([2.0], [1.0], "one epoch")], "", "epoch", "loss", integer_x=True)
    img = draw_opencv(one, SIZE)
    assert _close(img, plots._hex_rgb(plots.PALETTE[0])).sum() > 15   # a dot, though no line can be drawn


def test_series_and_backend_errors(monkeypatch):
    with pytest.raises(RenderError, match="2 x values for 3"):
        Series([1, 2, 3], [0, 1])
    with pytest.raises(RenderError, match="style"):
        Series([1, 2], style="wavy")
    with pytest.raises(RenderError, match="unknown plot backend"):
        plots.resolve_backend("gnuplot")
    monkeypatch.setitem(sys.modules, "matplotlib", None)            # as if not installed
    assert plots.resolve_backend("auto") == "opencv"
    with pytest.raises(MissingDependencyError, match=r"talkinghead\[plots\]"):
        draw(_plot(), SIZE, "matplotlib")
    assert draw(_plot(), SIZE).shape == (SIZE[1], SIZE[0], 3)       # auto falls back to OpenCV
