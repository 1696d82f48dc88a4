"""Streaming synthesis with bounded latency: a latency-controlled BLSTM (Zhang et al. 2016) turns
label frames into video frames while later input is still arriving.

* :mod:`talkinghead.stream.synth`: :class:`StreamingSynthesizer` (the iterator API), label
  frames from alignment segments as they arrive, paced sources;
* :mod:`talkinghead.stream.speech`: acoustic feature rows from audio blocks as they arrive, equal
  to those of the whole recording (speech-driven streaming);
* :mod:`talkinghead.stream.run`: :func:`stream` (text, an alignment stream or speech -> video
  file, with the measured latency and real-time factor);
* :mod:`talkinghead.stream.cli`: ``talkinghead stream``; :mod:`talkinghead.stream.bench`:
  ``talkinghead bench stream``.
"""

from talkinghead.stream.speech import paced_audio, speech_feature_rows
from talkinghead.stream.synth import (StreamFrame, StreamingSynthesizer, StreamStats, label_frames_from_alignment,
                                      paced)

__all__ = ["StreamFrame", "StreamStats", "StreamingSynthesizer", "label_frames_from_alignment", "paced",
           "speech_feature_rows", "paced_audio"]
