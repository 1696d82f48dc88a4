"""Options of the built-in speaker beyond the phones, and the named presets that set them.

:class:`SpeakerOptions` gathers what ``corpus synth`` can vary about the speech and
the landmarks (each field is also a command-line option of its own); a *preset* is
a named set of them (:data:`PRESETS`), and explicit options override it.

The ``paper`` preset makes a corpus the size of the paper's (593 ARCTIC part-A
utterances, 81,974 frames, 5.5 s each): Festival's slt speaks 1.4 times slower with
a per-utterance tempo spread of 7 %, a mean lead-in of 0.5 s and tail of 0.65 s
(the shipped timings give 81,628 frames with seed 0), prosody on, the long-range
articulation model (:mod:`talkinghead.corpus.lookahead`), and landmarks as
a real tracker gives them (:mod:`talkinghead.corpus.tracker_noise`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

from talkinghead.corpus.timing import SpeechTiming

NOISE_KINDS = ("none", "tracker")


@dataclass(frozen=True)
class SpeakerOptions:
    """Speech timing (:class:`~talkinghead.corpus.timing.SpeechTiming`), prosody and landmark noise.

    ``landmark_noise`` is ``"none"`` (the exact landmarks), ``"tracker"`` (the fitted
    tracker-error model) or a number of pixels as text (i.i.d. Gaussian jitter of that
    standard deviation per coordinate).  ``tracker`` ``"mediapipe"`` runs the real
    tracker on the rendered frames instead (optional extra).  The exact landmarks are
    always in ``truth/<id>.npz``.

    ``coarticulation`` is the articulation model (``"cohen-massaro"``, the default, or the
    long-range ``"lookahead"``, :mod:`talkinghead.corpus.lookahead`; the ``paper`` preset uses
    it).  ``variation`` (default True: a real speaker's face varies in ways the phones do not
    predict) switches all label-independent variation: style, AR(1) noise, smile, accents,
    blinks and head motion; with False the truth is the label-driven trajectory alone.
    """

    duration_stretch: float = 1.0
    tempo_sd: float = 0.0
    lead_in: float = 0.0
    tail: float = 0.0
    prosody: bool = False
    landmark_noise: str = "none"
    tracker: str | None = None
    coarticulation: str = "cohen-massaro"
    variation: bool = True

    def __post_init__(self):
        from talkinghead.corpus.coarticulation import check_coarticulation

        parse_landmark_noise(self.landmark_noise)
        check_coarticulation(self.coarticulation)
        for name in ("duration_stretch",):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("tempo_sd", "lead_in", "tail"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.tracker is not None and self.landmark_noise != "none":
            raise ValueError("a real tracker's landmarks already carry its noise: give --tracker or "
                             "--landmark-noise, not both")

    @property
    def timing(self) -> SpeechTiming:
        return SpeechTiming(self.duration_stretch, self.tempo_sd, self.lead_in, self.tail)

    def to_dict(self) -> dict:
        return asdict(self)


PRESETS: dict[str, dict] = {
    "paper": {"duration_stretch": 1.4, "tempo_sd": 0.07, "lead_in": 0.5, "tail": 0.65, "prosody": True,
              "landmark_noise": "tracker", "coarticulation": "lookahead"},
}


def parse_landmark_noise(text) -> str | float:
    """``"none"`` / ``"tracker"`` as they are, a pixel count as a float >= 0; ValueError otherwise."""
    t = str(text).strip().lower()
    if t in NOISE_KINDS:
        return t
    try:
        px = float(t)
    except ValueError:
        raise ValueError(f"landmark noise must be none, tracker or a number of pixels, got {text!r}") from None
    if not px >= 0 or px == float("inf"):
        raise ValueError(f"landmark noise in pixels must be a finite number >= 0, got {text!r}")
    return px


def speaker_options(preset: str | None = None, **overrides) -> SpeakerOptions:
    """The options of ``preset`` (None: the defaults) with every non-None override applied."""
    base = SpeakerOptions()
    if preset is not None:
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; known: {', '.join(PRESETS)}")
        base = replace(base, **PRESETS[preset])
    known = {f.name for f in fields(SpeakerOptions)}
    unknown = set(overrides) - known
    if unknown:
        raise TypeError(f"unknown speaker options: {sorted(unknown)}")
    return replace(base, **{k: v for k, v in overrides.items() if v is not None})
