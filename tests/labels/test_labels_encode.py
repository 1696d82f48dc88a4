"""The frame encoder L (Section 3.1) against real alignments and an independent reference loop."""

import math
from fractions import Fraction
import warnings
from pathlib import Path

import numpy as np
import pytest

from talkinghead.errors import AlignmentError
from talkinghead.labels import (
    ARPABET,
    FEATURES,
    Alignment,
    LabelWarning,
    decode,
    encode,
    frame_count,
    frame_labels,
    label_dim,
    read_alignment,
)

DATA = Path(__file__).resolve().parents[1] / "data" / "labels"
K = ARPABET.K


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LabelWarning)
        return fn(*a, **kw)


def reference_labels(alignment, n_frames, fps):
    """Straightforward per-frame loop: phone at the frame centre, neighbours as context, thirds as state.
    Assumes a contiguous alignment from 0 that covers every frame centre.  Exact rational times."""
    segs = ARPABET.map_alignment(alignment).phone_level().segments
    fps = Fraction(str(fps))
    out = []
    for t in range(n_frames):
        c = Fraction(2 * t + 1, 2) * 10**7 / fps
        i = next(k for k, s in enumerate(segs) if s.start <= c < s.end)
        left = segs[i - 1].phone if i > 0 else "sil"
        right = segs[i + 1].phone if i + 1 < len(segs) else "sil"
        frac = (c - segs[i].start) / (segs[i].end - segs[i].start)
        out.append((left, segs[i].phone, right, min(int(frac * 3), 2)))
    return out


def test_frame_counts_of_slt_a0001_phone_and_state_level():
    ph = read_alignment(DATA / "slt_arctic_a0001_phone_align_full.lab")
    st = read_alignment(DATA / "slt_arctic_a0001_state_align_full.lab")
    # 3.335 s at 25 fps = 83.375 frames: ceil -> 84; frame centres (t + 0.5)/25 < 3.335 -> t <= 82 -> 83
    for al in (ph, st):
        assert frame_count(al, 25) == math.ceil(al.end * 25 / 1e7) == 84
        assert frame_count(al, 25, "centres") == frame_count(al, 25, "segments") == 83
    # the "segments" rule is the sum over segments of the frames each owns
    fl = _quiet(frame_labels, ph, 83, 25)
    assert np.bincount(fl.segment).sum() == frame_count(ph, 25, "segments")
    assert fl.padded_frames == 0


@pytest.mark.parametrize("fps", [25, 29.97, 60])
@pytest.mark.parametrize("name", ["slt_arctic_a0001_phone_align_full.lab", "arctic_a0002_festival_slt_hts.segs",
                                  "merlin_testutt_001_full.lab"])
def test_encode_matches_reference_loop(name, fps):
    al = read_alignment(DATA / name)
    n = frame_count(al, fps, "centres")
    L = _quiet(encode, al, n, fps=fps, states="thirds")
    assert L.shape == (n, 3 * K + 3) == (n, label_dim()) and L.dtype == np.float32
    assert np.all(L.sum(axis=1) == 4) and set(np.unique(L)) <= {0.0, 1.0}
    assert decode(L) == reference_labels(al, n, fps)


def test_phone_and_state_level_give_the_same_L():
    ph = read_alignment(DATA / "slt_arctic_a0001_phone_align_full.lab")
    st = read_alignment(DATA / "slt_arctic_a0001_state_align_full.lab")
    n = frame_count(ph, 25)
    Lp = encode(ph, n, states="thirds")
    Ls = encode(st, n, states="thirds")
    np.testing.assert_array_equal(Lp, Ls)
    Lh = encode(st, n)  # auto -> HTS states for state-level labels
    np.testing.assert_array_equal(Lh[:, : 3 * K], Lp[:, : 3 * K])
    assert not np.array_equal(Lh[:, 3 * K:], Lp[:, 3 * K:])


def test_hts_state_mapping_five_states():
    st = read_alignment(DATA / "slt_arctic_a0001_state_align_full.lab")
    n = frame_count(st, 25)
    fl = frame_labels(st, n, 25, states="hts")
    expected = {2: 0, 3: 0, 4: 1, 5: 2, 6: 2}  # floor(3 (p + 1/2) / 5) for p = 0..4
    for t in range(n):
        c = (t + 0.5) * 400000
        seg = next((s for s in st.segments if s.start <= c < s.end), None)
        if seg is not None:
            assert fl.state[t] == expected[seg.state], t
        else:
            assert fl.current[t] == ARPABET.silence_index  # padding after the end


def test_edges_have_silence_context():
    al = read_alignment(DATA / "arctic_a0001_mb-us1.pho")  # starts with a vowel, no leading pause
    n = frame_count(al, 25)
    fl = _quiet(frame_labels, al, n, 25)
    assert ARPABET.phones[fl.current[0]] == "ao"
    assert fl.left[0] == ARPABET.silence_index
    assert fl.right[-1] == ARPABET.silence_index


def test_gaps_are_silence():
    al = Alignment.from_phones([(0, 800000, "m"), (1600000, 2400000, "aa")])  # gap 0.08..0.16 s
    fl = frame_labels(al, 6, 25)
    assert [ARPABET.phones[i] for i in fl.current] == ["m", "m", "sil", "sil", "aa", "aa"]
    assert ARPABET.phones[fl.left[4]] == "sil" and ARPABET.phones[fl.right[1]] == "sil"
    late = Alignment.from_phones([(800000, 1600000, "b")])  # starts after 0
    assert [ARPABET.phones[i] for i in frame_labels(late, 4, 25).current] == ["sil", "sil", "b", "b"]


def test_adjacent_silences_are_merged():
    al = read_alignment(DATA / "vctk_p225_001_mono.lab")  # starts with "pau pau"
    fl = _quiet(frame_labels, al, frame_count(al, 25), 25)
    assert [s.phone for s in fl.segments[:2]] == ["sil", "p"]
    assert fl.segments[0].end == 2850000


def test_video_longer_or_shorter_than_alignment():
    al = read_alignment(DATA / "arctic_a0005_festival_slt_hts.segs")  # 1.56 s = 39 frames
    n = frame_count(al, 25)
    fl = frame_labels(al, n + 4, 25)  # 0.16 s more video: padded with silence
    assert fl.padded_frames == 4 and np.all(fl.current[n:] == ARPABET.silence_index)
    short = frame_labels(al, n - 4, 25)  # 0.16 s less video: cut
    assert short.n_frames == n - 4 and short.trimmed_seconds == pytest.approx(0.16)
    np.testing.assert_array_equal(encode(al, n - 4), encode(al, n)[: n - 4])
    with pytest.raises(AlignmentError, match=r"shorter than the video.*39 frames.*video 60 frames") as exc:
        encode(al, n + 21)
    assert exc.value.path == str(DATA / "arctic_a0005_festival_slt_hts.segs")
    with pytest.raises(AlignmentError, match="longer than the video"):
        encode(al, n - 10)
    assert encode(al, n + 21, tolerance=1.0).shape == (n + 21, 3 * K + 3)


def test_vanishing_phones_warn_and_can_be_kept():
    al = read_alignment(DATA / "slt_arctic_a0009_phone_align_full.lab")
    n = frame_count(al, 25)
    with pytest.warns(LabelWarning, match=r"2 phone\(s\) shorter than a frame.*'eh' at 1.710 s"):
        fl = frame_labels(al, n, 25)
    owned = set(fl.segment.tolist())
    missing = [i for i in range(len(fl.segments)) if i not in owned]
    assert len(missing) == 2 and [fl.segments[i] for i in missing] == fl.vanished
    for i in missing:  # short phones still appear as context of their neighbours
        idx = ARPABET.index(fl.segments[i].phone)
        assert np.any(fl.right[fl.segment == i - 1] == idx) or np.any(fl.left[fl.segment == i + 1] == idx)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LabelWarning)
        kept = frame_labels(al, n, 25, keep_short_phones=True)
    assert set(kept.segment.tolist()) == set(range(len(kept.segments))) and kept.vanished == []
    assert np.all(np.diff(kept.segment) >= 0)  # still in time order
    assert np.sum(kept.segment != fl.segment) == 2  # exactly one frame given to each


def test_custom_feature_block():
    al = read_alignment(DATA / "arctic_a0005_festival_slt_hts.segs")
    FEATURES["is_silence"] = lambda fl, ps: (fl.current == ps.silence_index).astype(np.float32)[:, None]
    try:
        L = encode(al, 39, features=("current", "is_silence"))
    finally:
        del FEATURES["is_silence"]
    assert L.shape == (39, K + 1)
    np.testing.assert_array_equal(L[:, K], L[:, ARPABET.silence_index])
    with pytest.raises(ValueError, match="unknown label feature"):
        encode(al, 39, features=("nope",))


def test_bad_arguments():
    al = read_alignment(DATA / "arctic_a0005_festival_slt_hts.segs")
    with pytest.raises(AlignmentError, match="at least one"):
        encode(al, 0)
    with pytest.raises(AlignmentError, match="needs state-level"):
        encode(al, 39, states="hts")
    with pytest.raises(ValueError):
        frame_count(al, 25, rule="floor")
    with pytest.raises(ValueError, match="shape"):
        decode(np.zeros((3, 10)))
