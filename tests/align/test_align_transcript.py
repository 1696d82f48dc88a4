"""Transcript text -> words, and the GRID grammar that spells a clip's sentence from its name."""

import pytest

from talkinghead.align import grid_transcript, transcript_words
from talkinghead.errors import AlignmentError


def test_grid_names_spell_their_sentences():
    assert grid_transcript("bbaf2n") == "bin blue at f two now"
    assert grid_transcript("id2_vcd_swwp2s.mpg") == "set white with p two soon"
    assert grid_transcript("lbax4n.mpg") == "lay blue at x four now"
    assert grid_transcript("pwij3p") == "place white in j three please"
    assert grid_transcript("lwbsza") == "lay white by s zero again"
    with pytest.raises(ValueError, match="'w' is off the grammar"):
        grid_transcript("bbawzn")  # the letter slot has no w
    with pytest.raises(ValueError, match="six characters"):
        grid_transcript("bbaf2")


def test_transcript_words_normalise_case_punctuation_digits_and_typography():
    assert transcript_words("Set white, with P 2 soon!") == ["set", "white", "with", "p", "two", "soon"]
    assert transcript_words("It\u2019s 42\u2014caf\u00e9") == ["it's", "four", "two", "cafe"]


@pytest.mark.parametrize("text", ["", "   ", "?!. ,"])
def test_an_empty_transcript_is_a_one_line_error(text):
    with pytest.raises(AlignmentError, match=r"^clip\.txt: the transcript is empty") as e:
        transcript_words(text, "clip.txt")
    assert "\n" not in str(e.value)
