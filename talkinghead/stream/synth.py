"""Streaming synthesis: label frames in, video frames out, with a bounded delay.

A latency-controlled network (:class:`talkinghead.nn.Network` with ``chunk``/``lookahead``,
Zhang et al. 2016) gives frame t's appearance vector as soon as the label frames up to the end of
t's chunk plus L lookahead frames have arrived; each vector is reconstructed and rendered into
the background at once (Eqs. 7-8 and the warp of :mod:`talkinghead.render`).  So with chunk 1 and
lookahead L a frame leaves L frames (L x 40 ms at 25 fps) after its label came in, plus the
compute time of one step.  The outputs are exactly those of the whole-utterance pass of the same
network (:meth:`Network.stream_segment`).

>>> from talkinghead.stream import StreamingSynthesizer          # doctest: +SKIP
>>> s = StreamingSynthesizer(model, aam, background)              # doctest: +SKIP
>>> for frame in s.frames(label_rows):                            # doctest: +SKIP
...     show(frame.image)          # frame.index, frame.v, frame.latency_s
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Iterable, Iterator, Sequence

import numpy as np

from talkinghead.errors import NetworkError

__all__ = ["StreamFrame", "StreamStats", "StreamingSynthesizer", "label_frames_from_alignment", "paced"]

log = logging.getLogger(__name__)


@dataclass
class StreamFrame:
    """One output frame: ``index`` t, ``image (H, W, 3)`` RGB uint8 (None when not rendering),
    ``v (n_a,)`` the appearance vector, ``label_time`` / ``out_time`` (``time.perf_counter``) when
    label frame t came in and when this frame was ready; ``latency_s`` the difference."""

    index: int
    image: np.ndarray | None
    v: np.ndarray
    label_time: float
    out_time: float

    @property
    def latency_s(self) -> float:
        return self.out_time - self.label_time


@dataclass
class StreamStats:
    """What a stream measured: per-frame latencies (s), the compute time of the network and of
    rendering, the frames out and the fps of the labels; ``source``: what a latency starts from
    (``"label"``: the label frame's arrival; ``"audio"``: the moment the frame's audio was in)."""

    fps: float
    chunk: int
    lookahead: int
    latencies: list = field(default_factory=list)
    net_s: float = 0.0
    render_s: float = 0.0
    n_frames: int = 0
    first_out: float | None = None
    last_in: float | None = None
    source: str = "label"

    @property
    def compute_s(self) -> float:
        return self.net_s + self.render_s

    @property
    def real_time_factor(self) -> float:
        """Compute time over the duration of the frames made (< 1: faster than real time)."""
        return self.compute_s / max(self.n_frames / self.fps, 1e-12)

    @property
    def compute_fps(self) -> float:
        return self.n_frames / max(self.compute_s, 1e-12)

    def summary(self) -> str:
        lat = np.asarray(self.latencies) * 1000.0
        med = float(np.median(lat)) if lat.size else float("nan")
        p95 = float(np.percentile(lat, 95)) if lat.size else float("nan")
        return (f"{self.n_frames} frames, chunk {self.chunk} + lookahead {self.lookahead} frames "
                f"({self.lookahead * 1000.0 / self.fps:.0f} ms): latency {self.source} in -> frame out median "
                f"{med:.0f} ms, 95th percentile {p95:.0f} ms; compute {self.compute_s * 1000.0 / max(self.n_frames, 1):.1f} "
                f"ms/frame (network {self.net_s * 1000.0 / max(self.n_frames, 1):.1f}, render "
                f"{self.render_s * 1000.0 / max(self.n_frames, 1):.1f}) = {self.compute_fps:.0f} fps, "
                f"real-time factor {self.real_time_factor:.2f}")


def _background_index(t: int, n_bg: int) -> int:
    """Frame t of an open-ended stream runs through the background forward and back (the
    pingpong order of :func:`talkinghead.render.background.pingpong_indices`)."""
    if n_bg == 1:
        return 0
    k = t % (2 * (n_bg - 1))
    return k if k < n_bg else 2 * (n_bg - 1) - k


class StreamingSynthesizer:
    """Label frames -> rendered frames, one chunk at a time.

    ``model``: a :class:`talkinghead.nn.modelio.Model` (network + normaliser); a network trained
    on whole utterances is run with ``chunk`` (default 1) and ``lookahead`` (default 2) frames,
    with a warning (train with the same chunking for the best match).  ``chunk``/``lookahead``
    None keep the model's own.  ``aam``: the model's AAM; ``background``: a
    :class:`talkinghead.render.Background`, or None to produce appearance vectors only.
    """

    def __init__(self, model, aam=None, background=None, chunk: int | None = None, lookahead: int | None = None,
                 blend: str = "feather", fps: float = 25.0):
        net = model.net
        if net.chunk is None or chunk is not None or lookahead is not None:
            if net.chunk is None:
                log.warning("the model was trained on whole utterances: streaming runs it latency-controlled "
                            "(chunk %s, lookahead %s), which it never saw in training",
                            chunk or 1, 2 if lookahead is None else lookahead)
            net = net.with_chunking(chunk or net.chunk or 1,
                                    (net.lookahead if net.chunk is not None else 2) if lookahead is None else lookahead)
        self.net, self.normaliser, self.fps = net, model.normaliser, float(fps)
        self.renderer = None
        if background is not None:
            from talkinghead.render import Compositor, Renderer

            self.renderer = Renderer(aam, background, Compositor(blend))

    @property
    def chunk(self) -> int:
        return self.net.chunk

    @property
    def lookahead(self) -> int:
        return self.net.lookahead

    def _segment(self, rows: list, n: int, state):
        X = np.asarray(rows, dtype=np.float64)
        if self.normaliser is not None:
            X = self.normaliser.transform_x([X])[0]
        Y, state = self.net.stream_segment(X, n, state)
        if self.normaliser is not None:
            Y = self.normaliser.inverse_y([Y])[0]
        return np.asarray(Y, dtype=np.float64), state

    def frames(self, label_rows: Iterable, stats: StreamStats | None = None,
               input_times: Sequence[float] | None = None) -> Iterator[StreamFrame]:
        """Consume label rows ``(3K+3,)`` (or blocks ``(k, 3K+3)``) as they arrive and yield each
        :class:`StreamFrame` as soon as its chunk and lookahead are in.  ``stats``: a
        :class:`StreamStats` filled as the stream goes.  ``input_times``: when frame t's input was
        in (``time.perf_counter``), filled by the source before it yields row t, for a source whose
        rows come later than their input (speech: a row waits for the audio its deltas read); by
        default a frame's input time is its row's arrival."""
        N, L = self.chunk, self.lookahead
        stats = stats if stats is not None else StreamStats(self.fps, N, L)
        buf: deque = deque()             # rows not yet output, with their arrival times
        arrived: deque = deque()
        state, t_out = None, 0
        n_in = self.net.n_in

        def emit(n: int) -> Iterator[StreamFrame]:
            nonlocal state, t_out
            t0 = time.perf_counter()
            V, state = self._segment(list(buf)[:n + L], n, state)
            t1 = time.perf_counter()
            stats.net_s += t1 - t0
            for k in range(n):
                img = None
                if self.renderer is not None:
                    t2 = time.perf_counter()
                    img = self.renderer.render_frame(V[k], _background_index(t_out, self.renderer.background.n_frames))
                    stats.render_s += time.perf_counter() - t2
                now = time.perf_counter()
                label_time = arrived.popleft()
                if input_times is not None:
                    label_time = input_times[t_out]
                buf.popleft()
                stats.latencies.append(now - label_time)
                stats.n_frames += 1
                if stats.first_out is None:
                    stats.first_out = now
                yield StreamFrame(t_out, img, V[k], label_time, now)
                t_out += 1

        for block in label_rows:
            rows = np.asarray(block, dtype=np.float64)
            rows = rows[None] if rows.ndim == 1 else rows
            if rows.ndim != 2 or rows.shape[1] != n_in:
                raise NetworkError(f"label frames must have {n_in} values, got shape {np.shape(block)}")
            now = time.perf_counter()
            for r in rows:
                buf.append(r)
                arrived.append(now)
            stats.last_in = now
            while len(buf) >= N + L:
                yield from emit(N)
        while buf:                       # the end: the last chunks see what lookahead there is
            yield from emit(min(N, len(buf)))


def paced(rows: np.ndarray, fps: float, realtime: bool = True) -> Iterator[np.ndarray]:
    """Yield the rows of ``rows (T, d)`` one at a time, at ``fps`` rows per second of wall time
    when ``realtime`` (as a live source delivers them), else as fast as they are taken."""
    start = time.perf_counter()
    for t, r in enumerate(rows):
        if realtime:
            delay = start + t / fps - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        yield r


def label_frames_from_alignment(segments: Iterable, fps: float = 25.0, labels=None) -> Iterator[np.ndarray]:
    """Label rows from a stream of alignment segments ``(start, end, phone)`` (100 ns units), each
    row yielded as soon as it is final: a frame's triphone context needs the *next* segment, so
    the frames of segment i come out when segment i+1 arrives (the last ones at the end).  Rows
    equal those :func:`talkinghead.labels.encode` gives the whole alignment.  ``labels``: a
    :class:`talkinghead.corpus.features.LabelSettings` (default: the model's usual)."""
    from talkinghead.corpus.features import LabelSettings
    from talkinghead.labels import Alignment, encode, frame_count
    from talkinghead.labels.alignment import Segment

    labels = labels or LabelSettings()
    kw = dict(labels.encode_kwargs(), tolerance=1e9, warn=False)
    segs: list = []
    done = 0

    def rows_until(n_final: int, al) -> np.ndarray:
        total = frame_count(al, fps)
        return encode(al, max(total, n_final), fps, **kw)[done:n_final]

    for seg in segments:
        start, end, phone = seg if not isinstance(seg, Segment) else (seg.start, seg.end, seg.phone)
        segs.append(Segment(int(start), int(end), str(phone)))
        if len(segs) < 2:
            continue
        al = Alignment(list(segs))
        # frames whose centre lies before the newest segment's start are final
        n_final = int(np.ceil(segs[-1].start * 1e-7 * fps - 0.5))
        if n_final > done:
            out = rows_until(n_final, al)
            done = n_final
            yield from out
    if segs:
        al = Alignment(list(segs))
        n = frame_count(al, fps)
        if n > done:
            yield from encode(al, n, fps, **dict(kw, warn=True))[done:n]
