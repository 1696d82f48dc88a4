import cv2
import numpy as np
import pytest

from talkinghead.aam import IBUG68, Similarity, generalized_procrustes, procrustes, similarity_align
from talkinghead.errors import AAMError


def test_recovers_a_known_similarity(rng):
    src = rng.normal(size=(20, 2)) * 30
    true = Similarity(1.7, 0.6, (12.0, -5.0))
    est = similarity_align(src, true.apply(src))
    assert est.scale == pytest.approx(1.7, rel=1e-12)
    assert est.angle == pytest.approx(0.6, abs=1e-12)
    np.testing.assert_allclose(est.translation, (12.0, -5.0), atol=1e-10)
    aligned, tf = procrustes(src, true.apply(src))
    np.testing.assert_allclose(aligned, true.apply(src), atol=1e-10)


def test_matrix_inverse_compose_match_cv2(rng):
    tf = Similarity(0.8, -1.1, (3.0, 4.0))
    pts = rng.uniform(-50, 50, size=(7, 2))
    np.testing.assert_allclose(cv2.transform(pts[None], tf.matrix)[0], tf.apply(pts), atol=1e-9)
    np.testing.assert_allclose(tf.inverse().apply(tf.apply(pts)), pts, atol=1e-9)
    other = Similarity(2.0, 0.3, (-1.0, 0.5))
    np.testing.assert_allclose((tf @ other).apply(pts), tf.apply(other.apply(pts)), atol=1e-9)
    back = Similarity.from_matrix(tf.matrix)
    np.testing.assert_allclose(back.matrix, tf.matrix, atol=1e-12)
    with pytest.raises(AAMError, match="not a similarity"):
        Similarity.from_matrix([[1.0, 0.3, 0.0], [0.0, 1.0, 0.0]])


def test_reflection_guard_returns_the_best_proper_rotation(rng):
    src = rng.normal(size=(12, 2)) * 10
    mirrored = src * np.array([-1.0, 1.0]) + 5.0
    tf = similarity_align(src, mirrored)
    assert np.linalg.det(tf.linear) > 0
    err = ((tf.apply(src) - mirrored) ** 2).sum()
    # brute force over angles, with the optimal scale and translation for each
    best = np.inf
    xc, yc = src - src.mean(0), mirrored - mirrored.mean(0)
    for th in np.linspace(-np.pi, np.pi, 20001):
        r = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        rx = xc @ r.T
        s = max((rx * yc).sum() / (rx**2).sum(), 0.0)
        best = min(best, ((s * rx - yc) ** 2).sum())
    assert err <= best + 1e-6 * best


def test_degenerate_source_is_an_error():
    with pytest.raises(AAMError, match="coincident"):
        similarity_align(np.ones((5, 2)), np.zeros((5, 2)))


def test_generalized_procrustes_finds_the_base_shape(rng, grid_bbaf2n):
    _, lm = grid_bbaf2n
    base = lm[0][IBUG68.stable]
    shapes = []
    for _ in range(30):
        tf = Similarity(rng.uniform(0.5, 2.0), rng.uniform(-0.5, 0.5), tuple(rng.uniform(-100, 100, 2)))
        shapes.append(tf.apply(base + rng.normal(scale=0.05, size=base.shape)))
    mean = generalized_procrustes(np.stack(shapes))
    np.testing.assert_allclose(mean.mean(0), 0.0, atol=1e-10)
    assert np.sqrt((mean**2).sum(1).mean()) == pytest.approx(1.0)
    aligned, _ = procrustes(base, mean)
    rms = np.sqrt(((aligned - mean) ** 2).sum(1).mean())
    assert rms < 5e-3  # relative to unit size; the noise is 0.05 px on a ~40 px shape
    # on real frames the GPA mean is a better common reference than any single frame
    real = lm[:, IBUG68.stable]
    m = generalized_procrustes(real)
    res_mean = sum(((procrustes(s, m)[0] - m) ** 2).sum() for s in real)
    m0 = real[0] - real[0].mean(0)
    m0 = m0 / np.sqrt((m0**2).sum(1).mean())
    res_first = sum(((procrustes(s, m0)[0] - m0) ** 2).sum() for s in real)
    assert res_mean <= res_first
