"""Articulation model: Cohen-Massaro coarticulation and the geometric mouth model."""

import numpy as np
import pytest

from talkinghead.corpus import articulation as art
from talkinghead.corpus.synthetic import SpeakerFace
from talkinghead.errors import PhoneSetError

FPS = 25.0
J, A, S, R, C, U, T = range(art.P)


def segs(phones, dur=0.12, lead=0.2):
    """Phones of equal length between silences; returns starts, ends, phones, n_frames."""
    ph = ["pau"] + list(phones) + ["pau"]
    durs = [lead] + [dur] * len(phones) + [lead]
    ends = np.cumsum(durs)
    starts = ends - durs
    return starts, ends, ph, int(np.ceil(ends[-1] * FPS))


def frame_of(starts, ends, i):
    return int(0.5 * (starts[i] + ends[i]) * FPS)


def test_coarticulate_is_a_convex_blend():
    rng = np.random.default_rng(0)
    S_, P_ = 6, 3
    targets = rng.uniform(-1, 1, (S_, P_))
    alpha = rng.uniform(0.1, 2, (S_, P_))
    tb, ta = rng.uniform(5, 40, (S_, P_)), rng.uniform(5, 40, (S_, P_))
    centres = np.sort(rng.uniform(0, 1, S_))
    F = art.coarticulate(np.linspace(0, 1, 40), centres, targets, alpha, tb, ta)
    assert F.shape == (40, P_)
    assert np.all(F <= targets.max(0) + 1e-12) and np.all(F >= targets.min(0) - 1e-12)
    # a single segment returns its own target everywhere
    F1 = art.coarticulate(np.linspace(0, 1, 5), centres[:1], targets[:1], alpha[:1], tb[:1], ta[:1])
    assert np.allclose(F1, targets[:1])


def test_context_matters_in_both_directions():
    # same middle phone "t"; change only the right or only the left neighbour
    base = segs(["ih", "t", "ih"])
    right = segs(["ih", "t", "uw"])
    left = segs(["uw", "t", "ih"])
    f = frame_of(base[0], base[1], 2)
    p0 = art.articulate(*base[:3], base[3], FPS)
    pr = art.articulate(*right[:3], right[3], FPS)
    pl = art.articulate(*left[:3], left[3], FPS)
    # anticipatory rounding: the /t/ before /uw/ is narrower (less spread) than before /ih/
    assert pr[f, S] < p0[f, S] - 0.05
    # carry-over: the /t/ after /uw/ is also affected
    assert pl[f, S] < p0[f, S] - 0.02
    # a frame-wise lookup (phone -> parameters) cannot explain this: same phone, different values
    assert abs(pr[f, S] - pl[f, S]) > 1e-3


def test_bilabials_close_and_vowels_open():
    s, e, ph, n = segs(["aa", "m", "aa"])
    p = art.articulate(s, e, ph, n, FPS)
    assert p[frame_of(s, e, 2), C] > 0.95  # /m/ seals the lips
    assert p[frame_of(s, e, 1), C] < 0.05
    assert p[frame_of(s, e, 1), J] > 0.6
    s2, e2, ph2, n2 = segs(["iy"])
    p2 = art.articulate(s2, e2, ph2, n2, FPS)
    assert p[frame_of(s, e, 1), J] > p2[frame_of(s2, e2, 1), J] + 0.3  # /aa/ opens the jaw more than /iy/


def test_labiodental_tuck_and_dental_tongue():
    s, e, ph, n = segs(["ah", "f", "ah", "th", "ah"])
    p = art.articulate(s, e, ph, n, FPS)
    assert p[frame_of(s, e, 2), U] > 0.9 and p[frame_of(s, e, 4), U] < 0.1
    assert p[frame_of(s, e, 4), T] > 0.8 and p[frame_of(s, e, 2), T] < 0.1


def test_style_and_noise_are_seeded():
    s, e, ph, n = segs(["hh", "eh", "l", "ow"])
    a = art.articulate(s, e, ph, n, FPS, art.speaking_style(np.random.default_rng(1)), np.random.default_rng(2))
    b = art.articulate(s, e, ph, n, FPS, art.speaking_style(np.random.default_rng(1)), np.random.default_rng(2))
    c = art.articulate(s, e, ph, n, FPS, art.speaking_style(np.random.default_rng(3)), np.random.default_rng(4))
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert a[:, S].min() >= -1 and a[:, J].min() >= 0


def test_unknown_phone_names_it():
    with pytest.raises(PhoneSetError, match="'zz'"):
        art.phone_targets(["pau", "zz"])
    # stress digits and upper case are accepted
    t, *_ = art.phone_targets(["AA1", "sil"])
    assert t[0, J] == pytest.approx(0.90)


def test_ar1_noise_statistics():
    x = art.ar1_noise(20000, 2, 0.5, 0.8, np.random.default_rng(0))
    assert x.std() == pytest.approx(0.5, rel=0.1)
    r = np.corrcoef(x[1:, 0], x[:-1, 0])[0, 1]
    assert r == pytest.approx(0.8, abs=0.05)


@pytest.fixture(scope="module")
def neutral():
    return SpeakerFace.builtin().landmarks


def inner_gap(shapes):
    return shapes[:, 66, 1] - shapes[:, 62, 1]


def test_geometry_closure_opening_rounding(neutral):
    p = np.zeros((4, art.P))
    p[0, [J, A]] = 0.9            # open vowel
    p[1, [J, C]] = 0.15, 1.0      # bilabial closure
    p[2, [J, A, S]] = 0.2, 0.25, 0.7   # spread /iy/
    p[3, [J, A, S, R]] = 0.25, 0.2, -0.8, 0.8  # rounded /uw/
    shp = art.landmarks_from_params(p, neutral)
    g = inner_gap(shp)
    assert g[1] == pytest.approx(0.0, abs=1e-9)
    assert g[0] > 15 and g[0] > g[2] > g[1]
    width = np.linalg.norm(shp[:, 54] - shp[:, 48], axis=1)
    assert width[3] < width[2] - 8  # rounding narrows the mouth
    # the chin drops with the jaw; the upper face does not move
    assert shp[0, 8, 1] - neutral[8, 1] == pytest.approx(0.32 * np.linalg.norm(neutral[54] - neutral[48]) * 0.9)
    assert np.array_equal(shp[:, 17:48], np.repeat(neutral[None, 17:48], 4, 0))
    # lips keep their order: outer upper above inner upper above inner lower above outer lower
    assert np.all(shp[:, 51, 1] <= shp[:, 62, 1]) and np.all(shp[:, 66, 1] <= shp[:, 57, 1])


def test_blinks_and_head_motion(neutral):
    rng = np.random.default_rng(5)
    b = art.blink_track(500, FPS, rng)
    assert b.min() >= 0 and b.max() <= 1 and b.max() > 0.9 and (b > 0).mean() < 0.3
    shp = np.repeat(neutral[None], 500, 0)
    closed = art.apply_blinks(shp, np.ones(500))
    assert np.all(closed[:, 37, 1] > neutral[37, 1])
    m = art.head_motion(500, neutral[30], rng)
    moved = art.apply_head_motion(shp, m)
    M = m.matrices()
    t = 123
    assert np.allclose(moved[t], neutral @ M[t, :, :2].T + M[t, :, 2])
    deg = np.rad2deg(np.abs(m.angle)).max()
    assert 0.1 < deg < 8
