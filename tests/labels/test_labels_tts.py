"""Festival front end (skips when the Debian festival program is absent; CI installs it)."""

from pathlib import Path

import numpy as np
import pytest

from talkinghead.errors import MissingDependencyError, TTSError
from talkinghead.labels import ARPABET, encode, frame_count, read_alignment
from talkinghead.labels import tts

DATA = Path(__file__).resolve().parents[1] / "data" / "labels"
needs_festival = pytest.mark.skipif(not tts.festival_available(), reason="festival is not installed "
                                    "(apt-get install festival festvox-us-slt-hts)")

A0001 = "Author of the danger trail, Philip Steels, etc."


@needs_festival
def test_festival_arctic_a0001_matches_the_stored_segs():
    wav, sr, al = tts.festival(A0001)
    assert wav.dtype == np.float32 and wav.ndim == 1 and sr > 0
    assert 0.01 < np.abs(wav).max() <= 1.0
    # audio and alignment have the same length (to within 10 ms)
    assert abs(len(wav) / sr - al.duration_seconds) < 0.01
    stored = read_alignment(DATA / "arctic_a0001_festival_slt_hts.segs")
    assert ARPABET.map_alignment(al).phones == ARPABET.map_alignment(stored).phones
    assert abs(al.end - stored.end) <= 0.1 * 1e7
    assert all(s.start % 50000 == 0 for s in al.segments)  # HTS 5 ms grid
    # word tier: 8 words, each word's span on segment boundaries
    assert [w.phone for w in al.words] == ["Author", "of", "the", "danger", "trail", "Philip", "Steels", "etc"]
    bounds = {s.start for s in al.segments} | {al.end}
    assert all(w.start in bounds and w.end in bounds for w in al.words)
    L = encode(al, frame_count(al, 25))
    assert L.shape == (frame_count(al, 25), 3 * ARPABET.K + 3)


@needs_festival
def test_festival_normalises_digits_and_quotes():
    wav, sr, al = tts.festival('He said "1908" isn\'t\nlate.')
    words = [w.phone.lower() for w in al.words]
    assert "nineteen" in words and "said" in words


@needs_festival
def test_festival_bad_voice_is_a_tts_error():
    with pytest.raises(TTSError, match="voice"):
        tts.festival("hello", voice="no_such_voice")
    with pytest.raises(TTSError, match="empty"):
        tts.festival("   ")


def test_missing_festival_says_how_to_install(monkeypatch, tmp_path):
    monkeypatch.setenv("TALKINGHEAD_FESTIVAL", str(tmp_path / "not-there"))
    assert not tts.festival_available()
    with pytest.raises(MissingDependencyError, match="apt-get install festival festvox-us-slt-hts"):
        tts.festival("hello")


def test_scheme_quoting():
    assert tts.scheme_string('a "b" \\ c\nd') == '"a \\"b\\" \\\\ c d"'
