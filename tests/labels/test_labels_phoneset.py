"""Phone sets: ARPAbet normalisation, alphabets, unknown symbols, custom phone-set files."""

from pathlib import Path

import numpy as np
import pytest

from talkinghead.errors import PhoneSetError
from talkinghead.labels import ARPABET, Alignment, PhoneSet, read_alignment
from talkinghead.labels.phoneset import ARPABET_PHONES, get_phone_set

DATA = Path(__file__).resolve().parents[1] / "data" / "labels"


def test_arpabet_is_39_plus_silence():
    assert ARPABET.K == 40 and len(set(ARPABET.phones)) == 40
    assert ARPABET.silence == "sil" and ARPABET.index("sil") == ARPABET.silence_index
    assert set(ARPABET_PHONES) <= set(ARPABET.phones) and len(ARPABET_PHONES) == 39


@pytest.mark.parametrize(
    "symbol,expected",
    [
        ("ax", "ah"), ("pau", "sil"), ("AH0", "ah"), ("IY1", "iy"), ("ER2", "er"), ("sp", "sil"), ("spn", "sil"),
        ("", "sil"), ("SIL", "sil"), ("h#", "sil"), ("axr", "er"), ("DH", "dh"), ("zh", "zh"), ("_", "sil"),
    ],
)
def test_native_normalisation(symbol, expected):
    assert ARPABET.normalise(symbol) == expected


@pytest.mark.parametrize(
    "symbol,expected",
    [("T", "th"), ("t", "t"), ("@", "ah"), ("r=", "er"), ("EI", "ey"), ("dZ", "jh"), ("{", "ae"), ("p_h", "p"),
     ("_", "sil"), ("D", "dh"), ("N", "ng"), ("AI", "ay")],
)
def test_sampa_normalisation(symbol, expected):
    assert ARPABET.normalise(symbol, alphabet="sampa") == expected


@pytest.mark.parametrize("symbol,expected", [("ɹ", "r"), ("tʲ", "t"), ("ɫ", "l"), ("aj", "ay"), ("ɚ", "er"),
                                             ("ɑː", "aa"), ("ə", "ah"), ("θ", "th"), ("ŋ", "ng")])
def test_ipa_normalisation(symbol, expected):
    assert ARPABET.normalise(symbol, alphabet="ipa") == expected


def test_alphabet_detection_on_real_files():
    assert ARPABET.detect_alphabet(read_alignment(DATA / "slt_arctic_a0001_phone_align_full.lab").phones) == "arpabet"
    assert ARPABET.detect_alphabet(read_alignment(DATA / "ljspeech_mfa1_LJ001-0001.TextGrid").phones) == "arpabet"
    assert ARPABET.detect_alphabet(read_alignment(DATA / "jtgt_arctic_a0001.TextGrid").phones) == "sampa"
    assert ARPABET.detect_alphabet(read_alignment(DATA / "mfa_michael_long.TextGrid").phones) == "ipa"
    # upper-case ARPAbet "T" is t, X-SAMPA "T" (mixed-case file) is th
    upper = Alignment.from_phones([(0, 10, "T"), (10, 20, "AH0"), (20, 30, "DH")])
    assert ARPABET.map_alignment(upper).phones == ["t", "ah", "dh"]
    mixed = Alignment.from_phones([(0, 10, "T"), (10, 20, "@"), (20, 30, "s")])
    assert ARPABET.map_alignment(mixed).phones == ["th", "ah", "s"]


def test_unknown_symbol_names_symbol_file_and_line(tmp_path):
    lines = (DATA / "vctk_p225_001_mono.lab").read_text().splitlines()
    lines[6] = lines[6].replace("k", "qq")
    p = tmp_path / "unknown.lab"
    p.write_text("\n".join(lines) + "\n")
    al = read_alignment(p)
    with pytest.raises(PhoneSetError) as exc:
        ARPABET.map_alignment(al)
    msg = str(exc.value)
    assert "'qq'" in msg and f"{p}:7" in msg and "map it to a phone of the set" in msg and "in Python" not in msg
    # an explicit mapping resolves it
    reference = ARPABET.map_alignment(read_alignment(DATA / "vctk_p225_001_mono.lab")).phones
    assert ARPABET.map_alignment(al, mapping={"qq": "k"}).phones == reference
    with pytest.raises(PhoneSetError, match="not a phone"):
        ARPABET.map_alignment(al, mapping={"qq": "nonsense"})


def test_indices_match_phone_order():
    al = read_alignment(DATA / "arctic_a0005_festival_slt_hts.segs")
    idx = ARPABET.indices(al)
    assert idx.dtype == np.int64 and len(idx) == len(al)
    assert [ARPABET.phones[i] for i in idx] == ARPABET.map_alignment(al).phones


def test_custom_phone_set_file_round_trip(tmp_path):
    p = tmp_path / "tiny.phones"
    p.write_text("# a tiny set\n%name tiny\n%silence pau\npau sil _\na aa ah\ni iy  # comment\nt\n")
    ps = PhoneSet.from_file(p)
    assert ps.name == "tiny" and ps.phones == ("pau", "a", "i", "t") and ps.silence == "pau"
    assert ps.normalise("aa") == "a" and ps.normalise("_") == "pau"
    with pytest.raises(PhoneSetError, match="'iy0'"):
        ps.normalise("iy0")  # custom sets are exact and case-sensitive
    q = tmp_path / "again.phones"
    q.write_text(ps.to_text())
    again = PhoneSet.from_file(q)
    assert again.phones == ps.phones and dict(again.aliases) == dict(ps.aliases)
    assert get_phone_set(str(q)).phones == ps.phones


@pytest.mark.parametrize(
    "text,pattern",
    [
        ("a\nb\n", "no silence phone"),
        ("%silence x\na\n", "not one of the listed phones"),
        ("sil\na\na\n", r"tiny.phones:3: phone 'a' is listed twice"),
        ("sil\na b\nc b\n", "alias 'b' is already used"),
        ("%bogus 1\nsil\n", "unknown directive"),
        ("# nothing\n", "lists no phones"),
    ],
)
def test_bad_phone_set_files(tmp_path, text, pattern):
    p = tmp_path / "tiny.phones"
    p.write_text(text)
    with pytest.raises(PhoneSetError, match=pattern):
        PhoneSet.from_file(p)


def test_bad_phone_set_construction():
    with pytest.raises(PhoneSetError, match="more than once"):
        PhoneSet(("sil", "a", "a"))
    with pytest.raises(PhoneSetError, match="silence"):
        PhoneSet(("a", "b"))
    with pytest.raises(PhoneSetError, match="not in phone set"):
        PhoneSet(("sil", "a"), aliases={"x": "y"})
