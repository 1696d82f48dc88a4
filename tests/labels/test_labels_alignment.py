"""The Alignment type: time conversion, validation, state merging."""

import numpy as np
import pytest

from talkinghead.errors import AlignmentError
from talkinghead.labels import Alignment, Segment, encode, frame_count, seconds_to_units
from talkinghead.labels.alignment import units_to_seconds_str


@pytest.mark.parametrize(
    "text,units",
    [
        ("0.1750", 1750000),
        ("2.5699999", 25699999),
        ("1.23456789", 12345679),  # truncation would give 12345678
        ("0.00000006", 1),  # truncation would give 0
        ("0.00000005", 0),  # exact tie -> even
        ("0.00000015", 2),  # exact tie -> even
        ("3", 30000000),
        ("1e-3", 10000),
    ],
)
def test_seconds_are_rounded_exactly(text, units):
    assert seconds_to_units(text) == units


def test_seconds_string_round_trip():
    for u in (0, 1, 9999999, 10000000, 33350000, 123456789012):
        assert seconds_to_units(units_to_seconds_str(u)) == u
    with pytest.raises(AlignmentError, match="not a time"):
        seconds_to_units("1.2.3", "f.lab", 4)
    with pytest.raises(AlignmentError, match="not a time"):
        seconds_to_units("nan")


def test_validation_errors_name_the_line():
    with pytest.raises(AlignmentError, match="empty alignment"):
        Alignment(())
    with pytest.raises(AlignmentError, match="overlapping") as exc:
        Alignment((Segment(0, 10, "a", line=1), Segment(5, 20, "b", line=2)), path="x.lab")
    assert exc.value.line == 2 and exc.value.path == "x.lab"
    with pytest.raises(AlignmentError, match="negative time"):
        Alignment((Segment(-5, 10, "a"),))
    with pytest.raises(AlignmentError, match="end 10 <= start 10"):
        Alignment((Segment(10, 10, "a"),))
    with pytest.raises(AlignmentError, match="mixed phone-level and state-level"):
        Alignment((Segment(0, 10, "a", 2), Segment(10, 20, "a")))
    with pytest.raises(AlignmentError, match="word"):
        Alignment((Segment(0, 10, "a"),), words=(Segment(0, 10, "w"), Segment(5, 10, "v")))


def test_phone_level_keeps_repeated_phones_apart():
    segs = [Segment(10 * k, 10 * k + 10, "t", 2 + k % 5) for k in range(10)]  # two "t" phones, 5 states each
    al = Alignment(tuple(segs))
    assert al.is_state_level
    pl = al.phone_level()
    assert [(s.start, s.end, s.phone) for s in pl.segments] == [(0, 50, "t"), (50, 100, "t")]
    assert al.phones == ["t", "t"]
    assert pl.phone_level() is pl


def test_numpy_scalar_fps():
    al = Alignment.from_phones([(0, 10**7, "aa")])
    assert frame_count(al, np.float64(29.97)) == frame_count(al, 29.97) == 30
    assert encode(al, np.int64(25), fps=np.int64(25)).shape == (25, 123)
    with pytest.raises(ValueError, match="positive"):
        frame_count(al, 0)
