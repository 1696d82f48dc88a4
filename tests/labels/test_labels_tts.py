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


# ----------------------------------------------------------------------------- paths into Scheme (issue 13.5)

def _scheme_strings(script: str) -> tuple[list[str], str]:
    """The string literals of a Scheme program, decoded (a reader of ``"..."`` with ``\\``
    escapes), and the program with each literal replaced by ``""``."""
    out, code, i = [], [], 0
    while i < len(script):
        if script[i] == '"':
            j, buf = i + 1, []
            while script[j] != '"':
                if script[j] == "\\":
                    j += 1
                buf.append(script[j])
                j += 1
            out.append("".join(buf))
            code.append('""')
            i = j + 1
        else:
            code.append(script[i])
            i += 1
    return out, "".join(code)


HOSTILE_DIRS = ['/tmp/a"b', '/tmp/x")(system "touch /tmp/pwned")("', "/tmp/back\\slash\\", "/tmp/sp ace\nnew line",
                "/tmp/ünïcode"]


@pytest.mark.parametrize("outdir", HOSTILE_DIRS)
def test_every_path_in_the_festival_script_is_one_exact_string_literal(outdir):
    text = 'say "hi" (system "x")'
    strings, code = _scheme_strings(tts.festival_script(text, Path(outdir)))
    plain_strings, plain_code = _scheme_strings(tts.festival_script("hi", Path("/tmp/plain")))
    # the same program around the literals, whatever the directory or the text hold ...
    assert code == plain_code
    # ... and each path is exactly one literal
    assert strings[0] == text and strings[1:4] == [f"{outdir}/{n}" for n in ("out.wav", "out.segs", "out.words")]
    assert strings[4:] == plain_strings[4:]


def test_a_voice_name_cannot_carry_scheme():
    with pytest.raises(TTSError, match="not a Festival voice name"):
        tts.festival_script("hi", Path("/tmp"), voice='x) (system "touch /tmp/pwned") (voice_y')


@needs_festival
def test_festival_under_a_crafted_tmpdir_runs_no_command(tmp_path, monkeypatch):
    import tempfile

    crafted = tmp_path / 'evil")(system "cd ..; touch pwned")("'  # festival runs inside crafted/<its tmp dir>
    crafted.mkdir()
    marker = crafted / "pwned"
    monkeypatch.setenv("TMPDIR", str(crafted))
    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    wav, sr, al = tts.festival("Hello there.")
    assert len(wav) > 0 and not marker.exists()
    from talkinghead.corpus.build import festival_batch

    (w2, _, al2), = festival_batch(["Hello there."])
    assert len(w2) > 0 and al2.phones == al.phones and not marker.exists()


# ----------------------------------------------------------------------------- non-ASCII text (issue 13.7)

@pytest.mark.parametrize("text, want", [
    ("“Quoted” and ‘single’ — dash – en … done", '"Quoted" and \'single\'  -  dash - en ... done'),
    ("it’s a\u00a0non-breaking space", "it's a non-breaking space"),
    ("«guillemets»", '"guillemets"'),
])
def test_typographic_punctuation_becomes_ascii_silently(text, want, caplog):
    assert tts.speakable_text(text) == want
    assert "transliterated" not in caplog.text and "left out" not in caplog.text


def test_letters_are_transliterated_and_the_rest_left_out_with_a_warning_naming_them(caplog):
    import logging

    with caplog.at_level(logging.WARNING, logger="talkinghead.labels.tts"):
        out = tts.speakable_text("Café naïve Ångström Straße Øre Œuvre 漢字 ok 🙂")
    assert out.isascii()
    assert out.split()[:6] == ["Cafe", "naive", "Angstrom", "Strasse", "Ore", "OEuvre"] and out.split()[-1] == "ok"
    for c in ("é->e", "ï->i", "Å->A", "ö->o", "ß->ss", "Ø->O", "Œ->OE", "'漢'", "'字'", "'🙂'"):
        assert c in caplog.text


@needs_festival
@pytest.mark.parametrize("text", ["“Hello,” she said — twice…", "Café au lait, naïve façade.", "Hello 漢字 world."])
def test_festival_speaks_non_ascii_text(text):
    wav, sr, al = tts.festival(text)
    assert len(wav) > sr // 4 and all(w.phone.isascii() for w in al.words) and len(al.words) >= 2


@needs_festival
def test_festival_refuses_text_with_nothing_to_speak():
    with pytest.raises(TTSError, match="nothing to speak"):
        tts.festival("漢字 🙂 —")
