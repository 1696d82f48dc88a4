"""Forced alignment of a recording against its transcript (the paper's labels: "obtained by forced
aligning audio against text", Fan et al. 2015, Section 3.1).

The stage sits beside :mod:`talkinghead.labels` (it imports only labels and the shared ground) and
below :mod:`talkinghead.corpus`, whose ``corpus ingest`` calls it when a clip comes with a transcript
instead of an alignment.

* :mod:`.audio`: a clip's (or audio file's) sound as 16 kHz mono 16-bit samples, via ffmpeg.
* :mod:`.transcript`: transcript text -> words; the GRID grammar that spells a GRID clip's sentence
  from its file name.
* :mod:`.sphinx`: the pocketsphinx aligner (optional extra ``align``: ``pocketsphinx==5.1.1``, whose
  wheel carries the US English acoustic model and CMUdict): words and phones, the pauses found
  (``silprob``), words missing from CMUdict pronounced by Festival, and the *mismatch* of the
  transcript and the audio (acoustic score of a free phone loop minus that of the forced alignment,
  per frame) that refuses a transcript of some other sentence.
"""

from talkinghead.align.audio import SAMPLE_RATE, speech_samples
from talkinghead.align.sphinx import DEFAULT_MAX_MISMATCH, ForcedAlignment, PocketsphinxAligner, align_clip
from talkinghead.align.transcript import grid_transcript, read_transcript, transcript_words

ALIGNERS = ("pocketsphinx",)

__all__ = ["ALIGNERS", "DEFAULT_MAX_MISMATCH", "ForcedAlignment", "PocketsphinxAligner", "SAMPLE_RATE", "align_clip",
           "grid_transcript", "read_transcript", "speech_samples", "transcript_words"]
