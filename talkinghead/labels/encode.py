"""Frame-level contextual labels L (Fan et al. 2015, Section 3.1).

For each video frame the paper's input vector is the one-hot *left*,
*current* and *right* phone plus a 3-way *state* (beginning / middle / end
of the current phone): ``3K + 3`` values, K phones in the phone set.

Rules (one function maps segments to frames, :func:`frame_labels`):

* Frame ``t`` covers ``[t·Δ, (t+1)·Δ)`` with ``Δ = 1/fps``; it takes the phone
  whose segment contains the frame *centre* ``(t + ½)·Δ`` (a centre exactly
  on a boundary belongs to the later segment).
* Left / right context are the previous / next phone *segments* of the
  alignment, whether or not they own a frame; at the utterance edges the
  context is silence.  Gaps between segments (and before the first) are
  silence; adjacent silences are merged into one.
* State, ``states="thirds"``: the third of the phone's duration holding the
  frame centre (0 = beginning, 1 = middle, 2 = end).  ``states="hts"``: from
  HTS state-level labels, state ``p`` (0-based rank among the phone's ``n``
  states) maps to ``floor(3·(p + ½)/n)``, for five states 2,3,4,5,6 ->
  0,0,1,2,2.  ``"auto"`` uses ``"hts"`` for state-level alignments.
* A phone shorter than a frame may own no frame centre: it *vanishes* (a
  :class:`LabelWarning` names it).  ``keep_short_phones=True`` gives each
  vanished phone the frame holding its midpoint when the frame's owner keeps
  at least one other frame.
* The frame count always comes from the caller (the video).  If the
  alignment ends before ``n_frames·Δ`` the rest is silence; if it ends
  later it is cut; beyond ``tolerance`` seconds either way it is an
  :class:`~talkinghead.errors.AlignmentError` giving both lengths.

:func:`frame_count` gives the frame count of an alignment by two documented
rules: ``"ceil"`` (``ceil(duration·fps)``, frames needed to cover the audio)
and ``"centres"`` a.k.a. ``"segments"`` (the number of frame centres inside
the alignment, = the sum over segments of the frames each owns).

The feature blocks are open for extension: :data:`FEATURES` maps a name to
a function ``(FrameLabels, PhoneSet) -> (T, d)``; ``encode(features=...)``
concatenates the chosen blocks in order.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import warnings
from fractions import Fraction
from typing import Callable, Mapping, Sequence

import numpy as np

from talkinghead.errors import AlignmentError, DurationError
from talkinghead.labels.alignment import UNITS_PER_SECOND, Alignment, Segment
from talkinghead.labels.phoneset import ARPABET, PhoneSet, get_phone_set

N_STATES = 3
DEFAULT_FEATURES = ("left", "current", "right", "state")


class LabelWarning(UserWarning):
    """A phone vanished (owns no frame) or the alignment was padded / trimmed."""


def _fps_fraction(fps) -> Fraction:
    """``fps`` as an exact fraction; floats by their shortest decimal (``29.97 -> 2997/100``)."""
    if isinstance(fps, (numbers.Rational, Fraction)):
        f = Fraction(int(fps.numerator), int(fps.denominator))
    else:
        try:
            f = Fraction(str(float(fps)))
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"fps must be a positive number, got {fps!r}") from None
    if f <= 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    return f


#: The longest utterance (seconds) labels are made for: one hour.  An alignment ending later is
#: refused before any per-frame array exists (one line ``0 1000000000000000 sil`` would otherwise
#: ask for 2.5e9 frames, about 24 GB).
MAX_SECONDS = 3600.0


def check_duration(alignment, n_frames: int, fps, max_seconds: float = MAX_SECONDS) -> None:
    """Refuse ``n_frames`` frames at ``fps`` (or the alignment's end) beyond ``max_seconds``:
    :class:`~talkinghead.errors.DurationError` naming the file and the line of the last segment."""
    secs = max(n_frames / float(_fps_fraction(fps)), alignment.end / UNITS_PER_SECOND)
    if secs > max_seconds:
        last = alignment.segments[-1] if alignment.segments else None
        raise DurationError(f"the alignment lasts {secs:.6g} s ({alignment.end} units of 100 ns), longer than the "
                            f"maximum of {max_seconds:g} s for one utterance (wrong time unit?)",
                            alignment.path, getattr(last, "line", None))


def frame_count(alignment, fps=25, rule: str = "ceil") -> int:
    """Number of video frames for an alignment (or an end time in 100 ns units).

    ``rule="ceil"``: ``ceil(end · fps)`` — the frames needed to cover the
    whole duration.  ``rule="centres"`` (alias ``"segments"``): the number of
    frames whose centre ``(t + ½)/fps`` lies before the end, which equals the
    sum over segments of the frames each owns under frame-centre sampling.
    Exact rational arithmetic.
    """
    end = alignment.end if isinstance(alignment, Alignment) else int(alignment)
    f = _fps_fraction(fps)
    x = Fraction(end, UNITS_PER_SECOND) * f  # duration in frames
    if rule == "ceil":
        return math.ceil(x)
    if rule in ("centres", "centers", "segments"):
        return max(0, math.ceil(x - Fraction(1, 2)))
    raise ValueError(f"unknown frame-count rule {rule!r} (use 'ceil' or 'centres')")


@dataclasses.dataclass
class FrameLabels:
    """The per-frame phone information behind L.

    Attributes
    ----------
    current, left, right : (T,) int64
        Phone indices in the phone set.
    state : (T,) int64
        0 = beginning, 1 = middle, 2 = end of the current phone.
    segment : (T,) int64
        Index into ``segments`` of the frame's phone.
    segments : list of Segment
        The phone-level segments after mapping, gap filling and padding.
    vanished : list of Segment
        Phones (of the original alignment) that own no frame.
    padded_frames, trimmed_seconds : int, float
        Frames filled with trailing silence / seconds of alignment cut.
    phone_set : PhoneSet
    fps : float
    """

    current: np.ndarray
    left: np.ndarray
    right: np.ndarray
    state: np.ndarray
    segment: np.ndarray
    segments: list
    vanished: list
    padded_frames: int
    trimmed_seconds: float
    phone_set: PhoneSet
    fps: float

    @property
    def n_frames(self) -> int:
        return len(self.current)


def _fill_gaps(segs: Sequence[Segment], sil: str) -> tuple[list[Segment], list[bool]]:
    """Insert silence into gaps (and before the first segment) and merge adjacent
    silences.  Returns the segments and, for each, whether it holds a phone of
    the original alignment (False for a pure gap filler)."""
    out: list[tuple[Segment, bool]] = []
    t = 0
    for s in segs:
        if s.start > t:
            out.append((Segment(t, s.start, sil, None, None), False))
        out.append((s, True))
        t = s.end
    merged: list[Segment] = []
    real: list[bool] = []
    for s, r in out:
        if merged and s.phone == sil and merged[-1].phone == sil:
            merged[-1] = dataclasses.replace(merged[-1], end=s.end, line=merged[-1].line or s.line)
            real[-1] = real[-1] or r
        else:
            merged.append(s)
            real.append(r)
    return merged, real


def centre_numerators(n_frames: int, fps) -> tuple[np.ndarray, int]:
    """Exact frame centres as integer fractions: ``(num (T,) int64, D)`` with
    centre_t = num_t / D in 100 ns units, ``num_t = (2t + 1)·10⁷·q``, ``D = 2p``
    for ``fps = p/q``.  Comparing ``num`` with ``time·D`` is exact."""
    f = _fps_fraction(fps)
    p, q = f.numerator, f.denominator
    t = np.arange(n_frames, dtype=np.int64)
    return (2 * t + 1) * (UNITS_PER_SECOND * q), 2 * p


def thirds_state(num: np.ndarray, D: int, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """State by thirds, exactly: ``floor(3 (c − start)/(end − start))`` clipped to 0..2,
    for frame centres ``c = num/D`` (T,) inside segments ``[start, end)`` (T,) each."""
    dur = np.maximum(ends - starts, 1) * D
    return np.clip((N_STATES * (num - starts * D)) // dur, 0, N_STATES - 1).astype(np.int64)


def hts_state_map(alignment: Alignment) -> tuple[np.ndarray, np.ndarray]:
    """For state-level labels: ``(ends (S,), starts (S,), state3 (S,))`` — the end and
    start time of each state segment and its 3-way state ``floor(3 (p + ½)/n)`` where ``p`` is the
    state's rank within its phone and ``n`` the phone's number of states."""
    segs = alignment.segments
    ranks, counts = [], []
    run_start = 0
    for k, s in enumerate(segs):
        new_phone = k == 0 or s.phone != segs[k - 1].phone or s.state <= segs[k - 1].state
        if new_phone and k > 0:
            counts.extend([k - run_start] * (k - run_start))
            run_start = k
        ranks.append(k - run_start)
    counts.extend([len(segs) - run_start] * (len(segs) - run_start))
    p = np.asarray(ranks, dtype=np.float64)
    n = np.asarray(counts, dtype=np.float64)
    state3 = np.floor(N_STATES * (p + 0.5) / n).astype(np.int64)
    return np.array([s.end for s in segs], dtype=np.int64), np.array([s.start for s in segs], dtype=np.int64), state3


def frame_labels(
    alignment: Alignment,
    n_frames: int,
    fps=25,
    phone_set=ARPABET,
    *,
    alphabet: str = "auto",
    mapping: Mapping[str, str] | None = None,
    states: str = "auto",
    keep_short_phones: bool = False,
    tolerance: float = 0.2,
    warn: bool = True,
    max_seconds: float = MAX_SECONDS,
) -> FrameLabels:
    """Sample an alignment at ``n_frames`` frame centres (rules in the module text).

    Parameters
    ----------
    alignment : Alignment
        Phone- or state-level; symbols are mapped by ``phone_set``.
    n_frames : int
        Number of video frames T (from the video, never from the alignment).
    fps : float
    phone_set : PhoneSet, "arpabet" or a phone-set file
    alphabet, mapping : see :meth:`PhoneSet.map_alignment`.
    states : {"auto", "thirds", "hts"}
    keep_short_phones : bool
        Give phones shorter than a frame a frame of their own where possible.
    tolerance : float
        Seconds the alignment may be shorter (padded with silence) or longer
        (cut) than the video.
    warn : bool
        Issue :class:`LabelWarning` for vanished phones.
    max_seconds : float
        Refuse an utterance longer than this (default :data:`MAX_SECONDS`, one hour) before
        allocating anything (:func:`check_duration`).
    """
    if not isinstance(alignment, Alignment):
        raise TypeError(f"expected an Alignment, got {type(alignment).__name__}")
    n_frames = int(n_frames)
    if n_frames <= 0:
        raise AlignmentError(f"the video has {n_frames} frames; need at least one", alignment.path)
    check_duration(alignment, n_frames, fps, max_seconds)
    if states not in ("auto", "thirds", "hts"):
        raise ValueError(f"states must be 'auto', 'thirds' or 'hts', not {states!r}")
    ps = get_phone_set(phone_set)
    fpsf = _fps_fraction(fps)
    mapped = ps.map_alignment(alignment, alphabet, mapping)
    use_hts = states == "hts" or (states == "auto" and mapped.is_state_level)
    if use_hts and not mapped.is_state_level:
        raise AlignmentError("states='hts' needs state-level labels ([2]..[6] suffixes)", alignment.path)
    phone_al = mapped.phone_level()

    # ---- lengths: video vs alignment
    video_end = Fraction(n_frames * UNITS_PER_SECOND) / fpsf
    diff_s = float((Fraction(phone_al.end) - video_end) / UNITS_PER_SECOND)
    if abs(diff_s) > tolerance:
        which = "longer" if diff_s > 0 else "shorter"
        raise AlignmentError(
            f"alignment is {which} than the video by {abs(diff_s):.3f} s (alignment {phone_al.duration_seconds:.3f} s"
            f" = {frame_count(phone_al, fpsf)} frames at {float(fpsf):g} fps; video {n_frames} frames = "
            f"{float(video_end) / UNITS_PER_SECOND:.3f} s); tolerance is {tolerance} s",
            alignment.path,
        )
    segs, real = _fill_gaps(phone_al.segments, ps.silence)
    num, D = centre_numerators(n_frames, fpsf)
    padded = 0
    if segs[-1].end * D <= num[-1]:
        padded = int(np.sum(num >= segs[-1].end * D))
        pad_end = int(math.ceil(video_end)) + 1
        if segs[-1].phone == ps.silence:
            segs[-1] = dataclasses.replace(segs[-1], end=pad_end)
        else:
            segs.append(Segment(segs[-1].end, pad_end, ps.silence, None, None))
            real.append(False)
    trimmed = max(0.0, diff_s)

    starts = np.array([s.start for s in segs], dtype=np.int64)
    ends = np.array([s.end for s in segs], dtype=np.int64)
    idx = np.array([ps.index(s.phone) for s in segs], dtype=np.int64)
    seg_of = np.searchsorted(ends * D, num, side="right").astype(np.int64)
    seg_of = np.minimum(seg_of, len(segs) - 1)

    # ---- phones shorter than a frame
    counts = np.bincount(seg_of, minlength=len(segs))
    delta = float(UNITS_PER_SECOND / fpsf)
    forced = np.zeros(n_frames, dtype=bool)
    if keep_short_phones:
        for i in np.flatnonzero(counts == 0):
            if starts[i] >= float(video_end):
                continue
            f = min(int(((starts[i] + ends[i]) / 2) // delta), n_frames - 1)
            owner = seg_of[f]
            if counts[owner] > 1 and not forced[f]:
                counts[owner] -= 1
                counts[i] += 1
                seg_of[f] = i
                forced[f] = True
    vanished = [s for i, s in enumerate(segs) if counts[i] == 0 and real[i] and s.start < float(video_end)]
    if vanished and warn:
        names = ", ".join(f"{s.phone!r} at {s.start / UNITS_PER_SECOND:.3f} s" for s in vanished[:8])
        warnings.warn(
            LabelWarning(
                f"{alignment.path or 'alignment'}: {len(vanished)} phone(s) shorter than a frame at "
                f"{float(fpsf):g} fps own no frame (frame-centre sampling): {names}"
                + ("" if keep_short_phones else "; keep_short_phones=True keeps them")
            ),
            stacklevel=2,
        )

    # ---- contexts
    sil = ps.silence_index
    left_of = np.concatenate([[sil], idx[:-1]])
    right_of = np.concatenate([idx[1:], [sil]])
    current = idx[seg_of]
    left = left_of[seg_of]
    right = right_of[seg_of]

    # ---- states
    state = thirds_state(num, D, starts[seg_of], ends[seg_of])
    state[forced] = 1
    if use_hts:
        s_ends, s_starts, s_state = hts_state_map(mapped)
        k = np.searchsorted(s_ends * D, num, side="right")
        inside = (k < len(s_ends))
        kk = np.minimum(k, len(s_ends) - 1)
        inside &= (s_starts[kk] * D <= num) & ~forced
        state = np.where(inside, s_state[kk], state)

    return FrameLabels(current, left, right, state, seg_of, segs, vanished, padded, trimmed, ps, float(fpsf))


# ---------------------------------------------------------------- feature blocks
def one_hot(indices: np.ndarray, width: int, dtype=np.float32) -> np.ndarray:
    """``(T,)`` ints -> ``(T, width)`` one-hot rows."""
    out = np.zeros((len(indices), width), dtype=dtype)
    out[np.arange(len(indices)), indices] = 1
    return out


FeatureFn = Callable[[FrameLabels, PhoneSet], np.ndarray]

#: Feature blocks of L: name -> function (FrameLabels, PhoneSet) -> (T, d).  Add entries to extend L
#: (e.g. position in syllable / word, stress) and pass their names in ``encode(features=...)``.
FEATURES: dict[str, FeatureFn] = {
    "left": lambda fl, ps: one_hot(fl.left, ps.K),
    "current": lambda fl, ps: one_hot(fl.current, ps.K),
    "right": lambda fl, ps: one_hot(fl.right, ps.K),
    "state": lambda fl, ps: one_hot(fl.state, N_STATES),
}


def encode(
    alignment: Alignment,
    n_frames: int,
    fps=25,
    phone_set=ARPABET,
    *,
    alphabet: str = "auto",
    mapping: Mapping[str, str] | None = None,
    states: str = "auto",
    keep_short_phones: bool = False,
    tolerance: float = 0.2,
    features: Sequence[str] = DEFAULT_FEATURES,
    warn: bool = True,
) -> np.ndarray:
    """The paper's frame-level label matrix L (Section 3.1).

    Returns ``(n_frames, 3K + 3)`` float32 for the default features: columns
    ``[0, K)`` left phone, ``[K, 2K)`` current phone, ``[2K, 3K)`` right phone,
    ``[3K, 3K+3)`` state (beginning, middle, end).  Arguments as in
    :func:`frame_labels`; ``features`` picks blocks from :data:`FEATURES`.
    """
    fl = frame_labels(alignment, n_frames, fps, phone_set, alphabet=alphabet, mapping=mapping, states=states,
                      keep_short_phones=keep_short_phones, tolerance=tolerance, warn=warn)
    return encode_frame_labels(fl, features)


def encode_frame_labels(fl: FrameLabels, features: Sequence[str] = DEFAULT_FEATURES) -> np.ndarray:
    """Concatenate the feature blocks ``features`` of :data:`FEATURES` for ``fl``: ``(T, Σ d)`` float32."""
    blocks = []
    for name in features:
        if name not in FEATURES:
            raise ValueError(f"unknown label feature {name!r}; known: {sorted(FEATURES)}")
        b = np.asarray(FEATURES[name](fl, fl.phone_set), dtype=np.float32)
        if b.ndim != 2 or b.shape[0] != fl.n_frames:
            raise ValueError(f"feature {name!r} returned shape {b.shape}, expected ({fl.n_frames}, d)")
        blocks.append(b)
    return np.concatenate(blocks, axis=1)


def label_dim(phone_set=ARPABET) -> int:
    """Width of the default L: ``3K + 3``."""
    return 3 * get_phone_set(phone_set).K + N_STATES


def decode(L: np.ndarray, phone_set=ARPABET) -> list[tuple[str, str, str, int]]:
    """Inverse of the default :func:`encode` for inspection: per frame
    ``(left, current, right, state)``.  ``L`` is ``(T, 3K+3)``."""
    ps = get_phone_set(phone_set)
    K = ps.K
    L = np.asarray(L)
    if L.ndim != 2 or L.shape[1] != 3 * K + N_STATES:
        raise ValueError(f"L has shape {L.shape}; expected (T, {3 * K + N_STATES}) for phone set {ps.name!r}")
    out = []
    for row in L:
        out.append((ps.phones[int(row[:K].argmax())], ps.phones[int(row[K:2 * K].argmax())],
                    ps.phones[int(row[2 * K:3 * K].argmax())], int(row[3 * K:].argmax())))
    return out
