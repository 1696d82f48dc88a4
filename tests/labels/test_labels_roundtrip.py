"""Write -> read round trips of HTK .lab and TextGrid files (property-based)."""

from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from talkinghead.errors import AlignmentError  # noqa: E402
from talkinghead.labels import Alignment, Segment, read_alignment, write_lab, write_textgrid  # noqa: E402
from talkinghead.labels.readers import _STATE_RE, current_phone  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data" / "labels"

# label text: printable, no whitespace (HTK), includes quotes and non-ASCII for TextGrid escaping
symbols = st.text(
    alphabet=st.one_of(
        st.sampled_from("ab@=-+[]2\"ɑʲ_#!;<"),
        st.characters(blacklist_categories=("Cs", "Cc", "Zs", "Zl", "Zp"), blacklist_characters="\x85\u180e"),
    ),
    min_size=1, max_size=6,
).filter(lambda s: s == s.strip() and not any(c.isspace() for c in s))


@st.composite
def alignments(draw, states=False, gaps=True, words=False):
    n = draw(st.integers(1, 25))
    t = draw(st.integers(0, 10**7)) if gaps else 0
    segs = []
    for _ in range(n):
        phone = draw(symbols)
        k_states = range(2, 7) if states else [None]
        for k in k_states:
            d = draw(st.integers(1, 3 * 10**6))
            segs.append(Segment(t, t + d, phone, k))
            t += d
        if gaps:
            t += draw(st.sampled_from([0, 0, 1, 12345]))
    w = None
    if words:
        w = (Segment(segs[0].start, segs[-1].end, draw(symbols)),)
    return Alignment(tuple(segs), words=w)


SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(al=st.one_of(alignments(), alignments(states=True)))
def test_lab_round_trip_is_exact(tmp_path, al):
    p = tmp_path / "x.lab"
    try:
        write_lab(al, p)
    except AlignmentError as exc:  # only labels that would read back as contexts / states are refused
        assert "would read back" in str(exc)
        assert any(current_phone(s.phone) != s.phone or _STATE_RE.match(s.phone) for s in al.segments)
        assert not p.exists()
        return
    back = read_alignment(p)
    assert back.segments == al.segments


@SETTINGS
@given(al=alignments(words=True))
def test_textgrid_round_trip_is_exact(tmp_path, al):
    p = tmp_path / "x.TextGrid"
    write_textgrid(al, p)
    back = read_alignment(p)
    # the alignment spans the tier (0 .. the grid's end): its unlabelled edges read back as silence
    segs = list(al.phone_level().segments)
    end = max(segs[-1].end, al.words[-1].end if al.words else 0)
    expect = ([Segment(0, segs[0].start, "sil")] if segs[0].start > 0 else []) + segs \
        + ([Segment(segs[-1].end, end, "sil")] if segs[-1].end < end else [])
    assert back.segments == tuple(expect)
    assert back.words == al.words


@pytest.mark.parametrize("name", ["slt_arctic_a0009_state_align_full.lab", "arctic_a0003_festival_slt_hts.segs",
                                  "ljspeech_mfa1_LJ001-0001.TextGrid", "mfa_michael_long.TextGrid",
                                  "arctic_a0004_mb-us1.pho"])
def test_real_files_round_trip(tmp_path, name):
    al = read_alignment(DATA / name)
    write_lab(al, tmp_path / "a.lab")
    assert read_alignment(tmp_path / "a.lab").segments == al.segments
    write_textgrid(al, tmp_path / "a.TextGrid")
    back = read_alignment(tmp_path / "a.TextGrid")
    assert back.segments == al.phone_level().segments
    assert back.words == al.words


def test_unwritable_labels(tmp_path):
    al = Alignment((Segment(0, 10, "a b"),))
    with pytest.raises(AlignmentError, match="whitespace"):
        write_lab(al, tmp_path / "bad.lab")
    assert not (tmp_path / "bad.lab").exists()
    with pytest.raises(AlignmentError, match="spaces"):
        write_textgrid(Alignment((Segment(0, 10, " a"),)), tmp_path / "bad.TextGrid")
