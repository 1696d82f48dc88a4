"""Contextual phone labels (Fan et al. 2015, Section 3.1).

Read alignments from HTK/HTS, Festival/ESPS, Praat TextGrid, MBROLA and MLF
files (:func:`read_alignment`), normalise their symbols to a phone set
(:data:`ARPABET`: 39 phones + silence), and encode them per video frame as
the network input L (:func:`encode`, ``(T, 3K+3)``).  :func:`festival`
synthesises speech with timings (Debian ``festival``); :mod:`.durations` gives
timings without it (shipped ARCTIC alignments, lexicon, mean durations).
"""

from talkinghead.labels import durations
from talkinghead.labels.alignment import UNITS_PER_SECOND, Alignment, Segment, seconds_to_units
from talkinghead.labels.encode import (
    FEATURES,
    FrameLabels,
    LabelWarning,
    decode,
    encode,
    frame_count,
    frame_labels,
    label_dim,
)
from talkinghead.labels.phoneset import ARPABET, PhoneSet, get_phone_set
from talkinghead.labels.readers import detect_format, read_alignment, read_mlf
from talkinghead.labels.tts import festival, festival_available
from talkinghead.labels.writers import write_lab, write_textgrid

__all__ = [
    "ARPABET", "Alignment", "FEATURES", "FrameLabels", "LabelWarning", "PhoneSet", "Segment", "UNITS_PER_SECOND",
    "decode", "durations", "detect_format", "encode", "festival", "festival_available", "frame_count", "frame_labels",
    "get_phone_set", "label_dim", "read_alignment", "read_mlf", "seconds_to_units", "write_lab",
    "write_textgrid",
]
