"""The report as one HTML document: pictures inlined as base64 PNG, videos linked beside it.

:func:`render_page` turns a :class:`ReportPage` (text, numbers, RGB images, video paths) into
the HTML text.  The page needs no network and runs no script: its Content-Security-Policy
allows only inline style, ``data:`` images and local media.  Every string that comes from data
(system names, paths, utterance ids, captions) goes through :func:`html.escape`, and every
link is a relative path (percent-encoded), never a URL with a scheme.  Pure: nothing here
reads or writes files.
"""

from __future__ import annotations

import base64
import html
import math
import urllib.parse
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import cv2
import numpy as np

from talkinghead.errors import RenderError
from talkinghead.evaluate import METRICS, PAPER_TABLE3

__all__ = ["Figure", "ReportPage", "Video", "png_data_uri", "render_page"]

#: Column heads of the metrics table, in the order of Table 3.
HEADS = {"shape_rmse": "shape RMSE", "texture_rmse": "texture RMSE", "appearance_rmse": "appearance RMSE",
         "correlation": "correlation"}
#: Higher is better for these metrics (lower for the others).
HIGHER_IS_BETTER = {"correlation"}
#: Where the paper's rows come from (shown under the table).
PAPER_SOURCE = ("Fan, Wang, Soong & Xie, \u201cPhoto-real talking head with deep bidirectional LSTM\u201d, "
                "ICASSP 2015, Table 3 \u2014 the paper\u2019s numbers on its own data (593 CMU ARCTIC utterances "
                "of one speaker, 720\u00d7576 video, 87 appearance components), not targets for this corpus.")
CSP = ("default-src 'none'; img-src data:; media-src 'self' file:; style-src 'unsafe-inline'; "
       "form-action 'none'; base-uri 'none'")
STYLE = """
body { font-family: system-ui, sans-serif; max-width: 76rem; margin: 1.2rem auto; padding: 0 1rem;
       color: #222; background: #fff; line-height: 1.4; }
h1 { font-size: 1.5rem; margin-bottom: .3rem; } h2 { font-size: 1.2rem; margin-top: 1.8rem;
     border-bottom: 1px solid #ddd; padding-bottom: .2rem; }
.facts { border-collapse: collapse; font-size: .92rem; }
.facts th { text-align: left; padding: .1rem 1rem .1rem 0; color: #555; font-weight: normal; }
table.metrics { border-collapse: collapse; margin: .5rem 0; font-size: .95rem; }
table.metrics th, table.metrics td { padding: .25rem .8rem; border-bottom: 1px solid #e4e4e4; }
table.metrics td.num { text-align: right; font-variant-numeric: tabular-nums; }
table.metrics tbody.paper td { color: #555; font-style: italic; }
table.metrics tr.group th { text-align: left; background: #f3f3f3; font-weight: 600; }
.note { color: #555; font-size: .9rem; max-width: 60rem; }
.grid { display: grid; grid-template-columns: repeat(auto-fit, minmax(30rem, 1fr)); gap: .8rem; }
figure { margin: 0; } figure img { max-width: 100%; height: auto; display: block; }
figcaption { font-size: .88rem; color: #555; margin-top: .2rem; }
video { max-width: 100%; background: #000; display: block; }
details { margin-top: .6rem; font-size: .9rem; }
"""


@dataclass
class Figure:
    """An RGB uint8 image ``(H, W, 3)`` with its caption (also the ``alt`` text)."""

    image: np.ndarray
    caption: str = ""


@dataclass
class Video:
    """A video beside the page: ``path`` relative to the page's directory, what it shows, and
    optionally a still ``poster`` (RGB uint8) shown before it plays."""

    path: str
    caption: str = ""
    poster: np.ndarray | None = None


@dataclass
class ReportPage:
    """Everything the page shows.  ``metrics``: ``{system: {metric: value}}`` (our systems, the
    keys of :data:`talkinghead.evaluate.METRICS` plus ``n_frames`` and any further numbers);
    ``paper``: the paper's rows (default :data:`talkinghead.evaluate.PAPER_TABLE3`)."""

    title: str
    facts: Sequence[tuple[str, str]] = ()
    metrics: Mapping[str, Mapping] = field(default_factory=dict)
    metrics_note: str = ""
    paper: Mapping[str, Mapping] = field(default_factory=lambda: dict(PAPER_TABLE3))
    curves: Sequence[Figure] = ()
    trajectories: Sequence[Figure] = ()
    trajectory_note: str = ""
    key_frames: Figure | None = None
    sync: Figure | None = None
    videos: Sequence[Video] = ()
    notes: Sequence[str] = ()
    footer: str = ""


def png_data_uri(image: np.ndarray, kind: str = "png") -> str:
    """``data:image/png;base64,...`` of an RGB uint8 ``(H, W, 3)`` image (``kind="jpeg"``: a
    JPEG at quality 88, for photographic stills such as video posters)."""
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise RenderError(f"expected an RGB uint8 (H, W, 3) image, got {img.dtype} {img.shape}")
    if kind not in ("png", "jpeg"):
        raise RenderError(f"image kind must be png or jpeg, got {kind!r}")
    params = [cv2.IMWRITE_JPEG_QUALITY, 88] if kind == "jpeg" else []
    ok, buf = cv2.imencode(f".{'jpg' if kind == 'jpeg' else 'png'}", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise RenderError(f"cv2 could not encode the image as {kind}")
    return f"data:image/{kind};base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def relative_href(path: str) -> str:
    """A page-relative link from a relative path (``/`` separators): percent-encoded, so no
    character of a file name can start a scheme, a query or a fragment."""
    if "://" in path or path.startswith(("/", "\\")) or ":" in path.split("/")[0]:
        raise RenderError(f"{path!r}: the report links only to files beside it (a relative path)")
    return urllib.parse.quote(path, safe="/")


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _number(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "\u2013"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return f"{v:,}"
    return f"{float(v):.{digits}f}"


def _best(rows: Mapping[str, Mapping], metric: str) -> str | None:
    vals = {n: r.get(metric) for n, r in rows.items()}
    vals = {n: float(v) for n, v in vals.items() if isinstance(v, (int, float)) and math.isfinite(v)}
    if len(vals) < 2:
        return None
    pick = max if metric in HIGHER_IS_BETTER else min
    return pick(vals, key=vals.get)


def metrics_table(ours: Mapping[str, Mapping], paper: Mapping[str, Mapping], note: str = "") -> str:
    """Our rows, then the oracles (when the corpus has them, :mod:`talkinghead.corpus.oracle`) and the
    paper's, in one table with the columns of Table 3 (best of our systems in bold)."""
    from talkinghead.corpus.oracle import CAPTION, is_oracle_row

    oracles = {k: v for k, v in ours.items() if is_oracle_row(k, v)}
    ours = {k: v for k, v in ours.items() if k not in oracles}
    head = "".join(f"<th>{_e(HEADS.get(m, m))}</th>" for m in METRICS)
    out = ["<table class=\"metrics\">", f"<thead><tr><th>system</th>{head}<th>frames</th></tr></thead>"]
    best = {m: _best(ours, m) for m in METRICS}
    out.append(f"<tbody class=\"ours\"><tr class=\"group\"><th colspan=\"{len(METRICS) + 2}\">this run"
               f"{(': ' + _e(note)) if note else ''}</th></tr>")
    for name, r in ours.items():
        cells = []
        for m in METRICS:
            s = _e(_number(r.get(m)))
            cells.append(f"<td class=\"num\">{'<b>' + s + '</b>' if best[m] == name else s}</td>")
        out.append(f"<tr><td>{_e(name)}</td>{''.join(cells)}<td class=\"num\">{_e(_number(r.get('n_frames')))}</td></tr>")
    out.append("</tbody>")
    if oracles:
        out.append(f"<tbody class=\"paper oracle\"><tr class=\"group\"><th colspan=\"{len(METRICS) + 2}\">"
                   f"{_e(CAPTION)}</th></tr>")
        for name, r in oracles.items():
            cells = "".join(f"<td class=\"num\">{_e(_number(r.get(m)))}</td>" for m in METRICS)
            out.append(f"<tr><td>{_e(name)}</td>{cells}<td class=\"num\">{_e(_number(r.get('n_frames')))}</td></tr>")
        out.append("</tbody>")
    if paper:
        out.append(f"<tbody class=\"paper\"><tr class=\"group\"><th colspan=\"{len(METRICS) + 2}\">the paper "
                   "(Table 3, its data)</th></tr>")
        for name, r in paper.items():
            cells = "".join(f"<td class=\"num\">{_e(_number(r.get(m)))}</td>" for m in METRICS)
            out.append(f"<tr><td>{_e(name)}</td>{cells}<td class=\"num\">\u2013</td></tr>")
        out.append("</tbody>")
    out.append("</table>")
    return "\n".join(out)


def _extra_numbers(rows: Mapping[str, Mapping]) -> str:
    """Further entries of the metric rows (e.g. pooled forms, per-dimension correlations) as a
    collapsed table, so nothing the evaluation computed is hidden."""
    keys = []
    for r in rows.values():
        for k, v in r.items():
            if k not in METRICS and k not in ("n_frames", "oracle") and not k.startswith("sync_") and k not in keys \
                    and v is not None:
                keys.append(k)
    if not keys:
        return ""
    out = ["<details><summary>all numbers of the evaluation</summary>", "<table class=\"metrics\">",
           "<thead><tr><th>system</th>" + "".join(f"<th>{_e(k)}</th>" for k in keys) + "</tr></thead><tbody>"]
    for name, r in rows.items():
        cells = []
        for k in keys:
            v = r.get(k)
            if isinstance(v, (list, tuple)):
                shown = ", ".join(_number(x, 2) for x in v[:12]) + (", \u2026" if len(v) > 12 else "")
                cells.append(f"<td>{_e(shown)}</td>")
            elif isinstance(v, (int, float)) or v is None:
                cells.append(f"<td class=\"num\">{_e(_number(v))}</td>")
            else:
                cells.append(f"<td>{_e(v)}</td>")
        out.append(f"<tr><td>{_e(name)}</td>{''.join(cells)}</tr>")
    out.append("</tbody></table></details>")
    return "\n".join(out)


def sync_table(rows: Mapping[str, Mapping]) -> str:
    """Offset (ms, positive: the video lags the audio) and SyncNet-style confidence of each system,
    medians and per utterance, with the recorded video's offset on the same utterances."""
    rec = next(iter(rows.values())).get("sync_recorded_offset_ms")
    out = ["<table class=\"metrics\"><thead><tr><th>system</th><th>offset (ms)</th><th>confidence</th>"
           "<th>per utterance: offset ms (confidence)</th></tr></thead><tbody>"]
    for name, r in rows.items():
        per = r.get("sync_per_utterance") or {}
        shown = ", ".join(f"{u} {v[0]:+.0f} ({v[1]:.2f})" for u, v in list(per.items())[:12])
        out.append(f"<tr><td>{_e(name)}</td><td class=\"num\">{r['sync_offset_ms']:+.0f}</td>"
                   f"<td class=\"num\">{_e(_number(r.get('sync_confidence')))}</td><td>{_e(shown)}</td></tr>")
    out.append("</tbody></table>")
    out.append("<p class=\"note\">Mouth opening of V (Eq. 7) against the recording's MFCCs, canonical correlation "
               "over lags of \u00b18 frames; offset = the lag of the smallest distance, confidence = median \u2212 "
               "minimum distance (SyncNet's statistic)." + ("" if rec is None else
                                                           f" The recorded video's own offset: {rec:+.0f} ms.") + "</p>")
    return "\n".join(out)


def _figure(f: Figure) -> str:
    cap = _e(f.caption)
    return (f"<figure><img src=\"{png_data_uri(f.image)}\" alt=\"{cap}\" width=\"{f.image.shape[1]}\" "
            f"height=\"{f.image.shape[0]}\"><figcaption>{cap}</figcaption></figure>")


def _video(v: Video) -> str:
    href = _e(relative_href(v.path))
    cap = _e(v.caption or v.path)
    poster = f" poster=\"{png_data_uri(v.poster, 'jpeg')}\"" if v.poster is not None else ""
    return (f"<figure><video controls preload=\"metadata\"{poster} src=\"{href}\"></video>"
            f"<figcaption><a href=\"{href}\">{_e(v.path)}</a> \u2014 {cap}</figcaption></figure>")


def render_page(page: ReportPage) -> str:
    """The HTML text of ``page`` (UTF-8; sections: summary, metrics, training curves,
    trajectories, key frames, videos)."""
    parts = ["<!DOCTYPE html>", "<html lang=\"en\"><head><meta charset=\"utf-8\">",
             "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">",
             f"<meta http-equiv=\"Content-Security-Policy\" content=\"{_e(CSP)}\">",
             f"<title>{_e(page.title)}</title><style>{STYLE}</style></head><body>",
             f"<h1>{_e(page.title)}</h1>"]
    if page.facts:
        parts.append("<table class=\"facts\">" + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>"
                                                         for k, v in page.facts) + "</table>")
    for n in page.notes:
        parts.append(f"<p class=\"note\">{_e(n)}</p>")

    parts.append("<section id=\"metrics\"><h2>Metrics (Table 3: Eqs. 16\u201319)</h2>")
    if page.metrics:
        parts.append(metrics_table(page.metrics, page.paper, page.metrics_note))
        parts.append("<p class=\"note\">RMSE: lower is better; correlation: higher is better; bold: the best of "
                     "this run's systems. Paper rows: " + _e(PAPER_SOURCE) + "</p>")
        parts.append(_extra_numbers(page.metrics))
    else:
        parts.append("<p class=\"note\">no metrics</p>")
    parts.append("</section>")

    sync_rows = {n: r for n, r in page.metrics.items() if r.get("sync_offset_ms") is not None}
    if sync_rows:
        parts.append("<section id=\"lip-sync\"><h2>Lip sync</h2>")
        parts.append(sync_table(sync_rows))
        if page.sync is not None:
            parts.append(_figure(page.sync))
        parts.append("</section>")

    parts.append("<section id=\"curves\"><h2>Training and validation curves</h2>")
    parts.append("<div class=\"grid\">" + "".join(_figure(f) for f in page.curves) + "</div>" if page.curves
                 else "<p class=\"note\">no training history in this run</p>")
    parts.append("</section>")

    parts.append("<section id=\"trajectories\"><h2>Predicted and true trajectories</h2>")
    if page.trajectory_note:
        parts.append(f"<p class=\"note\">{_e(page.trajectory_note)}</p>")
    parts.append("<div class=\"grid\">" + "".join(_figure(f) for f in page.trajectories) + "</div>")
    parts.append("</section>")

    parts.append("<section id=\"key-frames\"><h2>Key frames</h2>")
    parts.append(_figure(page.key_frames) if page.key_frames is not None else "<p class=\"note\">no key frames</p>")
    parts.append("</section>")

    parts.append("<section id=\"videos\"><h2>Videos</h2>")
    parts.append("<div class=\"grid\">" + "".join(_video(v) for v in page.videos) + "</div>" if page.videos
                 else "<p class=\"note\">no videos beside this report</p>")
    parts.append("</section>")
    if page.footer:
        parts.append(f"<p class=\"note\">{_e(page.footer)}</p>")
    parts.append("</body></html>\n")
    return "\n".join(parts)
