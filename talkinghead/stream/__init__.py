"""Streaming synthesis with bounded latency: a latency-controlled BLSTM (Zhang et al. 2016) turns
label frames into video frames while later input is still arriving.

* :mod:`talkinghead.stream.synth`: :class:`StreamingSynthesizer` (the iterator API), label
  frames from alignment segments as they arrive, paced sources;
* :mod:`talkinghead.stream.run`: :func:`stream` (text or an alignment stream -> video file, with
  the measured latency and real-time factor);
* :mod:`talkinghead.stream.cli`: ``talkinghead stream``; :mod:`talkinghead.stream.bench`:
  ``talkinghead bench stream``.
"""

from talkinghead.stream.synth import (StreamFrame, StreamingSynthesizer, StreamStats, label_frames_from_alignment,
                                      paced)

__all__ = ["StreamFrame", "StreamStats", "StreamingSynthesizer", "label_frames_from_alignment", "paced"]
