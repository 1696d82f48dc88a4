"""Speech timing of the synthetic speaker: speaking rate, per-utterance tempo, lead-in and tail.

Festival's slt voice speaks the ARCTIC prompts fast (3.1 s per utterance on
average) and without the silences a recording session has before and after each
sentence; the paper's corpus has 5.5 s per utterance.  :class:`SpeechTiming`
describes how an utterance's timing departs from the voice's own:

* ``duration_stretch`` -- every duration is multiplied by it (> 1 is slower);
* ``tempo_sd`` -- per-utterance tempo: the stretch of utterance ``i`` is
  ``duration_stretch · exp(N(0, tempo_sd))`` (the speaker's rate varies from sentence
  to sentence);
* ``lead_in``, ``tail`` -- mean silences in seconds added before the first and after
  the last phone, each drawn per utterance uniformly in ``[0.6, 1.4]`` times the mean.

With Festival the stretch is handed to the HTS engine (its speaking-rate option
``-r``, the inverse of the stretch, :func:`festival_rate`), so audio and timings
agree; without it the shipped slt timings are stretched the same way
(:func:`stretch_alignment`).  Silences are added to both the alignment
(:func:`pad_alignment`) and the audio (:func:`pad_audio`).  All pure functions.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

SILENCE = "pau"
UNITS_PER_SECOND = 10_000_000


@dataclass(frozen=True)
class SpeechTiming:
    """How an utterance's timing departs from the voice's (see the module text)."""

    duration_stretch: float = 1.0
    tempo_sd: float = 0.0
    lead_in: float = 0.0
    tail: float = 0.0

    @property
    def is_identity(self) -> bool:
        return self.duration_stretch == 1.0 and self.tempo_sd == 0.0 and self.lead_in == 0.0 and self.tail == 0.0

    def draw(self, rng: np.random.Generator) -> "UtteranceTiming":
        """The timing of one utterance: ``stretch``, ``lead_in`` and ``tail`` (seconds)."""
        tempo = float(np.exp(rng.normal(0.0, self.tempo_sd))) if self.tempo_sd > 0 else 1.0
        lead = self.lead_in * float(rng.uniform(0.6, 1.4)) if self.lead_in > 0 else 0.0
        tail = self.tail * float(rng.uniform(0.6, 1.4)) if self.tail > 0 else 0.0
        return UtteranceTiming(self.duration_stretch * tempo, lead, tail)


@dataclass(frozen=True)
class UtteranceTiming:
    """One utterance's ``stretch`` (duration factor), ``lead_in`` and ``tail`` (seconds)."""

    stretch: float = 1.0
    lead_in: float = 0.0
    tail: float = 0.0


def festival_rate(stretch: float) -> float:
    """The HTS engine's speaking rate (``-r``: frames are shifted ``1/r`` times slower) for a
    duration ``stretch``."""
    return 1.0 / float(stretch)


def stretch_alignment(alignment, stretch: float):
    """Every boundary time multiplied by ``stretch`` (rounded to 100 ns) -> a new Alignment."""
    from talkinghead.labels import Alignment

    def scale(segs):
        if segs is None:
            return None
        return tuple(replace(s, start=int(round(s.start * stretch)), end=int(round(s.end * stretch))) for s in segs)

    return Alignment(scale(alignment.segments), words=scale(alignment.words), path=alignment.path,
                     alphabet=alignment.alphabet)


def pad_alignment(alignment, lead_in: float, tail: float):
    """Silence of ``lead_in`` seconds before and ``tail`` after the speech -> a new Alignment.

    Everything shifts by the lead-in; a leading (trailing) ``pau`` segment is
    lengthened, otherwise a ``pau`` segment is inserted.
    """
    from talkinghead.labels import Alignment

    lead = int(round(lead_in * UNITS_PER_SECOND))
    extra = int(round(tail * UNITS_PER_SECOND))
    segs = [replace(s, start=s.start + lead, end=s.end + lead) for s in alignment.segments]
    if lead > 0:
        if _is_silence(segs[0].phone):
            segs[0] = replace(segs[0], start=0)
        else:
            segs.insert(0, replace(segs[0], start=0, end=segs[0].start, phone=SILENCE, state=None))
    if extra > 0:
        if _is_silence(segs[-1].phone):
            segs[-1] = replace(segs[-1], end=segs[-1].end + extra)
        else:
            segs.append(replace(segs[-1], start=segs[-1].end, end=segs[-1].end + extra, phone=SILENCE, state=None))
    words = None
    if alignment.words is not None:
        words = tuple(replace(w, start=w.start + lead, end=w.end + lead) for w in alignment.words)
    return Alignment(tuple(segs), words=words, path=alignment.path, alphabet=alignment.alphabet)


def _is_silence(phone: str) -> bool:
    return phone.strip().lower() in ("pau", "sil", "sp", "h#", "")


def pad_audio(wave: np.ndarray, sample_rate: int, lead_in: float, tail: float) -> np.ndarray:
    """``wave (N,)`` with ``lead_in`` / ``tail`` seconds of digital silence around it."""
    a = np.zeros(int(round(lead_in * sample_rate)), dtype=wave.dtype)
    b = np.zeros(int(round(tail * sample_rate)), dtype=wave.dtype)
    return np.concatenate([a, wave, b])


def apply_timing(alignment, timing: UtteranceTiming, stretched: bool = False):
    """The alignment with ``timing``: stretched (unless the voice already spoke it
    ``stretched``, as Festival does with :func:`festival_rate`), then padded."""
    al = alignment if stretched or timing.stretch == 1.0 else stretch_alignment(alignment, timing.stretch)
    return pad_alignment(al, timing.lead_in, timing.tail)
