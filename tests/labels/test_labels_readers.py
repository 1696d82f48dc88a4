"""Readers against the real files in tests/data/labels and malformed variants of them."""

from pathlib import Path

import pytest

from talkinghead.errors import AlignmentError, FileFormatError
from talkinghead.labels import ARPABET, Alignment, detect_format, read_alignment, read_mlf
from talkinghead.labels.readers import current_phone

DATA = Path(__file__).resolve().parents[1] / "data" / "labels"

#: Every alignment fixture and the format it must be detected as.
EXPECTED_FORMAT = {
    "slt_arctic_a0001_phone_align_full.lab": "htk",
    "slt_arctic_a0001_state_align_full.lab": "htk",
    "slt_arctic_a0009_phone_align_full.lab": "htk",
    "slt_arctic_a0009_state_align_full.lab": "htk",
    "merlin_testutt_001_mono.lab": "htk",
    "merlin_testutt_001_full.lab": "htk",
    "vctk_p225_001_mono.lab": "htk",
    "arctic_a0001_cmu_autolab.lab": "xlabel",
    "jtgt_arctic_a0001.xlab": "xlabel",
    "jtgt_arctic_a0001.TextGrid": "textgrid",
    "mfa_michael_long.TextGrid": "textgrid",
    "mfa_michaelandsickmichael_short.TextGrid": "textgrid",
    "ljspeech_mfa1_LJ001-0001.TextGrid": "textgrid",
    "ljspeech_mfa1_LJ001-0002.TextGrid": "textgrid",
    "ljspeech_mfa1_LJ001-0003.TextGrid": "textgrid",
}
for n in (1, 2, 3, 4, 5, 9):
    EXPECTED_FORMAT[f"arctic_a000{n}_festival_slt_hts.segs"] = "xlabel"
    EXPECTED_FORMAT[f"arctic_a000{n}_mb-us1.pho"] = "pho"

#: Files that are refused on purpose, with the documented reason.
REFUSED = {"mfa_michaelandsickmichael_short.TextGrid": "no phone tier"}
#: Not alignments (phoneme strings without times, espeak event dumps): refused by detection.
NOT_ALIGNMENTS = ["espeak-ng_en-us_x.tsv", "espeak-ng_en-us_ipa.tsv", "arctic_a0001_espeak-ng_en-us_events.txt"]


def test_fixture_list_is_complete():
    on_disk = {p.name for p in DATA.iterdir() if p.name not in ("README.md", "COPYING.cmu_arctic")}
    assert on_disk == set(EXPECTED_FORMAT) | set(NOT_ALIGNMENTS)


@pytest.mark.parametrize("name", NOT_ALIGNMENTS)
def test_files_that_are_not_alignments_are_refused(name):
    path = DATA / name
    with pytest.raises(AlignmentError, match="cannot tell the alignment format") as exc:
        read_alignment(path)
    assert exc.value.path == str(path) and exc.value.line == 1


@pytest.mark.parametrize("name", sorted(EXPECTED_FORMAT))
def test_every_real_file_parses_or_is_refused(name):
    path = DATA / name
    assert detect_format(path.read_text(encoding="utf-8"), path) == EXPECTED_FORMAT[name]
    if name in REFUSED:
        with pytest.raises(AlignmentError, match=REFUSED[name]) as exc:
            read_alignment(path)
        assert exc.value.path == str(path)
        return
    al = read_alignment(path)
    assert isinstance(al, Alignment) and len(al) > 0
    starts = [s.start for s in al.segments]
    assert starts == sorted(starts)
    assert all(s.line is not None and s.line >= 1 for s in al.segments)
    # and every symbol maps into ARPAbet + silence
    mapped = ARPABET.map_alignment(al)
    assert set(mapped.phones) <= set(ARPABET.phones)


def test_phone_and_state_level_slt_agree():
    for uid in ("a0001", "a0009"):
        ph = read_alignment(DATA / f"slt_arctic_{uid}_phone_align_full.lab")
        st = read_alignment(DATA / f"slt_arctic_{uid}_state_align_full.lab")
        assert st.is_state_level and not ph.is_state_level
        assert len(st) == 5 * len(ph)
        assert {s.state for s in st.segments} == {2, 3, 4, 5, 6}
        merged = st.phone_level()
        assert [(s.start, s.end, s.phone) for s in merged.segments] == [
            (s.start, s.end, s.phone) for s in ph.segments
        ]


def test_htk_full_context_gives_current_phone_and_exact_times():
    al = read_alignment(DATA / "slt_arctic_a0001_phone_align_full.lab")
    assert al.segments[0].start == 0 and al.segments[0].end == 2050000
    assert al.phones[:4] == ["sil", "ao", "th", "er"]
    assert al.end == 33350000 and al.phones[-1] == "sil"
    assert current_phone("x^pau-ao+l=m@1_2/A:0_0_0") == "ao"
    assert current_phone("a-b+c") == "b" and current_phone("pau") == "pau"


def test_mono_and_full_merlin_labels_agree_and_keep_off_grid_times():
    mono = read_alignment(DATA / "merlin_testutt_001_mono.lab")
    full = read_alignment(DATA / "merlin_testutt_001_full.lab")
    assert [(s.start, s.end, s.phone) for s in mono.segments] == [(s.start, s.end, s.phone) for s in full.segments]
    assert mono.segments[1].end == 3250300  # not on a 5 ms grid: kept exactly


def test_xlabel_seconds_are_rounded_not_truncated():
    al = read_alignment(DATA / "arctic_a0001_festival_slt_hts.segs")
    assert al.segments[0].start == 0 and al.segments[0].end == 1750000
    assert al.end == 33250000
    cmu = read_alignment(DATA / "arctic_a0001_cmu_autolab.lab")
    assert cmu.segments[0].phone == "pau"  # trailing spaces stripped
    assert cmu.segments[0].end == 400000 and cmu.end == 32200000


def test_festival_segs_and_natural_hts_labels_map_to_the_same_phones():
    for uid in ("a0001", "a0009"):
        hts = ARPABET.map_alignment(read_alignment(DATA / f"slt_arctic_{uid}_phone_align_full.lab"))
        segs = ARPABET.map_alignment(read_alignment(DATA / f"arctic_{uid}_festival_slt_hts.segs"))
        strip = lambda a: [p for p in a.phones if p != "sil"]  # noqa: E731  pauses differ by prosody
        assert strip(hts) == strip(segs)
        assert set(hts.phones) | set(segs.phones) <= set(ARPABET.phones)
    cmu = ARPABET.map_alignment(read_alignment(DATA / "arctic_a0001_cmu_autolab.lab"))
    assert strip(cmu) == strip(ARPABET.map_alignment(read_alignment(DATA / "slt_arctic_a0001_phone_align_full.lab")))


def test_xsampa_textgrid_and_xlabel_agree_with_arpabet_labels():
    tg = ARPABET.map_alignment(read_alignment(DATA / "jtgt_arctic_a0001.TextGrid"))
    xl = ARPABET.map_alignment(read_alignment(DATA / "jtgt_arctic_a0001.xlab"))
    assert tg.phones == xl.phones
    assert [s.end for s in tg.segments] == [s.end for s in xl.segments]
    hts = ARPABET.map_alignment(read_alignment(DATA / "slt_arctic_a0001_phone_align_full.lab"))
    assert [p for p in tg.phones if p != "sil"] == [p for p in hts.phones if p != "sil"]


def test_textgrid_tiers_words_and_gaps():
    al = read_alignment(DATA / "ljspeech_mfa1_LJ001-0002.TextGrid")
    assert al.words is not None and [w.phone for w in al.words] == ["in", "being", "comparatively", "modern"]
    assert al.segments[0].phone == "IH1"  # CMUdict stress kept as read
    words = read_alignment(DATA / "ljspeech_mfa1_LJ001-0002.TextGrid", tier="words")
    assert words.phones == ["in", "being", "comparatively", "modern", "sil"]  # the tier's end is silence
    ipa = read_alignment(DATA / "mfa_michael_long.TextGrid")
    assert ipa.phones[:4] == ["m", "ɑ", "n", "tʲ"]
    assert ARPABET.map_alignment(ipa).phones[:4] == ["m", "aa", "n", "t"]
    with pytest.raises(AlignmentError, match="no interval tier named 'nope'"):
        read_alignment(DATA / "mfa_michael_long.TextGrid", tier="nope")


def test_short_textgrid_with_multiline_text():
    al = read_alignment(DATA / "mfa_michaelandsickmichael_short.TextGrid", tier="michael")
    assert len(al) == 5  # 7 intervals, 4 of them empty: 2 inner gaps, and the 2 edges as silence
    assert al.segments[0].phone == "sil" and al.segments[-1].phone == "sil"
    assert al.segments[1].phone.startswith("this is the acoustic corpus")
    assert "\n" in al.segments[1].phone and al.segments[1].phone.endswith("cares")


def test_long_and_short_textgrid_formats_agree(tmp_path):
    # Write the short format of a real long-format file by hand (Praat's short format = bare values).
    long_al = read_alignment(DATA / "jtgt_arctic_a0001.TextGrid")
    text = (DATA / "jtgt_arctic_a0001.TextGrid").read_text()
    values = []
    for ln in text.splitlines():
        ln = ln.strip()
        if "=" in ln and not ln.startswith(("File type", "Object class")):
            values.append(ln.split("=", 1)[1].strip())
        elif ln.startswith(("File type", "Object class")):
            values.append(ln.split("=", 1)[1].strip())
        elif ln.startswith("tiers?"):
            values.append("<exists>")
    short = tmp_path / "short.TextGrid"
    short.write_text("\n".join(values[:2]) + "\n\n" + "\n".join(values[2:]) + "\n")
    short_al = read_alignment(short)
    assert short_al.segments == long_al.segments


@pytest.mark.parametrize("codec", ["utf-16", "utf-16-le", "utf-16-be", "utf-8-sig"])
def test_textgrid_unicode_encodings(tmp_path, codec):
    src = DATA / "mfa_michael_long.TextGrid"
    ref = read_alignment(src)
    p = tmp_path / f"michael_{codec}.TextGrid"
    p.write_bytes(src.read_text(encoding="utf-8").encode(codec))
    assert read_alignment(p).segments == ref.segments


def test_mbrola_pho_durations_in_ms():
    al = read_alignment(DATA / "arctic_a0001_mb-us1.pho")
    assert al.alphabet == "sampa"
    assert al.segments[0] .phone == "O" and al.segments[0].end == 530000  # 53 ms
    assert al.segments[1].start == 530000 and al.segments[1].end == 530000 + 1130000
    # the file's last phone is "_ 1" (1 ms)
    assert al.segments[-1].duration == 10000


def test_mlf_reader(tmp_path):
    lab1 = (DATA / "merlin_testutt_001_mono.lab").read_text()
    lab2 = (DATA / "vctk_p225_001_mono.lab").read_text()
    mlf = tmp_path / "all.mlf"
    mlf.write_text('#!MLF!#\n"*/testutt_001.lab"\n' + lab1 + '.\n"*/p225_001.lab"\n' + lab2 + ".\n")
    entries = read_mlf(mlf)
    assert list(entries) == ["*/testutt_001.lab", "*/p225_001.lab"]
    assert entries["*/p225_001.lab"].segments == read_alignment(DATA / "vctk_p225_001_mono.lab").segments
    assert read_alignment(mlf, utterance="p225_001").segments == entries["*/p225_001.lab"].segments
    with pytest.raises(AlignmentError, match="holds 2 utterances"):
        read_alignment(mlf)
    trunc = tmp_path / "trunc.mlf"
    trunc.write_text('#!MLF!#\n"*/testutt_001.lab"\n' + lab1)
    with pytest.raises(AlignmentError, match="not terminated") as exc:
        read_alignment(trunc)
    assert exc.value.line == 2


# ---------------------------------------------------------------- malformed inputs
def _lines_of(name):
    return (DATA / name).read_text(encoding="utf-8").splitlines(keepends=True)


def _expect(path, pattern, line=None):
    with pytest.raises(AlignmentError, match=pattern) as exc:
        read_alignment(path)
    assert isinstance(exc.value, FileFormatError)
    assert exc.value.path == str(path)
    assert str(path) in str(exc.value)
    if line is not None:
        assert exc.value.line == line
    return exc.value


def test_overlapping_htk_segments(tmp_path):
    lines = _lines_of("vctk_p225_001_mono.lab")
    lines[4] = "   3500000    3900000 l\n"  # starts before line 4 ends (3600000)
    p = tmp_path / "overlap.lab"
    p.write_text("".join(lines))
    _expect(p, "overlapping", line=5)


def test_negative_and_empty_segments(tmp_path):
    p = tmp_path / "neg.lab"
    lines = _lines_of("vctk_p225_001_mono.lab")
    lines[2] = "   2850000    2800000 p\n"
    p.write_text("".join(lines))
    _expect(p, "end 2800000 <= start 2850000", line=3)
    q = tmp_path / "negstart.lab"
    q.write_text("-100 2000 pau\n")
    _expect(q, "negative time", line=1)


def test_xlabel_going_backwards(tmp_path):
    lines = _lines_of("arctic_a0001_festival_slt_hts.segs")
    lines[5] = "0.3000 100 er\n"
    p = tmp_path / "back.segs"
    p.write_text("".join(lines))
    _expect(p, "before the previous end", line=6)


def test_truncated_files(tmp_path):
    tg = (DATA / "jtgt_arctic_a0001.TextGrid").read_text()
    p = tmp_path / "trunc.TextGrid"
    p.write_text(tg[: len(tg) // 2])
    err = _expect(p, "truncated")
    assert err.line is not None and err.line > 10
    q = tmp_path / "trunc2.TextGrid"
    cut = tg.index('text = "T"') + len('text = "T')  # inside a string
    q.write_text(tg[:cut])
    _expect(q, "unterminated string")
    h = tmp_path / "header_only.segs"
    h.write_text("#\n")
    _expect(h, "no segments after the header")
    e = tmp_path / "empty.lab"
    e.write_text("\n\n")
    _expect(e, "empty file")


def test_htk_bad_columns(tmp_path):
    p = tmp_path / "float.lab"
    p.write_text("0 100000 sil\n100000 2.5e5 a\n")
    _expect(p, "not an integer", line=2)
    q = tmp_path / "notimes.lab"
    q.write_text("0 100000 sil\n100000 200000 a\nb\n")
    _expect(q, "has no times", line=3)
    r = tmp_path / "twocol.lab"
    r.write_text("0 sil\n100000 a\n200000 300000 b\n")
    al = read_alignment(r)
    assert [(s.start, s.end) for s in al.segments] == [(0, 100000), (100000, 200000), (200000, 300000)]


def test_wrong_encoding(tmp_path):
    p = tmp_path / "latin1.TextGrid"
    text = (DATA / "jtgt_arctic_a0001.TextGrid").read_text()
    p.write_bytes(text.replace('text = "O"', 'text = "é"', 1).encode("latin-1"))
    err = _expect(p, "cannot decode as utf-8")
    assert err.line == text.splitlines().index('\t\t\t\ttext = "O"') + 1
    assert read_alignment(p, encoding="latin-1").phones[1] == "é"
    b = tmp_path / "binary.lab"
    b.write_bytes(b"\x00\x01\x02\x03garbage")
    with pytest.raises(AlignmentError):
        read_alignment(b)


def test_empty_tier(tmp_path):
    tg = (DATA / "mfa_michael_long.TextGrid").read_text()
    head, rest = tg.split('name = "phones"', 1)
    empty = head + 'name = "phones"\n        xmin = 0\n        xmax = 1.358685\n        intervals: size = 1\n' \
        '        intervals [1]:\n            xmin = 0\n            xmax = 1.358685\n            text = ""\n'
    p = tmp_path / "empty_tier.TextGrid"
    p.write_text(empty)
    _expect(p, "tier 'phones' is empty")


def test_missing_file_and_unknown_format(tmp_path):
    _expect(tmp_path / "nope.lab", "no such file")
    p = tmp_path / "x.txt"
    p.write_text("hello world\n")
    _expect(p, "cannot tell the alignment format")
    with pytest.raises(AlignmentError, match="unknown alignment format"):
        read_alignment(DATA / "vctk_p225_001_mono.lab", format="wav")
    # explicit override works and aliases are accepted
    assert read_alignment(DATA / "arctic_a0001_festival_slt_hts.segs", format="segs").end == 33250000


def test_zero_length_segments_are_dropped_with_a_warning(tmp_path, caplog):
    lines = _lines_of("arctic_a0001_festival_slt_hts.segs")
    lines.insert(3, lines[2].replace("pau", "hh"))  # same end time as the pau line
    p = tmp_path / "zero.segs"
    p.write_text("".join(lines))
    with caplog.at_level("WARNING", logger="talkinghead.labels.readers"):
        al = read_alignment(p)
    assert "zero-length" in caplog.text
    assert al.segments == read_alignment(DATA / "arctic_a0001_festival_slt_hts.segs").segments


def test_textgrid_span_is_the_tier_and_its_empty_edges_are_silence(tmp_path):
    """Issue 13.9: MFA writes "" for the silence up to the end of the file; the alignment must end
    where the tier ends, so a video as long as the file encodes."""
    from talkinghead.labels import Alignment, Segment, encode, frame_count, write_textgrid

    src = DATA / "ljspeech_mfa1_LJ001-0002.TextGrid"
    text = src.read_text().replace("1.899546485260771", "2.5")  # 0.62 s of trailing "" (> the 0.2 s tolerance)
    (tmp_path / "long_tail.TextGrid").write_text(text)
    al = read_alignment(tmp_path / "long_tail.TextGrid")
    assert al.end == 25_000_000 and al.segments[-1].phone == "sil" and al.segments[-1].start == 18_800_000
    assert al.segments[-2] == read_alignment(src).segments[-2]  # the labelled phones are unchanged
    n = frame_count(al, 25)
    assert n == 63
    L = encode(al, n, 25, warn=False)
    assert L.shape[0] == n
    # a leading empty interval is silence too
    write_textgrid(Alignment((Segment(5_000_000, 9_000_000, "aa"), Segment(9_000_000, 12_000_000, "b"))),
                   tmp_path / "lead.TextGrid")
    lead = read_alignment(tmp_path / "lead.TextGrid")
    assert lead.phones == ["sil", "aa", "b"] and lead.start == 0


# ----------------------------------------------------------------------------- times in seconds

def test_a_lab_in_seconds_is_read_as_start_end_label_not_as_headerless_xlabel(tmp_path):
    p = tmp_path / "ws.lab"   # wavesurfer / Audacity: start end label, seconds
    p.write_text("0.1 0.5 sil\n0.5 0.75 hh\n0.75 1.2 ax\n")
    assert detect_format(p.read_text()) == "seconds"
    al = read_alignment(p)
    assert [(s.start, s.end, s.phone) for s in al.segments] == [
        (1000000, 5000000, "sil"), (5000000, 7500000, "hh"), (7500000, 12000000, "ax")]


def test_audacity_labels_tab_separated_with_gaps_and_an_integer_start(tmp_path):
    p = tmp_path / "aud.txt"
    p.write_text("0\t0.250000\tsil\n0.300000\t0.512345\tk\n0.512345\t0.700000\tae\n")
    al = read_alignment(p)
    assert [(s.start, s.end, s.phone) for s in al.segments] == [
        (0, 2500000, "sil"), (3000000, 5123450, "k"), (5123450, 7000000, "ae")]


def test_headerless_xlabel_stays_xlabel_and_format_seconds_can_be_forced(tmp_path):
    x = tmp_path / "x.lab"
    x.write_text("0.25 125 sil\n0.5 125 hh\n0.9 125 ax\n")   # end colour label
    assert detect_format(x.read_text()) == "xlabel"
    assert [s.phone for s in read_alignment(x).segments] == ["sil", "hh", "ax"]
    one = tmp_path / "one.lab"
    one.write_text("0.0 0.5 sil\n")
    assert read_alignment(one, format="audacity").segments[0].end == 5000000
    bad = tmp_path / "bad.lab"
    bad.write_text("0.0 0.5 sil\n0.5 x hh\n")
    with pytest.raises(AlignmentError, match="end time 'x' is not a number of seconds") as info:
        read_alignment(bad, format="seconds")
    assert info.value.line == 2
