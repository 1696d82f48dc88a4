"""The Festival-free timing fallback: shipped ARCTIC alignments, lexicon, mean durations."""

from pathlib import Path

import numpy as np
import pytest

from talkinghead.errors import TTSError
from talkinghead.labels import ARPABET, encode, frame_count, read_alignment
from talkinghead.labels import durations as D

DATA = Path(__file__).resolve().parents[1] / "data" / "labels"


def test_table_has_all_593_part_a_prompts():
    prompts = D.arctic_prompts()
    assert len(prompts) == 593
    assert sorted(prompts) == [f"arctic_a{k:04d}" for k in range(1, 594)]
    assert prompts["arctic_a0001"].text == "Author of the danger trail, Philip Steels, etc."


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 9])
def test_shipped_alignment_equals_the_independent_festival_segs(n):
    """The package table and the separately generated .segs fixtures agree segment for segment."""
    segs = read_alignment(DATA / f"arctic_a000{n}_festival_slt_hts.segs")
    assert D.arctic_alignment(f"arctic_a000{n}").segments == segs.segments


def test_word_tier_of_a0001():
    al = D.arctic_alignment("arctic_a0001")
    assert [w.phone for w in al.words] == ["Author", "of", "the", "danger", "trail", "Philip", "Steels", "etc"]
    assert D.lexicon()["danger"] == ("d", "ey", "n", "jh", "er")
    with pytest.raises(TTSError, match="not an ARCTIC part-A prompt"):
        D.arctic_alignment("arctic_b0001")


def test_mean_durations_cover_the_phone_set():
    means = D.mean_durations()
    counts = D.duration_counts()
    phones = [p for p in ARPABET.phones if p != "sil"]
    assert set(means) == set(phones) | {"sil:initial", "sil:inner", "sil:final"}
    assert all(0.02 < means[k] < 0.3 for k in means)
    assert all(counts[k] >= 10 for k in counts)
    # means are means: recompute one directly from the table
    ts = [s.duration / 1e7 for p in D.arctic_prompts().values()
          for s in ARPABET.map_alignment(p.alignment).segments if s.phone == "ey"]
    assert means["ey"] == pytest.approx(np.mean(ts))
    assert counts["ey"] == len(ts)


def test_text_alignment_reproduces_festival_phones_for_most_prompts():
    prompts = D.arctic_prompts()
    same, ratio = 0, []
    for p in prompts.values():
        al = D.text_alignment(p.text)
        strip = lambda a: [x for x in a.phones if x != "pau"]  # noqa: E731
        same += strip(al) == strip(p.alignment)
        ratio.append(al.duration_seconds / p.alignment.duration_seconds)
        assert [w.phone for w in al.words] != []
    assert same / len(prompts) > 0.9  # the rest differ by post-lexical rules / alternative pronunciations
    assert 0.9 < np.mean(ratio) < 1.1  # mean durations give about the right speaking time


def test_text_alignment_encodes_and_spells_numbers():
    al = D.text_alignment("It's 1908, the man's dog.")
    assert [w.phone for w in al.words][:6] == ["It's", "one", "thousand", "nine", "hundred", "eight"]
    assert al.phones[0] == al.phones[-1] == "pau"
    assert all(s.start % D.GRID == 0 for s in al.segments)
    n = frame_count(al, 25)
    assert encode(al, n).shape == (n, 3 * ARPABET.K + 3)
    assert D.spell_number(0) == ["zero"] and D.spell_number(215) == ["two", "hundred", "fifteen"]
    with pytest.raises(TTSError, match="out of range"):
        D.spell_number(10**6)


def test_unknown_words_are_named():
    with pytest.raises(TTSError, match=r"\['blorptastic', 'zzyzx'\]"):
        D.text_alignment("the zzyzx was blorptastic")
    with pytest.raises(TTSError, match="no words"):
        D.text_alignment(" , . ")


def test_shipped_mlfs_round_trip_through_the_mlf_writer():
    """The package files are exactly what format_mlf writes for the alignments read from them."""
    import gzip

    from talkinghead.labels.writers import format_mlf

    als = {uid: p.alignment for uid, p in D.arctic_prompts().items()}
    for path, tier in ((D.PHONES_FILE, "phones"), (D.WORDS_FILE, "words")):
        assert format_mlf(als, tier) == gzip.decompress(path.read_bytes()).decode("utf-8")
    # every word span starts and ends on a phone boundary of its utterance
    for al in als.values():
        starts, ends = {s.start for s in al.segments}, {s.end for s in al.segments}
        assert all(w.start in starts and w.end in ends for w in al.words)


def test_parse_prompts_names_the_bad_line():
    from talkinghead.errors import FileFormatError

    assert D.parse_prompts('( a1 "Hi there." )\n\n( a2 "Yes." )\n') == [("a1", "Hi there."), ("a2", "Yes.")]
    with pytest.raises(FileFormatError, match=r"p\.data:2: not a prompt line"):
        D.parse_prompts('( a1 "Hi." )\na2 Yes.\n', "p.data")


def test_fallback_hints_name_the_cli_option():
    """Issue 13.11: the hint for a CLI user is --tts festival, not a Python function."""
    import pytest

    from talkinghead.errors import TTSError
    from talkinghead.labels.durations import spell_number, text_alignment

    with pytest.raises(TTSError, match="--tts festival") as e:
        text_alignment("Zorkmids galore.")
    assert "'Zorkmids'" in str(e.value) and "apt-get install festival" in str(e.value)
    with pytest.raises(TTSError, match="--tts festival"):
        spell_number(10**7)
