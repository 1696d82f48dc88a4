"""``stream()``: text, an alignment arriving line by line or speech arriving in blocks -> a
talking-head video written while the input still arrives, with the latency of every frame
measured (:class:`StreamStats`)."""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from talkinghead.audio.inputs import input_settings
from talkinghead.errors import AlignmentError, TrainingError
from talkinghead.stream.synth import StreamingSynthesizer, StreamStats, label_frames_from_alignment, paced

__all__ = ["StreamResult", "stream", "parse_lab_lines"]

log = logging.getLogger(__name__)

_LINE = re.compile(r"^\s*(-?\d+)\s+(-?\d+)\s+(\S+)")


def parse_lab_lines(lines: Iterable[str], where: str = "<stdin>") -> Iterator[tuple[int, int, str]]:
    """HTK label lines ``start end phone`` (100 ns units) -> ``(start, end, phone)`` as each line
    arrives (blank lines skipped; anything else is an AlignmentError naming the line)."""
    for no, line in enumerate(lines, 1):
        if not line.strip():
            continue
        m = _LINE.match(line)
        if m is None:
            raise AlignmentError(f"expected 'start end phone' (100 ns units), got {line.strip()!r}", where, no)
        yield int(m.group(1)), int(m.group(2)), m.group(3)


@dataclass
class StreamResult:
    """What :func:`stream` wrote: the file, the frame count, V ``(T, n_a)`` and the stats."""

    path: Path | None
    n_frames: int
    V: np.ndarray
    stats: StreamStats


def stream(model, aam, background, out, text: str | None = None, lab_lines: Iterable[str] | None = None,
           audio=None, chunk: int | None = None, lookahead: int | None = None, realtime: bool = False,
           fps: float = 25.0, crf: int = 23, preset: str = "ultrafast", labels=None, speech=None) -> StreamResult:
    """Stream a talking head into ``out`` (``.mp4`` ...; None: render but write nothing).

    ``text``: spoken by Festival first (its audio is muxed; the label frames are then fed one at a
    time, in real time with ``realtime``, as a live TTS would deliver them); ``lab_lines``: an
    iterable of HTK label lines read as they arrive (e.g. ``sys.stdin``), with ``audio`` if any;
    ``speech``: a recording ``(wave, sr)`` for a model trained on audio (``train --input audio``),
    fed in 10 ms blocks (at the microphone's rate with ``realtime``) through
    :func:`talkinghead.stream.speech.speech_feature_rows`, muxed, and the latency measured from the
    moment each frame's audio was in.  ``chunk`` / ``lookahead``: see :class:`StreamingSynthesizer`."""
    from talkinghead.labels import encode, frame_count
    from talkinghead.system import label_settings_from_meta, text_to_alignment
    from talkinghead.video import write_output

    labels = labels or label_settings_from_meta(model.meta)
    if sum(x is not None for x in (text, lab_lines, speech)) != 1:
        raise ValueError("give exactly one of text, lab_lines and speech")
    kind, audio_settings = input_settings(model.meta)
    if (kind == "audio") != (speech is not None):
        raise TrainingError(f"this model reads {kind}: " + ("stream it from speech (--speech)" if kind == "audio"
                            else "give text or an alignment" + (" (speech alone is for a model trained with "
                                                                "--input audio)" if speech is not None else "")))
    arrivals: list | None = None
    if speech is not None:
        from talkinghead.stream.speech import paced_audio, speech_feature_rows

        wave, sr = speech
        arrivals = []
        rows = (r.astype(np.float32) for r in     # float32, as recording_features gives them offline
                speech_feature_rows(paced_audio(np.asarray(wave, np.float64), sr, realtime=realtime), sr, fps,
                                    audio_settings, arrivals))
        audio = (wave, sr)
    elif text is not None:
        alignment, tts_audio = text_to_alignment(text)
        audio = audio if audio is not None else tts_audio
        L = encode(alignment, frame_count(alignment, fps), fps, **labels.encode_kwargs())
        rows = paced(L, fps, realtime)
    else:
        rows = label_frames_from_alignment(parse_lab_lines(lab_lines), fps, labels)
        if realtime:
            log.info("--realtime paces text input only; label lines arrive as they are read")
    synth = StreamingSynthesizer(model, aam, background if out is not None else None, chunk, lookahead, fps=fps)
    stats = StreamStats(fps, synth.chunk, synth.lookahead, source="label" if speech is None else "audio")
    V: list = []

    def images():
        for f in synth.frames(rows, stats, input_times=arrivals):   # speech: from the frame's audio, not its row
            V.append(f.v)
            yield f.image

    if out is None:
        for _ in images():
            pass
        n = len(V)
    else:
        kw = {"crf": crf, "preset": preset} if Path(out).suffix.lower() in (".mp4", ".mkv", ".mov") else {}
        n = write_output(out, images(), fps=fps, audio=audio, **kw)
    return StreamResult(None if out is None else Path(out), n, np.asarray(V), stats)
