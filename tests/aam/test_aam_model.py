import numpy as np
import pytest

from talkinghead.aam import AAM, IBUG68, choose_n_components, principal_angles
from talkinghead.errors import AAMError, LandmarkError, ModelFileError
from talkinghead.fileio import load_npz, save_npz


def test_untruncated_round_trip_is_exact(grid_aam_full, grid_bbaf2n):
    aam = grid_aam_full
    frames, lm = grid_bbaf2n
    for t in (0, 17, 59):  # training frames: in the span of the full model
        v = aam.project(frames[t], lm[t])
        shape, tex = aam.reconstruct(v)
        np.testing.assert_allclose(shape, aam.normalised_shape(lm[t]), atol=1e-8)
        np.testing.assert_allclose(tex, aam.sample_texture(frames[t], lm[t]), atol=0.02)
        # the renderer's path: normalised shape -> frame via pose.inverse()
        np.testing.assert_allclose(aam.pose(lm[t]).inverse().apply(shape), lm[t][IBUG68.lower_face], atol=1e-6)


def test_model_attributes_and_conventions(grid_aam_full):
    aam = grid_aam_full
    n = len(IBUG68.lower_face)
    assert aam.mean_shape_.shape == (n, 2)
    assert aam.shape_components_.shape == (2 * n, aam.n_shape_)
    np.testing.assert_allclose(aam.shape_components_.T @ aam.shape_components_, np.eye(aam.n_shape_), atol=1e-9)
    pt = aam.texture_components_.astype(float)
    np.testing.assert_allclose(pt.T @ pt, np.eye(aam.n_texture_), atol=1e-5)
    assert aam.texture_mean_.shape == (3 * aam.n_pixels_,)
    assert aam.n_shape_ == aam.n_texture_ == 59  # 60 frames, rank 59
    assert aam.Q_s.shape == (aam.n_shape_, aam.n_appearance_) and aam.Q_t.shape == (aam.n_texture_, aam.n_appearance_)
    h, w = aam.reference_size_
    # the mean shape lies inside the reference image, `margin` px from its top-left
    assert aam.mean_shape_.min(0) == pytest.approx([aam.margin, aam.margin])
    assert (aam.mean_shape_.max(0) < [w - 1, h - 1]).all()
    img, mask = aam.texture_image(aam.texture_mean_)
    assert img.shape == (h, w, 3) and img.dtype == np.uint8 and mask.sum() == aam.n_pixels_
    # the mean texture is a face: the lips (red-dominant) are in the mouth region
    mouth = aam.mean_shape_[np.searchsorted(IBUG68.lower_face, IBUG68.outer_mouth)]
    cx, cy = np.rint(mouth.mean(0)).astype(int)
    assert img[cy, cx, 0] > img[cy, cx, 2]


def test_truncation_error_falls_with_components(grid_bbaf2n):
    frames, lm = grid_bbaf2n
    aam = AAM.build(iter(frames[:60]), lm[:60], n_shape=None, n_texture=None, n_appearance=None)
    held = range(60, 75)
    tex = np.stack([aam.sample_texture(frames[t], lm[t]).reshape(-1).astype(float) for t in held])
    shp = np.stack([aam.normalised_shape(lm[t]).reshape(-1) for t in held])
    bt = (tex - aam.texture_mean_) @ aam.texture_components_.astype(float)
    bs = (shp - aam.mean_shape_.reshape(-1)) @ aam.shape_components_
    terr, serr = [], []
    for k in (1, 3, 10, 30, 59):
        rt = aam.texture_mean_ + bt[:, :k] @ aam.texture_components_[:, :k].T.astype(float)
        rs = aam.mean_shape_.reshape(-1) + bs[:, :k] @ aam.shape_components_[:, :k].T
        terr.append(np.sqrt(((rt - tex) ** 2).mean()))
        serr.append(np.sqrt(((rs - shp) ** 2).mean()))
    assert all(a > b for a, b in zip(terr, terr[1:])), terr
    assert all(a > b for a, b in zip(serr, serr[1:])), serr
    # appearance truncation on held-out frames, in the weighted b-space
    b = np.hstack([aam.shape_weight_ * bs, bt])
    q = aam.appearance_components_
    aerr = [np.linalg.norm(b - b @ q[:, :k] @ q[:, :k].T) for k in (1, 5, 20, 60)]
    assert all(a > b_ for a, b_ in zip(aerr, aerr[1:])), aerr


def test_paper_defaults_fall_back_to_energy(grid_bbaf2n):
    frames, lm = grid_bbaf2n
    aam = AAM.build(iter(frames), lm)  # 66 / 100 / 87 asked, 75 frames
    assert aam.n_shape_ == 66  # 84 shape dims, rank 74 >= 66
    full = AAM.build(iter(frames), lm, n_shape=None, n_texture=None, n_appearance=None)
    k = choose_n_components(full.texture_variances_, 0.87, full.texture_total_variance_)
    assert aam.n_texture_ == k < 74
    kept = aam.texture_variances_.sum() / aam.texture_total_variance_
    assert kept >= 0.87 > aam.texture_variances_[:-1].sum() / aam.texture_total_variance_
    assert aam.shape_weight_ > 0 and aam.n_appearance_ <= aam.n_shape_ + aam.n_texture_


def test_em_texture_path_equals_exact(grid_bbaf2n):
    frames, lm = grid_bbaf2n
    kw = dict(n_shape=20, n_texture=8, n_appearance=10)
    exact = AAM.build(iter(frames), lm, texture_method="exact", **kw)
    em = AAM.build(iter(frames), lm, texture_method="em", em_init_rows=20, em_tol=1e-6, em_max_iter=200,
                   em_oversample=12, **kw)
    info = em.texture_info_
    assert info["method"] == "em" and info["converged"] and info["iterations"] > 2, info
    assert principal_angles(em.texture_components_, exact.texture_components_).max() < 1e-3
    np.testing.assert_allclose(em.texture_variances_, exact.texture_variances_, rtol=1e-5)
    v1, v2 = exact.project(frames[3], lm[3]), em.project(frames[3], lm[3])
    np.testing.assert_allclose(np.abs(v1), np.abs(v2), rtol=1e-3, atol=1e-2 * np.abs(v1).max())


def test_project_sequence_and_held_out_frames(grid_bbaf2n, grid_lbax4n):
    frames, lm = grid_bbaf2n
    aam = AAM.build(iter(frames), lm, n_shape=10, n_texture=10, n_appearance=12, chunk=16)
    f2, lm2 = grid_lbax4n
    V = aam.project_sequence(iter(f2), lm2)
    assert V.shape == (75, 12)
    np.testing.assert_allclose(V[33], aam.project(f2[33], lm2[33]), rtol=1e-4, atol=1e-4 * np.abs(V).max())
    shape, tex = aam.reconstruct(V[33])
    frame_pts = aam.pose(lm2[33]).inverse().apply(shape)
    # another clip of the same speaker, 10 shape modes: within a few pixels, better than the mean shape
    target = lm2[33][IBUG68.lower_face]
    rms = np.sqrt(((frame_pts - target) ** 2).sum(1).mean())
    rms_mean = np.sqrt(((aam.pose(lm2[33]).inverse().apply(aam.mean_shape_) - target) ** 2).sum(1).mean())
    assert rms < 5.0 and rms < rms_mean
    real = aam.sample_texture(f2[33], lm2[33]).astype(float)
    assert np.sqrt(((tex - real) ** 2).mean()) < np.sqrt(((aam.texture_mean_.reshape(-1, 3) - real) ** 2).mean())
    shapes, texs = aam.reconstruct(V[30:36])  # batches
    assert shapes.shape == (6, 42, 2) and texs.shape == (6, aam.n_pixels_, 3)
    np.testing.assert_allclose(shapes[3], shape, atol=1e-9)
    np.testing.assert_allclose(texs[3], tex, atol=1e-2)
    with pytest.raises(AAMError, match="74 frames but there are 75"):
        aam.project_sequence(iter(f2[:74]), lm2)


def test_sample_is_reproducible(grid_bbaf2n):
    frames, lm = grid_bbaf2n
    a = AAM.build(iter(frames), lm, sample=30, seed=5, n_shape=5, n_texture=5, n_appearance=5)
    b = AAM.build(iter(frames), lm, sample=30, seed=5, n_shape=5, n_texture=5, n_appearance=5)
    c = AAM.build(iter(frames), lm, sample=30, seed=6, n_shape=5, n_texture=5, n_appearance=5)
    assert a.n_frames_ == 30
    np.testing.assert_array_equal(a.texture_mean_, b.texture_mean_)
    assert not np.array_equal(a.texture_mean_, c.texture_mean_)


def test_save_load_round_trip(tmp_path, grid_bbaf2n):
    frames, lm = grid_bbaf2n
    aam = AAM.build(iter(frames), lm, n_shape=12, n_texture=9, n_appearance=10)
    aam.save(tmp_path / "m.npz")
    again = AAM.load(tmp_path / "m.npz")
    np.testing.assert_allclose(again.project(frames[5], lm[5]), aam.project(frames[5], lm[5]), rtol=1e-10)
    assert again.reference_size_ == aam.reference_size_ and again.scheme_ == IBUG68
    arrays, meta = load_npz(tmp_path / "m.npz", "talkinghead.aam", (1,))
    meta["version"] = 99
    save_npz(tmp_path / "v99.npz", arrays, meta)
    with pytest.raises(ModelFileError, match="version 99 is not supported"):
        AAM.load(tmp_path / "v99.npz")
    save_npz(tmp_path / "other.npz", {"x": np.zeros(2)}, {"format": "talkinghead.nn", "version": 1})
    with pytest.raises(ModelFileError, match="expected a 'talkinghead.aam' file"):
        AAM.load(tmp_path / "other.npz")


def test_bad_input_errors(grid_bbaf2n):
    frames, lm = grid_bbaf2n
    with pytest.raises(AAMError, match="10 frames but there are 12"):
        AAM.build(iter(frames[:10]), lm[:12], n_shape=3, n_texture=3, n_appearance=3)
    with pytest.raises(AAMError, match="more frames than the 8"):
        AAM.build(iter(frames[:10]), lm[:8], n_shape=3, n_texture=3, n_appearance=3)
    bad = lm[:10].copy()
    bad[4, 8] = (-50.0, 100.0)
    with pytest.raises(LandmarkError, match="frame 4: landmark 8 at"):
        AAM.build(iter(frames[:10]), bad, n_shape=3, n_texture=3, n_appearance=3)
    bad[4, 8] = np.nan
    with pytest.raises(LandmarkError, match="frame 4"):
        AAM.build(iter(frames[:10]), bad, n_shape=3, n_texture=3, n_appearance=3)
    with pytest.raises(LandmarkError, match=r"\(T, 68, 2\)"):
        AAM.build(iter(frames[:10]), lm[:10, :51], n_shape=3)
    aam = AAM.build(iter(frames[:10]), lm[:10], n_shape=3, n_texture=3, n_appearance=3)
    with pytest.raises(AAMError, match="RGB uint8"):
        aam.project(frames[0].astype(np.float32), lm[0])
    with pytest.raises(AAMError, match="appearance vectors have 3"):
        aam.reconstruct(np.zeros(4))
    with pytest.raises(AAMError, match="not built"):
        AAM().project(frames[0], lm[0])


def test_photometric_normalisation(tmp_path, grid_bbaf2n):
    frames, lm = grid_bbaf2n
    aam = AAM.build(iter(frames[:60]), lm[:60], n_shape=None, n_texture=None, n_appearance=None,
                    photometric="channel")
    f = frames[20]
    tex = aam.normalise_texture(aam.sample_texture(f, lm[20]))
    # normalised textures carry the training set's average channel statistics
    np.testing.assert_allclose(tex.mean(0), aam.photometric_mean_, rtol=1e-4)
    np.testing.assert_allclose(tex.std(0), aam.photometric_std_, rtol=1e-3)
    _, rec = aam.reconstruct(aam.project(f, lm[20]))
    np.testing.assert_allclose(rec, tex, atol=0.05)  # untruncated: exact in the normalised space
    # a darker copy of the frame: the same texture parameters, unlike without normalisation
    dark = np.clip(f.astype(float) * 0.7 + 10, 0, 255).round().astype(np.uint8)
    plain = AAM.build(iter(frames[:60]), lm[:60], n_shape=5, n_texture=5, n_appearance=5)
    norm = AAM.build(iter(frames[:60]), lm[:60], n_shape=5, n_texture=5, n_appearance=5, photometric="channel")
    d_plain = np.linalg.norm(plain.texture_params(dark, lm[20]) - plain.texture_params(f, lm[20]))
    d_norm = np.linalg.norm(norm.texture_params(dark, lm[20]) - norm.texture_params(f, lm[20]))
    assert d_norm < 0.1 * d_plain
    norm.save(tmp_path / "p.npz")
    again = AAM.load(tmp_path / "p.npz")
    np.testing.assert_allclose(again.project(dark, lm[20]), norm.project(dark, lm[20]), rtol=1e-9)
    # the streaming path sees the same normalised rows
    em = AAM.build(iter(frames[:60]), lm[:60], n_shape=5, n_texture=5, n_appearance=5, photometric="channel",
                   texture_method="em", em_init_rows=10)
    assert principal_angles(em.texture_components_, norm.texture_components_).max() < 1e-2
    np.testing.assert_allclose(em.texture_mean_, norm.texture_mean_, atol=1e-6)
    with pytest.raises(AAMError, match="photometric must be"):
        AAM.build(iter(frames[:10]), lm[:10], photometric="histogram")


def test_shape_weight_choices_of_eq6(tmp_path, grid_bbaf2n):
    frames, lm = grid_bbaf2n
    kw = dict(n_shape=6, n_texture=8, n_appearance=None)
    cootes = AAM.build(iter(frames[:30]), lm[:30], **kw)
    none = AAM.build(iter(frames[:30]), lm[:30], shape_weight="none", **kw)
    fixed = AAM.build(iter(frames[:30]), lm[:30], shape_weight=3.5, **kw)
    r = np.sqrt(cootes.texture_variances_.sum() / cootes.shape_variances_.sum())
    assert cootes.shape_weight == "cootes" and cootes.shape_weight_ == pytest.approx(r)
    assert none.shape_weight_ == 1.0 and fixed.shape_weight_ == 3.5
    # the weight scales the shape block of b = [r b_s, b_t] before the PCA; untruncated, every
    # choice reconstructs the shape parameters exactly, but the appearance axes differ
    b_s, b_t = cootes.shape_params(lm[40]), cootes.texture_params(frames[40], lm[40])
    for m in (cootes, none, fixed):
        got_s, got_t = m.params_from_appearance(m.appearance_from_params(b_s, b_t)[None])
        np.testing.assert_allclose(got_s[0], b_s, atol=1e-6 * np.abs(b_s).max())
    assert not np.allclose(np.abs(none.appearance_components_), np.abs(cootes.appearance_components_))
    # recorded in the file and read back
    none.save(tmp_path / "none.npz")
    again = AAM.load(tmp_path / "none.npz")
    assert again.shape_weight == "none" and again.shape_weight_ == 1.0
    with pytest.raises(AAMError, match="shape_weight must be 'cootes', 'none' or a positive number"):
        AAM.build(iter(frames[:10]), lm[:10], shape_weight="equal", n_shape=3, n_texture=3, n_appearance=3)
    with pytest.raises(AAMError, match="shape_weight"):
        AAM(shape_weight=-1.0).fit(iter(frames[:10]), lm[:10])


def test_files_written_before_shape_weight_load_as_cootes(tmp_path, grid_bbaf2n):
    frames, lm = grid_bbaf2n
    aam = AAM.build(iter(frames[:20]), lm[:20], n_shape=4, n_texture=4, n_appearance=4)
    aam.save(tmp_path / "m.npz")
    arrays, meta = load_npz(tmp_path / "m.npz", "talkinghead.aam", (1,))
    del meta["params"]["shape_weight"]                   # an AAM file of an earlier version
    save_npz(tmp_path / "old.npz", arrays, meta)
    old = AAM.load(tmp_path / "old.npz")
    assert old.shape_weight == "cootes" and old.shape_weight_ == aam.shape_weight_
    np.testing.assert_allclose(old.project(frames[25], lm[25]), aam.project(frames[25], lm[25]), rtol=1e-10)
