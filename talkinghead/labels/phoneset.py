"""Phone sets: the K symbols of the paper's one-hot phone vectors (Section 3.1).

The default, :data:`ARPABET`, is the 39 phones of CMUdict's ARPAbet plus one
canonical silence ``sil`` (K = 40).  It normalises the symbols that real
aligners write:

* case and CMUdict stress digits: ``AH0`` -> ``ah``;
* the Festival "radio" set: ``ax`` -> ``ah``, ``axr`` -> ``er``, ``ix`` -> ``ih``,
  ``ux`` -> ``uw``, ``el``/``em``/``en``/``nx`` -> ``l``/``m``/``n``/``n``,
  ``hv`` -> ``hh``, ``dx`` (flap) -> ``d``;
* silences: ``sil``, ``pau``, ``h#``, ``brth``, MFA's ``sp``, ``spn`` and
  ``""``, SAMPA ``_`` -> ``sil``;
* X-SAMPA / MBROLA (us1) SAMPA symbols (``T`` -> ``th``, ``@`` -> ``ah``,
  ``r=`` -> ``er``, ``EI`` -> ``ey`` ...; diacritics such as ``_h`` dropped) and IPA as written by MFA's
  ``english_mfa`` models (``ɹ`` -> ``r``, ``ɫ`` -> ``l``, ``aj`` -> ``ay``,
  diacritics ``ː ʲ ʰ ̩`` removed).

Because X-SAMPA and upper-case ARPAbet share symbols with different
meanings (``T`` is ``th`` in X-SAMPA, ``t`` in ARPAbet), the *alphabet* of a
whole alignment is decided once (:meth:`PhoneSet.detect_alphabet`): ARPAbet
if every symbol is ARPAbet and the symbols are not of mixed case, else
SAMPA, else IPA; pass ``alphabet=`` to override.  Unknown symbols raise
:class:`~talkinghead.errors.PhoneSetError` naming the symbol, file and line,
unless the caller passes an explicit ``mapping``.

Custom phone sets load from a small text file (:meth:`PhoneSet.from_file`)::

    # one phone per line; further tokens on the line are aliases of it
    %name my-set
    %silence sil
    sil pau sp
    a
    e  E
"""

from __future__ import annotations

import dataclasses
import re
import unicodedata
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from talkinghead.errors import PhoneSetError

#: The 39 ARPAbet phones of CMUdict (lower case, no stress).
ARPABET_PHONES = (
    "aa", "ae", "ah", "ao", "aw", "ay", "b", "ch", "d", "dh", "eh", "er", "ey", "f", "g", "hh", "ih", "iy",
    "jh", "k", "l", "m", "n", "ng", "ow", "oy", "p", "r", "s", "sh", "t", "th", "uh", "uw", "v", "w", "y",
    "z", "zh",
)

#: Symbols meaning silence / pause in any alphabet (compared case-insensitively).
SILENCE_SYMBOLS = ("sil", "pau", "h#", "sp", "spn", "", "_", "#", "<sil>", "brth", "silence", "sile", "ssil")

#: Festival "radio" phones (and TIMIT leftovers) that are not in CMUdict's 39.
RADIO_ALIASES = {
    "ax": "ah", "axr": "er", "ix": "ih", "ux": "uw", "el": "l", "em": "m", "en": "n", "nx": "n",
    "hv": "hh", "dx": "d", "axh": "ah", "eng": "ng",
}

#: X-SAMPA and MBROLA-us1 SAMPA symbols -> ARPAbet (case-sensitive).
SAMPA_TO_ARPABET = {
    # vowels
    "i": "iy", "i:": "iy", "I": "ih", "E": "eh", "{": "ae", "a": "ae", "A": "aa", "A:": "aa", "Q": "aa",
    "V": "ah", "@": "ah", "6": "ah", "O": "ao", "O:": "ao", "U": "uh", "u": "uw", "u:": "uw",
    "r=": "er", "3": "er", "3:": "er", "3`": "er", "@`": "er", "r=`": "er",
    "EI": "ey", "eI": "ey", "e": "ey", "AI": "ay", "aI": "ay", "OI": "oy", "oI": "oy",
    "@U": "ow", "oU": "ow", "o": "ow", "aU": "aw", "AU": "aw",
    # consonants
    "p": "p", "b": "b", "t": "t", "d": "d", "k": "k", "g": "g", "f": "f", "v": "v", "T": "th", "D": "dh",
    "s": "s", "z": "z", "S": "sh", "Z": "zh", "h": "hh", "tS": "ch", "dZ": "jh", "m": "m", "n": "n",
    "N": "ng", "l": "l", "5": "l", "r": "r", "r\\": "r", "R": "r", "w": "w", "j": "y", "4": "d", "?": "t",
    "l=": "l", "n=": "n", "m=": "m", "W": "w",
}

#: IPA (MFA english_mfa and similar, after removing diacritics) -> ARPAbet.
IPA_TO_ARPABET = {
    "i": "iy", "ɪ": "ih", "e": "ey", "ej": "ey", "eɪ": "ey", "ɛ": "eh", "æ": "ae", "a": "aa", "ɑ": "aa",
    "ɒ": "aa", "ɔ": "ao", "ʌ": "ah", "ə": "ah", "ɐ": "ah", "ʊ": "uh", "u": "uw", "ʉ": "uw", "ɚ": "er",
    "ɝ": "er", "ɜ": "er", "aj": "ay", "aɪ": "ay", "aw": "aw", "aʊ": "aw", "ɔj": "oy", "ɔɪ": "oy",
    "o": "ow", "ow": "ow", "oʊ": "ow", "əw": "ow", "əʊ": "ow",
    "p": "p", "b": "b", "t": "t", "d": "d", "k": "k", "g": "g", "ɡ": "g", "c": "k", "ɟ": "g", "f": "f",
    "v": "v", "θ": "th", "ð": "dh", "s": "s", "z": "z", "ʃ": "sh", "ʒ": "zh", "h": "hh", "ç": "hh",
    "tʃ": "ch", "dʒ": "jh", "m": "m", "n": "n", "ɲ": "n", "ŋ": "ng", "l": "l", "ɫ": "l", "ʎ": "l",
    "ɹ": "r", "r": "r", "w": "w", "j": "y", "ɾ": "d", "ʔ": "t",
}

#: Marks removed from IPA symbols before lookup: length, palatalisation, aspiration,
#: labialisation, stress, syllabicity (combining U+0329 / U+030D), non-syllabic.
_IPA_STRIP = "ːˑʲʰʷˈˌ\u0329\u030d\u032f\u0361"

ALPHABETS = ("auto", "arpabet", "sampa", "ipa")

_STRESS_RE = re.compile(r"^(.*?[A-Za-z])[0-2]$")


@dataclasses.dataclass(frozen=True, eq=False)
class PhoneSet:
    """An ordered set of K canonical phones, one of them the silence.

    Parameters
    ----------
    phones : sequence of str
        The canonical symbols; their order defines the one-hot positions.
    silence : str
        The canonical silence (must be in ``phones``).
    aliases : mapping str -> str
        Native-alphabet alternative spellings (e.g. ``ax -> ah``).
    name : str
    case_sensitive : bool
        If False, native symbols are lower-cased before lookup.
    strip_stress : bool
        Remove a trailing CMUdict stress digit (``AH0`` -> ``ah``).
    alphabets : mapping name -> {symbol: canonical}
        Foreign alphabets this set understands (``sampa``, ``ipa``).
    silence_symbols : tuple of str
        Symbols read as the silence in every alphabet (case-insensitive).
    """

    phones: tuple
    silence: str = "sil"
    aliases: Mapping[str, str] = dataclasses.field(default_factory=dict)
    name: str = "custom"
    case_sensitive: bool = True
    strip_stress: bool = False
    alphabets: Mapping[str, Mapping[str, str]] = dataclasses.field(default_factory=dict)
    silence_symbols: tuple = ()

    def __post_init__(self):
        phones = tuple(self.phones)
        object.__setattr__(self, "phones", phones)
        if len(set(phones)) != len(phones):
            dup = sorted({p for p in phones if phones.count(p) > 1})
            raise PhoneSetError(f"phone set {self.name!r} lists {dup} more than once")
        if self.silence not in phones:
            raise PhoneSetError(f"silence {self.silence!r} is not one of the phones of {self.name!r}")
        for a, target in self.aliases.items():
            if target not in phones:
                raise PhoneSetError(f"alias {a!r} -> {target!r}: {target!r} is not in phone set {self.name!r}")
        object.__setattr__(self, "_index", {p: i for i, p in enumerate(phones)})

    # ---------------------------------------------------------------- basics
    @property
    def K(self) -> int:
        """Number of phones (one-hot width)."""
        return len(self.phones)

    def __len__(self) -> int:
        return len(self.phones)

    def __contains__(self, phone) -> bool:
        return phone in self._index

    def __repr__(self) -> str:
        return f"PhoneSet({self.name!r}, K={self.K}, silence={self.silence!r})"

    def index(self, phone: str) -> int:
        """Position of the canonical ``phone`` (raises PhoneSetError if absent)."""
        try:
            return self._index[phone]
        except KeyError:
            raise PhoneSetError(f"{phone!r} is not a canonical phone of {self.name!r}") from None

    @property
    def silence_index(self) -> int:
        return self._index[self.silence]

    # ---------------------------------------------------------------- normalisation
    def _native(self, symbol: str):
        s = symbol.strip()
        if not self.case_sensitive:
            s = s.lower()
        if self.strip_stress:
            m = _STRESS_RE.match(s)
            if m:
                s = m.group(1)
        if s in self._index:
            return s
        return self.aliases.get(s)

    def _foreign(self, symbol: str, alphabet: str):
        table = self.alphabets.get(alphabet)
        if table is None:
            return None
        s = symbol.strip()
        if alphabet == "sampa" and s not in table and "_" in s[1:]:
            s = s[: s.index("_", 1)]  # X-SAMPA diacritics: p_h (aspirated), n_0 (voiceless) ...
        if alphabet == "ipa":
            s = "".join(ch for ch in unicodedata.normalize("NFD", s) if ch not in _IPA_STRIP)
            s = unicodedata.normalize("NFC", s)
        return table.get(s)

    def lookup(self, symbol: str, alphabet: str = "arpabet", mapping: Mapping[str, str] | None = None):
        """The canonical phone for ``symbol`` in ``alphabet``, or None if unknown.

        Order: the caller's ``mapping`` (exact symbol), silence symbols,
        then the native set (``"arpabet"`` for :data:`ARPABET`) or the
        foreign table of ``alphabet``."""
        if mapping and symbol in mapping:
            target = mapping[symbol]
            out = target if target in self._index else self._native(target)
            if out is None:
                raise PhoneSetError(f"mapping {symbol!r} -> {target!r}: {target!r} is not a phone of {self.name!r}")
            return out
        if symbol.strip().lower() in self.silence_symbols:
            return self.silence
        if alphabet in ("arpabet", "native", None):
            return self._native(symbol)
        if alphabet in self.alphabets:
            return self._foreign(symbol, alphabet)
        raise PhoneSetError(f"phone set {self.name!r} does not know alphabet {alphabet!r}; "
                            f"it knows native{''.join(', ' + a for a in self.alphabets)}")

    def normalise(self, symbol: str, alphabet: str = "arpabet", mapping=None, where: str = "") -> str:
        """Canonical phone for ``symbol``; :class:`PhoneSetError` naming the
        symbol and ``where`` (e.g. ``"file.lab:12"``) when it is unknown."""
        out = self.lookup(symbol, alphabet, mapping)
        if out is None:
            loc = f" at {where}" if where else ""
            raise PhoneSetError(
                f"unknown phone {symbol!r}{loc} (phone set {self.name!r}, alphabet {alphabet!r}); "
                "map it to a phone of the set, or give a phone set that has it; an alignment of words, not "
                "phones, needs --word-alignments"
            )
        return out

    def detect_alphabet(self, symbols: Sequence[str]) -> str:
        """Decide the alphabet of a whole symbol sequence (see the module text).

        Returns the first of native / sampa / ipa under which every symbol is
        known; if none, the one with the fewest unknown symbols."""
        syms = [s for s in symbols if s.strip().lower() not in self.silence_symbols]
        letters = "".join(ch for s in syms for ch in s if ch.isalpha())
        mixed_case = any(ch.isupper() for ch in letters) and any(ch.islower() for ch in letters)
        candidates = ["arpabet"] + [a for a in ("sampa", "ipa") if a in self.alphabets]
        best, best_unknown = None, None
        for a in candidates:
            unknown = sum(self.lookup(s, a) is None for s in syms)
            if a == "arpabet" and mixed_case and self.strip_stress and "sampa" in self.alphabets:
                unknown += 1  # mixed case is X-SAMPA's signature, not ARPAbet's
            if unknown == 0:
                return a
            if best_unknown is None or unknown < best_unknown:
                best, best_unknown = a, unknown
        return best

    def map_alignment(self, alignment, alphabet: str = "auto", mapping: Mapping[str, str] | None = None):
        """Return ``alignment`` with every symbol replaced by its canonical phone.

        ``alphabet="auto"`` uses the reader's hint (``alignment.alphabet``)
        or :meth:`detect_alphabet`.  Raises PhoneSetError naming the first
        unknown symbol with its file and line."""
        if alphabet not in ALPHABETS and alphabet not in self.alphabets and alphabet != "native":
            raise PhoneSetError(f"unknown alphabet {alphabet!r}; choose one of {ALPHABETS}")
        symbols = [s.phone for s in alignment.segments]
        if alphabet == "auto":
            alphabet = alignment.alphabet or self.detect_alphabet(
                [s for s in symbols if not (mapping and s in mapping)])
        out = []
        for seg in alignment.segments:
            where = f"{alignment.path or '<alignment>'}" + (f":{seg.line}" if seg.line else "")
            out.append(self.normalise(seg.phone, alphabet, mapping, where))
        return alignment.with_phones(out)

    def indices(self, alignment, alphabet: str = "auto", mapping=None) -> np.ndarray:
        """``(n_segments,)`` int array: one-hot positions of the segments' phones."""
        mapped = self.map_alignment(alignment, alphabet, mapping)
        return np.array([self._index[s.phone] for s in mapped.segments], dtype=np.int64)

    # ---------------------------------------------------------------- files
    @classmethod
    def from_file(cls, path) -> "PhoneSet":
        """Load a custom phone set (format in the module docstring).

        Lines: ``%name NAME``, ``%silence PHONE`` (default ``sil``), ``#``
        comments, and ``PHONE [ALIAS ...]``.  Symbols are case-sensitive."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise PhoneSetError(f"{path}: no such phone-set file") from None
        except UnicodeDecodeError as exc:
            raise PhoneSetError(f"{path}: phone-set files must be UTF-8 ({exc.reason} at byte {exc.start})") from None
        phones, aliases = [], {}
        name, silence = path.stem, None
        for no, raw in enumerate(text.splitlines(), 1):
            ln = raw.split("#", 1)[0].strip() if not raw.strip().startswith("%") else raw.strip()
            if not ln:
                continue
            toks = ln.split()
            if toks[0] == "%name":
                if len(toks) != 2:
                    raise PhoneSetError(f"{path}:{no}: '%name' takes one value")
                name = toks[1]
                continue
            if toks[0] == "%silence":
                if len(toks) != 2:
                    raise PhoneSetError(f"{path}:{no}: '%silence' takes one value")
                silence = toks[1]
                continue
            if toks[0].startswith("%"):
                raise PhoneSetError(f"{path}:{no}: unknown directive {toks[0]!r} (known: %name, %silence)")
            if toks[0] in phones or toks[0] in aliases:
                raise PhoneSetError(f"{path}:{no}: phone {toks[0]!r} is listed twice")
            phones.append(toks[0])
            for a in toks[1:]:
                if a in aliases or a in phones:
                    raise PhoneSetError(f"{path}:{no}: alias {a!r} is already used")
                aliases[a] = toks[0]
        if not phones:
            raise PhoneSetError(f"{path}: the phone set lists no phones")
        silence = silence or ("sil" if "sil" in phones else None)
        if silence is None:
            raise PhoneSetError(f"{path}: no silence phone: add a line '%silence NAME' (or a phone 'sil')")
        if silence not in phones:
            raise PhoneSetError(f"{path}: %silence {silence!r} is not one of the listed phones")
        return cls(tuple(phones), silence=silence, aliases=aliases, name=name, case_sensitive=True)

    def to_text(self) -> str:
        """The phone-set file text that :meth:`from_file` reads back."""
        inv: dict[str, list[str]] = {p: [] for p in self.phones}
        for a, p in self.aliases.items():
            inv[p].append(a)
        lines = [f"%name {self.name}", f"%silence {self.silence}"]
        lines += [" ".join([p] + inv[p]) for p in self.phones]
        return "\n".join(lines) + "\n"


#: ARPAbet 39 + ``sil`` (K = 40), normalising radio, CMUdict, MFA, SAMPA and IPA symbols.
ARPABET = PhoneSet(
    phones=("sil",) + ARPABET_PHONES,
    silence="sil",
    aliases=dict(RADIO_ALIASES),
    name="arpabet",
    case_sensitive=False,
    strip_stress=True,
    alphabets={"sampa": SAMPA_TO_ARPABET, "ipa": IPA_TO_ARPABET},
    silence_symbols=SILENCE_SYMBOLS,
)


def get_phone_set(spec) -> PhoneSet:
    """A :class:`PhoneSet` from a PhoneSet, the name ``"arpabet"``, or a phone-set file path."""
    if isinstance(spec, PhoneSet):
        return spec
    if spec is None or str(spec).lower() == "arpabet":
        return ARPABET
    return PhoneSet.from_file(spec)
