"""Streaming speed: latency (label frame in -> video frame out) and frames per second on one core.

Setup (as ``talkinghead bench render``): the GRID clip ``tests/data/faces/grid/bbaf2n.mpg`` (or
``--clip``) upscaled x2 to 720x576, the paper's frame size, with a lower-face AAM built on it,
and an FBB network of the paper's size (``--hidden`` 128 per direction, n_in = 3K+3 labels of
ARPABET, n_out = the AAM's n_a) run latency-controlled with ``--chunk`` 1 and ``--lookahead`` 2
frames (seeded random weights: speed does not depend on them).  BLAS runs on one thread.

Printed, in one process:

* per frame, the streaming path: one network segment (:meth:`Network.stream_segment`) and one
  rendered frame (reconstruction, warp, composite), medians over ``--frames`` frames;
* the peer in the same process: the offline path of the same sizes (the whole-utterance BLSTM
  over all frames at once, then the renderer), per frame, and the ratio streaming / offline;
* the latency bound: lookahead x 1000 / fps + the 95th percentile of one step's compute, and the
  latencies measured by feeding label frames at 25 per second (``--realtime-frames``);
* the x264 ``ultrafast`` encoding per frame (skip with ``--no-encode``) and the end-to-end fps;
* the goals: latency <= 120 ms with 80 ms lookahead, >= 25 fps on one core, with the load average
  (the machine is shared: ratios are what holds under load).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from talkinghead._cliutil import int_range
from talkinghead.render.bench import DEFAULT_CLIP, _setup
from talkinghead.threads import blas_threads

EXAMPLES = "examples:\n  talkinghead bench stream\n  talkinghead bench stream --lookahead 4 --frames 200"


def add_arguments(parser) -> None:
    parser.add_argument("--clip", default=str(DEFAULT_CLIP), help="GRID-like clip with a <stem>/ directory of .pts")
    parser.add_argument("--hidden", type=int_range(1), default=128, help="nodes per direction (default 128)")
    parser.add_argument("--chunk", type=int_range(1), default=1, help="chunk in frames (default 1)")
    parser.add_argument("--lookahead", type=int_range(0), default=2, help="lookahead in frames (default 2 = 80 ms)")
    parser.add_argument("--frames", type=int_range(10), default=150, help="frames per timing (default 150)")
    parser.add_argument("--realtime-frames", type=int_range(0), default=75,
                        help="frames fed at 25 fps to measure the latency (default 75 = 3 s; 0: skip)")
    parser.add_argument("--no-encode", action="store_true", help="skip the x264 encoding measurement")


def _median_ms(xs) -> float:
    return float(np.median(xs) * 1000.0)


def run(args) -> int:
    from talkinghead.labels import label_dim
    from talkinghead.nn import Network
    from talkinghead.nn.modelio import Model
    from talkinghead.render import Background, Compositor, Renderer
    from talkinghead.stream.synth import StreamingSynthesizer, StreamStats, paced
    from talkinghead.video import write_video

    fps = 25.0
    frames, lm, aam, V = _setup(Path(args.clip), 2.0)
    bg = Background(frames, lm, scheme=aam.scheme_.name)
    n_in, n = label_dim(), int(args.frames)
    net = Network.from_topology("FBB", n_in, args.hidden, aam.n_appearance_, seed=0, chunk=args.chunk,
                                lookahead=args.lookahead)
    rng = np.random.default_rng(0)
    L = np.zeros((n, n_in), dtype=np.float32)
    L[np.arange(n), rng.integers(0, n_in, n)] = 1.0                      # one-hot rows
    model = Model(net=net, normaliser=None)
    load = os.getloadavg()[0]
    print(f"stream benchmark: FBB-{args.hidden} (n_in {n_in}, n_a {aam.n_appearance_}), chunk {args.chunk}, "
          f"lookahead {args.lookahead} frames ({args.lookahead * 1000 / fps:.0f} ms), {bg.size[1]}x{bg.size[0]} "
          f"frames, {n} frames per timing, 1 BLAS thread; load average {load:.1f} on {os.cpu_count()} CPUs")
    with blas_threads(1):
        # the streaming path, step by step
        synth = StreamingSynthesizer(model, aam, bg, fps=fps)
        stats = StreamStats(fps, args.chunk, args.lookahead)
        t_net, t_ren = [], []
        images = []
        last_net = last_ren = 0.0
        for f in synth.frames(L, stats):
            t_net.append(stats.net_s - last_net)
            t_ren.append(stats.render_s - last_ren)
            last_net, last_ren = stats.net_s, stats.render_s
            images.append(f.image)
        per_frame = [a + b for a, b in zip(t_net, t_ren)]
        # the peer: the offline path of the same sizes in the same process
        plain = net.with_chunking(None, 0)
        r = Renderer(aam, bg, Compositor("feather"), selection="pingpong")
        t0 = time.perf_counter()
        Vo = plain.predict(L)
        t1 = time.perf_counter()
        for _ in r.render(Vo):
            pass
        t2 = time.perf_counter()
        off_net, off_ren = (t1 - t0) / n, (t2 - t1) / n
        stream_ms = np.mean(per_frame) * 1000.0
        offline_ms = (off_net + off_ren) * 1000.0
        print(f"  streaming, per frame: network {np.mean(t_net) * 1000:.2f} ms (median {_median_ms(t_net):.2f}), "
              f"render {np.mean(t_ren) * 1000:.2f} ms (median {_median_ms(t_ren):.2f}); "
              f"total {stream_ms:.2f} ms = {1000.0 / stream_ms:.0f} fps")
        print(f"  offline (whole utterance), per frame: network {off_net * 1000:.2f} ms, render {off_ren * 1000:.2f} ms; "
              f"total {offline_ms:.2f} ms = {1000.0 / offline_ms:.0f} fps")
        print(f"  streaming / offline compute per frame: {stream_ms / offline_ms:.2f}x "
              f"(network {np.mean(t_net) / off_net:.1f}x: both directions over {args.chunk + args.lookahead}-frame "
              f"segments, {2 * (args.chunk + args.lookahead) / args.chunk:.0f} LSTM steps per frame and layer "
              "instead of 2, in small calls)")
        p95 = float(np.percentile(per_frame, 95)) * 1000.0
        bound = args.lookahead * 1000.0 / fps + (args.chunk - 1) * 1000.0 / fps + p95
        print(f"  latency bound: wait for the lookahead {args.lookahead * 1000 / fps:.0f} ms"
              f"{f' + the rest of the chunk {(args.chunk - 1) * 1000 / fps:.0f} ms' if args.chunk > 1 else ''}"
              f" + one step's compute (95th percentile) {p95:.1f} ms = {bound:.0f} ms")
        measured = None
        if args.realtime_frames:
            k = min(int(args.realtime_frames), n)
            rs = StreamStats(fps, args.chunk, args.lookahead)
            for _ in StreamingSynthesizer(model, aam, bg, fps=fps).frames(paced(L[:k], fps, True), rs):
                pass
            lat = np.asarray(rs.latencies) * 1000.0
            measured = float(np.percentile(lat, 95))
            print(f"  latency measured, labels fed at 25 fps for {k} frames: median {np.median(lat):.0f} ms, "
                  f"95th percentile {measured:.0f} ms, max {lat.max():.0f} ms")
        enc_ms = None
        if not args.no_encode:
            with tempfile.TemporaryDirectory(prefix="talkinghead-bench-") as d:
                t0 = time.perf_counter()
                write_video(Path(d) / "s.mp4", images, fps=fps, crf=23, preset="ultrafast")
                enc_ms = (time.perf_counter() - t0) / n * 1000.0
            print(f"  x264 ultrafast encoding: {enc_ms:.2f} ms per frame; streaming + encoding "
                  f"{1000.0 / (stream_ms + enc_ms):.0f} fps if run one after the other on one core")
    worst = max(bound, measured or 0.0)
    total_ms = stream_ms + (enc_ms or 0.0)
    print(f"goal latency <= 120 ms with {args.lookahead * 1000 / fps:.0f} ms lookahead: "
          f"{'MET' if worst <= 120 else 'NOT MET'} ({worst:.0f} ms)")
    print(f"goal >= 25 fps on one core ({'with' if enc_ms is not None else 'without'} encoding): "
          f"{'MET' if 1000.0 / total_ms >= 25 else 'NOT MET'} ({1000.0 / total_ms:.0f} fps)")
    return 0
