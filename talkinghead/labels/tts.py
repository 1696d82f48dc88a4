"""Text-to-speech front end: Festival (Debian ``festival`` + ``festvox-us-slt-hts``).

:func:`festival` runs the ``festival`` program once in batch mode on a small
Scheme script that synthesises the text with the CMU ARCTIC slt HTS voice and
saves, into a temporary directory, the waveform (``utt.save.wave``, RIFF),
the phone segments (``utt.save.segs``, Festival label format, radio phone set
on the HTS 5 ms grid) and the word start/end times.  Text normalisation
(digits, possessives, punctuation) is Festival's job.

Festival is an external program (not a Python import), so the core has no
dependency on it; without it, :func:`festival` raises
:class:`~talkinghead.errors.MissingDependencyError` with the apt command.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import tempfile
import unicodedata
import wave
from pathlib import Path

import numpy as np

from talkinghead.errors import MissingDependencyError, TTSError
from talkinghead.labels.alignment import Alignment, Segment, seconds_to_units
from talkinghead.labels.readers import decode_text, parse_xlabel

log = logging.getLogger(__name__)

DEFAULT_VOICE = "cmu_us_slt_arctic_hts"
INSTALL_HINT = "sudo apt-get install festival festvox-us-slt-hts"


def festival_executable() -> str | None:
    """Path of the ``festival`` program (``$TALKINGHEAD_FESTIVAL`` overrides), or None."""
    env = os.environ.get("TALKINGHEAD_FESTIVAL")
    if env:
        return env if Path(env).exists() else None
    return shutil.which("festival")


def festival_available() -> bool:
    """True when the ``festival`` program is installed (the voice is checked at synthesis)."""
    return festival_executable() is not None


#: Typographic punctuation and spaces -> the ASCII Festival reads (quotes, dashes, ellipsis, spaces).
TYPOGRAPHIC = {
    "\u2018": "'", "\u2019": "'", "\u201a": "'", "\u201b": "'", "\u2032": "'", "\u00b4": "'",
    "\u201c": '"', "\u201d": '"', "\u201e": '"', "\u201f": '"', "\u2033": '"', "\u00ab": '"', "\u00bb": '"',
    "\u2039": "'", "\u203a": "'",
    "\u2010": "-", "\u2011": "-", "\u2012": "-", "\u2013": "-", "\u2014": " - ", "\u2015": " - ", "\u2212": "-",
    "\u2026": "...", "\u00a0": " ", "\u2007": " ", "\u2009": " ", "\u200a": " ", "\u202f": " ",
    "\u200b": "", "\ufeff": "", "\u00ad": "",
}
#: Letters that Unicode decomposition does not reduce to ASCII, spelt as English readers would.
TRANSLITERATION = {"ß": "ss", "æ": "ae", "Æ": "AE", "œ": "oe", "Œ": "OE", "ø": "o", "Ø": "O", "ł": "l",
                   "Ł": "L", "đ": "d", "Đ": "D", "ð": "dh", "Ð": "Dh", "þ": "th", "Þ": "Th", "ı": "i"}


def speakable_text(text: str) -> str:
    """``text`` in the ASCII that Festival (an 8-bit program) and the fallback lexicon read.

    Typographic punctuation (:data:`TYPOGRAPHIC`: curly quotes, dashes, ellipsis, special spaces)
    becomes its ASCII form silently; other characters are transliterated — Unicode NFKD
    decomposition without the combining marks (``é`` -> ``e``), then :data:`TRANSLITERATION`
    (``ß`` -> ``ss``) — and what has no ASCII form (``漢``, emoji) becomes a space.  Both of the
    last two are logged as one warning naming the characters."""
    out, changed, dropped = [], [], []
    for ch in text:
        if ch.isascii():
            out.append(ch)
        elif ch in TYPOGRAPHIC:
            out.append(TYPOGRAPHIC[ch])
        else:
            base = "".join(c for c in unicodedata.normalize("NFKD", ch) if not unicodedata.combining(c))
            base = TRANSLITERATION.get(ch, base)
            if base.isascii() and base:
                out.append(base)
                changed.append(f"{ch}->{base}")
            else:
                out.append(" ")
                dropped.append(ch)
    if changed or dropped:
        parts = []
        if changed:
            parts.append("transliterated " + " ".join(dict.fromkeys(changed)))
        if dropped:
            parts.append("left out " + " ".join(repr(c) for c in dict.fromkeys(dropped)))
        log.warning("text to speak: %s (Festival reads ASCII only)", "; ".join(parts))
    return "".join(out)


def scheme_literal(value: str) -> str:
    """Quote ``value`` as a Scheme string literal, exactly (escape ``\\`` and ``"``): every path
    and every text that goes into a Festival script goes through here, never by interpolation."""
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'


def scheme_string(text: str) -> str:
    """Quote ``text`` as a Scheme string literal (:func:`scheme_literal`; runs of whitespace and
    newlines become one space)."""
    return scheme_literal(" ".join(text.split()))


def festival_script(text: str, outdir: Path, voice: str = DEFAULT_VOICE, stretch: float = 1.0) -> str:
    """The Scheme program that synthesises ``text`` and writes ``out.wav``,
    ``out.segs`` and ``out.words`` (``start end word`` lines) into ``outdir``.
    ``outdir`` (e.g. under a user's ``$TMPDIR``) is quoted like the text (:func:`scheme_literal`);
    ``voice`` must be a Festival voice name (letters, digits, ``_``).

    ``stretch`` > 1 speaks slower: HTS voices take it as the engine's speaking rate
    ``-r 1/stretch`` (they ignore Festival's ``Duration_Stretch``, which is set too,
    for the other voices)."""
    if not voice or not all(c.isascii() and (c.isalnum() or c == "_") for c in voice):
        raise TTSError(f"not a Festival voice name: {voice!r}")
    d = Path(outdir).as_posix()  # '/' separators on Windows; a POSIX name keeps its backslashes
    wav, segs, words = (scheme_literal(f"{d}/{name}") for name in ("out.wav", "out.segs", "out.words"))
    return f"""(voice_{voice})
{_stretch_scheme(stretch)}(set! u (Utterance Text {scheme_string(text)}))
(utt.synth u)
(utt.save.wave u {wav} 'riff)
(utt.save.segs u {segs})
(set! fd (fopen {words} "w"))
(mapcar (lambda (w) (format fd "%.4f %.4f %s\\n"
   (item.feat w "R:SylStructure.daughter1.daughter1.segment_start")
   (item.feat w "R:SylStructure.daughtern.daughtern.segment_end")
   (item.name w)))
 (utt.relation.items u 'Word))
(fclose fd)
"""


def festival_lexicon(words, voice: str = DEFAULT_VOICE, timeout: float = 120.0) -> dict[str, tuple[str, ...]]:
    """``{word: phones}`` from Festival's lexicon of ``voice`` (``lex.lookup``: the CMU lexicon,
    letter-to-sound rules for other words), radio phones as in :func:`festival`; one run for all."""
    import re

    exe = festival_executable()
    if exe is None:
        raise MissingDependencyError("festival", "word pronunciations (talkinghead.labels.tts.festival_lexicon)",
                                     INSTALL_HINT)
    words = [speakable_text(w).strip() for w in words]
    if not voice or not all(c.isascii() and (c.isalnum() or c == "_") for c in voice):
        raise TTSError(f"not a Festival voice name: {voice!r}")
    items = " ".join(scheme_literal(w) for w in words)
    script = f'(voice_{voice})\n(mapcar (lambda (w) (format t "%l\\n" (lex.lookup w nil))) (list {items}))\n'
    with tempfile.TemporaryDirectory(prefix="talkinghead-festival-") as tmp:
        path = Path(tmp) / "lex.scm"
        path.write_text(script, encoding="utf-8")
        try:
            proc = subprocess.run([exe, "-b", str(path)], capture_output=True, timeout=timeout, cwd=tmp,
                                  encoding=FESTIVAL_ENCODING)
        except subprocess.TimeoutExpired:
            raise TTSError(f"festival did not finish within {timeout} s") from None
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("(")]
    if proc.returncode != 0 or len(lines) != len(words):
        raise TTSError(f"festival lexicon lookup failed (exit {proc.returncode}): {(proc.stderr or '')[-300:]}")
    out = {}
    for w, ln in zip(words, lines):
        phones = tuple(p for syl in re.findall(r"\(\(([^()]*)\) \d+\)", ln) for p in syl.split())
        if phones:
            out[w.lower()] = phones
    return out


def _stretch_scheme(stretch: float) -> str:
    """Scheme lines that make the current voice speak ``stretch`` times slower ("" for 1)."""
    if float(stretch) == 1.0:
        return ""
    if not 0.1 <= float(stretch) <= 10.0:
        raise ValueError(f"duration stretch must be in [0.1, 10], got {stretch}")
    return (f"(Parameter.set 'Duration_Stretch {float(stretch):.6f})\n"
            f"(if (boundp 'hts_engine_params) (set! hts_engine_params (append hts_engine_params "
            f"(list (list \"-r\" {1.0 / float(stretch):.6f})))))\n")


def read_wav(path) -> tuple[np.ndarray, int]:
    """Read a 16-bit PCM RIFF file: ``(waveform float32 (N,) in [-1, 1), sample_rate)``;
    multi-channel files are averaged to mono."""
    try:
        with wave.open(str(path), "rb") as w:
            sr, n, width, ch = w.getframerate(), w.getnframes(), w.getsampwidth(), w.getnchannels()
            data = w.readframes(n)
    except (wave.Error, EOFError, OSError) as exc:
        raise TTSError(f"{path}: unreadable wav file ({exc})") from exc
    if width != 2:
        raise TTSError(f"{path}: expected 16-bit PCM, got {8 * width}-bit samples")
    x = np.frombuffer(data, dtype="<i2").astype(np.float32) / 32768.0
    if ch > 1:
        x = x.reshape(-1, ch).mean(axis=1)
    return x, sr


#: Festival is an 8-bit program: the files it writes hold the bytes of its input, one byte a
#: character, so they are read as Latin-1 (which decodes any byte; our input is ASCII anyway).
FESTIVAL_ENCODING = "latin-1"


def _read_words(path) -> tuple:
    words = []
    for no, ln in enumerate(decode_text(Path(path).read_bytes(), path, FESTIVAL_ENCODING).splitlines(), 1):
        toks = ln.split(None, 2)
        if len(toks) < 3:
            continue
        a, b = seconds_to_units(toks[0], path, no), seconds_to_units(toks[1], path, no)
        if b > a:
            words.append(Segment(a, b, toks[2].strip(), None, no))
    return tuple(words)


def festival(text: str, voice: str = DEFAULT_VOICE, timeout: float = 300.0):
    """Synthesise ``text`` with Festival.

    Returns
    -------
    waveform : (N,) float32
    sample_rate : int
    alignment : Alignment
        Phone segments in Festival's radio phone set (``pau`` silences), with
        a word tier; map with :data:`~talkinghead.labels.ARPABET`.

    Raises MissingDependencyError if festival is not installed, TTSError if
    it fails (unknown voice, empty text, crash)."""
    exe = festival_executable()
    if exe is None:
        raise MissingDependencyError("festival", "text-to-speech (talkinghead.labels.tts.festival)", INSTALL_HINT)
    text = speakable_text(text or "")
    if not text.strip() or not any(c.isalnum() for c in text):
        raise TTSError("festival: the text is empty (nothing to speak)")
    with tempfile.TemporaryDirectory(prefix="talkinghead-festival-") as tmp:
        tmp = Path(tmp)
        script = tmp / "synth.scm"
        script.write_text(festival_script(text, tmp, voice), encoding="utf-8")  # paths may be non-ASCII
        log.debug("running %s -b %s", exe, script)
        try:
            proc = subprocess.run([exe, "-b", str(script)], capture_output=True, timeout=timeout, cwd=tmp,
                                  encoding="utf-8", errors="replace")
        except subprocess.TimeoutExpired:
            raise TTSError(f"festival did not finish within {timeout} s") from None
        except OSError as exc:
            raise TTSError(f"cannot run {exe}: {exc}") from exc
        err = (proc.stderr + proc.stdout).strip()
        if proc.returncode != 0 or not (tmp / "out.wav").exists():
            hint = ""
            if f"voice_{voice}" in err:
                hint = f" (voice {voice!r} not installed? for the default voice: {INSTALL_HINT})"
            raise TTSError(f"festival failed (exit {proc.returncode}){hint}: {err[-500:]}")
        waveform, sr = read_wav(tmp / "out.wav")
        segs = parse_xlabel(decode_text((tmp / "out.segs").read_bytes(), tmp / "out.segs", FESTIVAL_ENCODING), None)
        words = _read_words(tmp / "out.words")
    alignment = Alignment(segs.segments, words=words or None, path=None)
    log.info("festival: %d phones, %.3f s of audio at %d Hz", len(alignment), len(waveform) / sr, sr)
    return waveform, sr, alignment
