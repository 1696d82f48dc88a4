"""The phonetic question set of the decision trees (:mod:`talkinghead.hmm.tree`) for the ARPAbet
phone set of :mod:`talkinghead.labels.phoneset`.

The classes are textbook articulatory phonetics of General American English: Ladefoged &
Johnson, *A Course in Phonetics* (7th ed., 2015), chs. 2–4 (consonant place, manner and voicing;
vowel height, backness and rounding; the lip rounding of the postalveolars and of /r/ and /w/)
and the IPA chart; diphthongs are classed by their first element.  They are written from those
sources alone, independently of the synthetic speaker's articulation tables, so that the
baseline is not handed the generator.  As in HTS's ``questions_*.hed``, every class is asked of
the left (``L-``), current (``C-``) and right (``R-``) phone, together with one question per single
phone (``L-aa`` ...).  A phone set other than ARPAbet gets the single-phone questions only (and
the classes for the ARPAbet symbols it shares).
"""

from __future__ import annotations

from talkinghead.hmm.tree import POSITIONS, Question

__all__ = ["PHONE_CLASSES", "questions_for"]

_VOWELS = "aa ae ah ao aw ay eh er ey ih iy ow oy uh uw"
_STOPS = "p b t d k g"
_AFFRICATES = "ch jh"
_FRICATIVES = "f v th dh s z sh zh hh"
_NASALS = "m n ng"
_LIQUIDS = "l r"
_GLIDES = "w y"

#: Class name -> phones (ARPAbet, lower case).
PHONE_CLASSES: dict[str, str] = {
    # major classes
    "Silence": "sil",
    "Vowel": _VOWELS,
    "Consonant": " ".join([_STOPS, _AFFRICATES, _FRICATIVES, _NASALS, _LIQUIDS, _GLIDES]),
    "Obstruent": " ".join([_STOPS, _AFFRICATES, _FRICATIVES]),
    "Sonorant": " ".join([_VOWELS, _NASALS, _LIQUIDS, _GLIDES]),
    # manner
    "Stop": _STOPS,
    "Affricate": _AFFRICATES,
    "Fricative": _FRICATIVES,
    "Sibilant": "s z sh zh ch jh",
    "Nasal": _NASALS,
    "Liquid": _LIQUIDS,
    "Glide": _GLIDES,
    "Approximant": "l r w y",
    # voicing (of consonants; vowels are voiced)
    "Voiced_Consonant": "b d g jh v dh z zh m n ng l r w y",
    "Unvoiced_Consonant": "p t k ch f th s sh hh",
    # place
    "Labial": "p b m f v w",
    "Bilabial": "p b m",
    "Labiodental": "f v",
    "Dental": "th dh",
    "Alveolar": "t d s z n l",
    "Postalveolar": "sh zh ch jh r",
    "Coronal": "t d s z n l th dh sh zh ch jh r",
    "Palatal": "y",
    "Velar": "k g ng w",
    "Glottal": "hh",
    # lip rounding and protrusion (vowels and the rounded consonants of English)
    "Rounded": "ao ow oy uh uw w sh zh ch jh r",
    "Rounded_Vowel": "ao ow oy uh uw",
    "Unrounded_Vowel": "aa ae ah aw ay eh er ey ih iy",
    # vowel height (first element of diphthongs)
    "High_Vowel": "iy ih uw uh",
    "Mid_Vowel": "ey eh ah er ow oy ao",
    "Low_Vowel": "ae aa aw ay",
    # vowel backness
    "Front_Vowel": "iy ih ey eh ae",
    "Central_Vowel": "ah er",
    "Back_Vowel": "aa ao ow oy uh uw aw ay",
    # tense / lax, diphthongs, r-colouring
    "Tense_Vowel": "iy ey aa ao ow uw",
    "Lax_Vowel": "ih eh ae ah uh",
    "Diphthong": "aw ay ey ow oy",
    "Rhotic": "er r",
}


def questions_for(phones) -> list[Question]:
    """The questions for a phone set (``phones``: the K names in order): every class of
    :data:`PHONE_CLASSES` with at least one phone in the set, then every single phone, each asked
    of the left, current and right phone (names ``L-Vowel``, ``C-aa``, ...)."""
    index = {p: i for i, p in enumerate(phones)}
    classes = [(name, frozenset(index[p] for p in members.split() if p in index))
               for name, members in PHONE_CLASSES.items()]
    classes = [(n, s) for n, s in classes if s]
    classes += [(p, frozenset([i])) for p, i in index.items()]
    return [Question(f"{POSITIONS[pos]}-{name}", pos, members) for pos in range(3) for name, members in classes]
