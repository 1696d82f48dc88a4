"""Forced alignment with pocketsphinx 5.1.1 (optional extra ``align``).

pocketsphinx (Huggins-Daines et al., "PocketSphinx: a free, real-time continuous speech recognition
system for hand-held devices", ICASSP 2006) ships its US English acoustic model (continuous-density
tied-state triphone HMMs on 10 ms MFCC frames) and CMUdict inside the wheel, so alignment runs
offline.  :class:`PocketsphinxAligner` does, per utterance:

1. **Pronunciations.**  Each word is looked up in CMUdict; words it lacks get the phones of
   Festival's lexicon and letter-to-sound rules (:func:`talkinghead.labels.tts.festival_lexicon`,
   radio phones mapped to ARPAbet) when Festival is installed, else one :class:`AlignmentError`
   names them all.
2. **Word alignment** (first pass): a finite-state grammar of the words in order, with an optional
   silence between any two (``silprob=1.0``: the default 0.005 makes a pause inside the sentence
   too costly and the phone before it absorbs the pause), searched by Viterbi without the lattice
   best-path rescoring (``bestpath=False``; the rescored path can give a phone a 1-frame duration
   that the second pass cannot place).
3. **Phone alignment** (second pass, ``set_alignment``): the HMM state sequence of the words'
   phones aligned to the frames, giving each phone's start and length.
4. **Mismatch.**  The same audio decoded by a free phone loop (``allphone`` search with the model's
   phone bigram) scores what the best phone string would score; the forced alignment can only do
   about as well or worse.  ``mismatch = (S_loop - S_forced) / T`` (acoustic log scores of both
   first passes, in the decoder's integer log units, per 10 ms frame) is near 0 when the
   transcript is what was said and grows when it is not.  :data:`DEFAULT_MAX_MISMATCH` is calibrated on the GRID clips with their own and
   with other clips' transcripts (``docs/real-data.md``).  A transcript for which no path reaches the
   end of the audio at all does not fit either.

Phones come out as upper-case ARPAbet with ``SIL`` and fillers (``+NSN+``, ``+SPN+`` ...); they are
mapped to the corpus phone set (lower case; fillers and ``SIL`` to ``sil``) and written in HTK
units of 100 ns (one 10 ms frame = 100 000 units).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from talkinghead.errors import AlignmentError, MissingDependencyError
from talkinghead.labels.alignment import Alignment, Segment
from talkinghead.labels.phoneset import ARPABET

log = logging.getLogger(__name__)

#: 100 ns units per 10 ms analysis frame of the acoustic model.
FRAME_UNITS = 100_000
#: Samples per analysis frame at 16 kHz.
FRAME_SAMPLES = 160
#: Mismatch (score units per 10 ms frame) above which a transcript is refused; see docs/real-data.md.
DEFAULT_MAX_MISMATCH = 13.0
INSTALL = 'pip install "talkinghead[align]"  (pocketsphinx==5.1.1)'


def _pocketsphinx():
    try:
        import pocketsphinx  # type: ignore
    except Exception as exc:
        raise MissingDependencyError("pocketsphinx", "forced alignment (--aligner pocketsphinx)", INSTALL) from exc
    return pocketsphinx


@dataclass(frozen=True)
class ForcedAlignment:
    """One utterance aligned: phones with a word tier, and how well the transcript fits.

    ``alignment``: :class:`~talkinghead.labels.Alignment`, corpus phones (``sil`` for pauses);
    ``mismatch``: score units per 10 ms frame, free phone loop minus forced (>= 0 roughly; see the
    module text); ``n_frames``: 10 ms frames of audio; ``pauses``: silences inside the sentence;
    ``festival_words``: the words pronounced by Festival (not in CMUdict) with their phones;
    ``cpu_s``: CPU seconds both passes and the loop took."""

    alignment: Alignment
    mismatch: float
    n_frames: int
    pauses: int
    festival_words: dict = field(default_factory=dict)
    cpu_s: float = 0.0

    def summary(self) -> str:
        """One line: words, phones, pauses, mismatch."""
        words = self.alignment.words or ()
        extra = f", Festival pronounced {sorted(self.festival_words)}" if self.festival_words else ""
        return (f"{len(words)} words, {len(self.alignment.segments)} phones, {self.pauses} pauses, "
                f"mismatch {self.mismatch:.1f}{extra}")


def sphinx_phone(symbol: str) -> str:
    """A pocketsphinx phone -> the corpus phone (ARPAbet lower case; ``SIL`` and fillers -> ``sil``)."""
    s = symbol.strip()
    if s.upper() == "SIL" or (s.startswith("+") and s.endswith("+")) or s.startswith("<"):
        return "sil"
    return ARPABET.normalise(s.lower(), "arpabet", where="pocketsphinx output")


def merge_silences(segments: Sequence[Segment]) -> list[Segment]:
    """Join adjacent ``sil`` segments into one."""
    out: list[Segment] = []
    for s in segments:
        if out and s.phone == "sil" and out[-1].phone == "sil" and out[-1].end == s.start:
            out[-1] = Segment(out[-1].start, s.end, "sil")
        else:
            out.append(s)
    return out


class PocketsphinxAligner:
    """Align speech to its words with pocketsphinx (see the module text for the algorithm).

    Parameters
    ----------
    silprob : float
        Probability of the optional silence between words (1.0 finds pauses; pocketsphinx's default
        0.005 loses them).
    festival : bool or "auto"
        Pronounce words missing from CMUdict with Festival ("auto": when installed).
    max_mismatch : float
        Refuse a transcript whose mismatch is above this (:class:`AlignmentError`); ``None`` accepts any.
    """

    def __init__(self, silprob: float = 1.0, festival: str | bool = "auto", max_mismatch: float | None = DEFAULT_MAX_MISMATCH):
        self.silprob = float(silprob)
        self.festival = festival
        self.max_mismatch = max_mismatch
        self._aligner = None
        self._loop = None

    # -- decoders (made once per aligner: loading the model takes ~0.3 s)
    def _decoders(self):
        if self._aligner is None:
            ps = _pocketsphinx()
            model = os.path.join(os.path.dirname(ps.__file__), "model", "en-us")
            self._aligner = ps.Decoder(samprate=16000, lm=None, silprob=self.silprob, bestpath=False,
                                       loglevel="FATAL")
            self._loop = ps.Decoder(samprate=16000, lm=None, allphone=os.path.join(model, "en-us-phone.lm.bin"),
                                    bestpath=False, loglevel="FATAL")
        return self._aligner, self._loop

    def _run(self, decoder, data: bytes) -> None:
        """One whole-utterance search, from the initial cepstral mean (the decoder would otherwise
        start from the last utterance's mean, and results would depend on the order of the clips)."""
        decoder.reinit_feat()
        decoder.start_utt()
        decoder.process_raw(data, full_utt=True)
        decoder.end_utt()

    def pronounce_missing(self, words: Sequence[str], source=None) -> dict[str, tuple[str, ...]]:
        """Add the words CMUdict lacks to the decoder's dictionary (Festival's pronunciations);
        returns them ``{word: ARPAbet phones}``.  :class:`AlignmentError` naming the words when
        Festival is not installed (or does not know them)."""
        from talkinghead.labels.tts import festival_available, festival_lexicon

        dec, _ = self._decoders()
        missing = sorted({w for w in words if dec.lookup_word(w) is None})
        if not missing:
            return {}
        use = festival_available() if self.festival == "auto" else bool(self.festival)
        if not use:
            raise AlignmentError(f"words not in the pronunciation dictionary (CMUdict): {missing[:10]}; install "
                                 "Festival (sudo apt-get install festival festvox-us-slt-hts) to pronounce them by "
                                 "its letter-to-sound rules", source)
        lex = festival_lexicon(missing)
        unknown = [w for w in missing if w not in lex]
        if unknown:
            raise AlignmentError(f"Festival gave no pronunciation for the words {unknown[:10]}", source)
        out = {}
        for w in missing:
            phones = tuple(ARPABET.normalise(p, "arpabet", where=f"Festival's pronunciation of {w!r}")
                           for p in lex[w] if p not in ARPABET.silence_symbols)
            dec.add_word(w, " ".join(p.upper() for p in phones), update=True)
            out[w] = phones
        log.info("%s: Festival pronounced %s", source or "transcript", out)
        return out

    def align(self, pcm: np.ndarray, words: Sequence[str], source=None) -> ForcedAlignment:
        """Align 16 kHz mono int16 samples ``pcm (N,)`` to ``words``; see the module text.

        Raises :class:`AlignmentError` naming ``source`` when the transcript does not fit the audio
        (no path, or ``mismatch > max_mismatch``)."""
        words = [str(w).lower() for w in words]
        if not words:
            raise AlignmentError("the transcript is empty (no word to align)", source)
        pcm = np.ascontiguousarray(pcm, dtype=np.int16)
        t0 = time.process_time()
        festival_words = self.pronounce_missing(words, source)
        dec, loop = self._decoders()
        data = pcm.tobytes()
        n_frames = len(pcm) // FRAME_SAMPLES
        # 1. word alignment, first pass
        dec.set_align_text(" ".join(words))
        self._run(dec, data)
        if dec.hyp() is None:
            raise AlignmentError(f"the transcript does not fit the audio: no alignment of its {len(words)} words "
                                 "reaches the end of the speech (a transcript of another sentence?)", source)
        forced = self._acoustic_score(dec)
        # 4. the free phone loop on the same audio
        self._run(loop, data)
        free = self._acoustic_score(loop)
        mismatch = (free - forced) / max(n_frames, 1)
        # 3. phone alignment, second pass
        try:
            dec.set_alignment()
        except RuntimeError:
            raise AlignmentError("the transcript does not fit the audio: its phones cannot be placed on the frames "
                                 "(a transcript of another sentence?)", source) from None
        self._run(dec, data)
        result = dec.get_alignment()
        alignment = self._to_alignment(result, source)
        if self.max_mismatch is not None and mismatch > self.max_mismatch:
            raise AlignmentError(f"the transcript does not fit the audio: mismatch {mismatch:.1f} per frame is above "
                                 f"{self.max_mismatch:g} (a free phone loop vs the forced alignment; a transcript of "
                                 "another sentence, or much noise?)", source)
        pauses = sum(1 for s in alignment.segments[1:-1] if s.phone == "sil")
        return ForcedAlignment(alignment, float(mismatch), n_frames, pauses, festival_words,
                               time.process_time() - t0)

    @staticmethod
    def _acoustic_score(decoder) -> float:
        """Sum of the segment acoustic scores of the last search, in the decoder's integer log units."""
        lm = decoder.get_logmath()
        return float(sum(lm.log(s.ascore) for s in decoder.seg()))

    @staticmethod
    def _to_alignment(result, source) -> Alignment:
        """pocketsphinx ``Alignment`` (frames) -> :class:`~talkinghead.labels.Alignment` (100 ns)."""
        phones = [Segment(p.start * FRAME_UNITS, (p.start + p.duration) * FRAME_UNITS, sphinx_phone(p.name))
                  for p in result.phones() if p.duration > 0]
        words = []
        for w in result:
            name = w.name.split("(")[0]
            if w.duration > 0 and not name.startswith("<") and not name.startswith("+"):
                words.append(Segment(w.start * FRAME_UNITS, (w.start + w.duration) * FRAME_UNITS, name))
        if not phones or not words:
            raise AlignmentError("the aligner found no speech in the audio", source)
        return Alignment(tuple(merge_silences(phones)), words=tuple(words), path=None if source is None else
                         str(source))


def align_clip(path, words: Sequence[str] | str, aligner: PocketsphinxAligner | None = None,
               audio=None) -> ForcedAlignment:
    """Align the audio of ``path`` (or of ``audio``, a separate audio file) to ``words`` (a list, or
    the transcript text)."""
    from talkinghead.align.audio import speech_samples
    from talkinghead.align.transcript import transcript_words

    if isinstance(words, str):
        words = transcript_words(words, path)
    pcm = speech_samples(audio if audio is not None else path)
    return (aligner or PocketsphinxAligner()).align(pcm, words, source=path)
