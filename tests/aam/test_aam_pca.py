import tracemalloc

import numpy as np
import pytest

from talkinghead.aam import PCA, IBUG68, PiecewiseAffineWarp, RowStore, choose_n_components, em_pca, pca_exact
from talkinghead.aam import principal_angles, triangulate
from talkinghead.errors import AAMError


def _uint8_data(rng, n, d, spectrum):
    """Rows 128 + sum_j z_j sqrt(lambda_j) u_j + noise, rounded to uint8 (a separated spectrum)."""
    u, _ = np.linalg.qr(rng.normal(size=(d, len(spectrum))))
    z = rng.normal(size=(n, len(spectrum))) * np.sqrt(spectrum)
    x = 128 + z @ u.T + rng.normal(scale=0.5, size=(n, d))
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def test_exact_pca_matches_svd_both_paths(rng):
    for n, d in ((40, 300), (300, 20)):  # Gram path and covariance path
        x = rng.normal(size=(n, d)) * np.linspace(3, 0.1, d)
        mean, comps, var = pca_exact(x)
        y = x - x.mean(0)
        _, s, vt = np.linalg.svd(y, full_matrices=False)
        k = min(n - 1, d)
        np.testing.assert_allclose(var[:k], (s**2 / (n - 1))[:k], rtol=1e-9)
        np.testing.assert_allclose(np.abs(comps[:, :k].T @ vt[:k].T), np.eye(k), atol=1e-7)
        p = PCA(5).fit(x)
        np.testing.assert_allclose(p.inverse_transform(p.transform(x)), mean + y @ comps[:, :5] @ comps[:, :5].T)


def test_choose_n_components():
    var = np.array([50.0, 30, 10, 5, 3, 2])
    assert choose_n_components(var, 3) == 3
    assert choose_n_components(var, 99) == 6
    assert choose_n_components(var, 0.80) == 2
    assert choose_n_components(var, 0.81) == 3
    assert choose_n_components(var, 0.5, total_variance=200.0) == 6
    assert choose_n_components(var, None) == 6
    with pytest.raises(AAMError):
        choose_n_components(var, 1.5)


def test_row_store_file_and_memory_agree(rng, tmp_path):
    x = rng.integers(0, 256, size=(37, 50)).astype(np.uint8)
    a, b = RowStore(50, directory=tmp_path), RowStore(50, in_memory=True)
    for s in (a, b):
        s.append(x[:10])
        for r in x[10:]:
            s.append(r)
    assert not list(tmp_path.iterdir())  # the spool file is unlinked at once
    for s in (a, b):
        np.testing.assert_allclose(s.mean(), x.mean(0))
        assert s.total_variance() == pytest.approx(x.astype(float).var(0, ddof=1).sum())
        got = np.concatenate(list(s.iter_chunks(8, center=s.mean(), dtype=np.float64)))
        np.testing.assert_allclose(got, x - x.mean(0))
        np.testing.assert_array_equal(s.rows([30, 2, 5]), x[[30, 2, 5]])
    a.close()
    with pytest.raises(AAMError):
        b.append(np.zeros(49, np.uint8))


def test_em_pca_equals_exact_on_separated_spectrum(rng):
    spectrum = 400.0 * 0.6 ** np.arange(12)
    x = _uint8_data(rng, 600, 800, spectrum)
    store = RowStore(800, in_memory=True)
    store.append(x)
    mean, comps, var = pca_exact(x.astype(np.float64), 8)
    ec, ev, eparams, info = em_pca(store, 8, store.mean(), total_variance=store.total_variance(),
                                   tol=1e-12, max_iter=300, rng=np.random.default_rng(0), chunk=64,
                                   dtype=np.float64, criterion="each")
    assert info["converged"] and info["iterations"] > 2
    assert principal_angles(ec, comps).max() < 1e-6
    np.testing.assert_allclose(ev, var, rtol=1e-10)
    np.testing.assert_allclose(np.abs(ec.T @ comps), np.eye(8), atol=1e-6)
    # the default float32 products: same subspace, variances to ~1e-6
    ec32, ev32, _, info32 = em_pca(store, 8, store.mean(), tol=1e-6, rng=np.random.default_rng(1), criterion="each")
    assert info32["converged"]
    assert principal_angles(ec32, comps).max() < 1e-3
    np.testing.assert_allclose(ev32, var, rtol=1e-5)
    np.testing.assert_allclose(np.abs(eparams), np.abs((x - mean) @ comps), rtol=1e-3, atol=1e-3)
    # the default stopping rule (captured variance) stops earlier, at the same subspace to ~1e-3
    ecc, evc, _, infoc = em_pca(store, 8, store.mean(), tol=1e-10, rng=np.random.default_rng(0), dtype=np.float64)
    assert infoc["converged"] and infoc["iterations"] <= info["iterations"]
    assert principal_angles(ecc, comps).max() < 1e-3
    np.testing.assert_allclose(evc.sum(), var.sum(), rtol=1e-9)
    # an energy fraction cuts the kept set
    ec2, ev2, _, _ = em_pca(store, 8, store.mean(), total_variance=store.total_variance(), energy=0.5,
                            tol=1e-6, rng=np.random.default_rng(0))
    assert len(ev2) == choose_n_components(var, 0.5, store.total_variance())


def test_em_pca_on_real_grid_textures(grid_bbaf2n):
    frames, lm = grid_bbaf2n
    low = IBUG68.lower_face
    ref = lm[0, low]
    warp = PiecewiseAffineWarp(ref, triangulate(ref), (288, 360))
    store = RowStore(3 * warp.n_pixels, in_memory=True)
    for f, s in zip(frames, lm):
        store.append(warp.sample(f, s[low]).reshape(-1))
    data = np.concatenate(list(store.iter_chunks(75, dtype=np.float64)))
    _, comps, var = pca_exact(data, 5)
    ec, ev, _, info = em_pca(store, 5, store.mean(), oversample=10, tol=1e-12, max_iter=500,
                             rng=np.random.default_rng(3), dtype=np.float64, criterion="each")
    assert info["converged"], info
    assert principal_angles(ec, comps).max() < 1e-5
    np.testing.assert_allclose(ev, var, rtol=1e-9)


def test_em_pca_memory_does_not_grow_with_rows(rng):
    peaks = []
    for n in (300, 1200):
        x = _uint8_data(rng, n, 3000, 100.0 * 0.5 ** np.arange(6))
        store = RowStore(3000)  # on a temporary file
        store.append(x)
        del x
        tracemalloc.start()
        em_pca(store, 4, store.mean(), max_iter=3, rng=np.random.default_rng(0), chunk=100)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        store.close()
    # 4x the rows: only the (n, k) parameter matrix grows (n*k*8 bytes)
    assert peaks[1] < 1.2 * peaks[0]
