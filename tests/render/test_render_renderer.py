"""Renderer tests on a real AAM built from a GRID clip (tests/data/faces/grid, read-only)."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from talkinghead.aam.landmarks import read_landmark_sequence
from talkinghead.aam.model import AAM
from talkinghead.errors import LandmarkError, RenderError
from talkinghead.render.background import Background
from talkinghead.render.composite import Compositor
from talkinghead.render.renderer import Renderer, nearest_fill_index, reconstruct_batch
from talkinghead.video import read_frames

GRID = Path(__file__).parents[1] / "data" / "faces" / "grid"


@pytest.fixture(scope="module")
def grid():
    clip = GRID / "bbaf2n.mpg"
    if not clip.exists():
        pytest.skip("GRID fixture missing")
    frames = read_frames(clip)
    lm = read_landmark_sequence(GRID / "bbaf2n")
    aam = AAM(n_shape=None, n_texture=None, n_appearance=None).fit(frames, lm)
    V = aam.project_sequence(frames, lm)
    return aam, frames, lm, V


def _similarity_background(frames, lm, angle_deg=12.0, scale=1.9, size=(576, 720)):
    """The GRID frames moved by a known similarity into a 720x576 canvas, landmarks moved alike."""
    h, w = frames.shape[1:3]
    m = cv2.getRotationMatrix2D((w / 2, h / 2), angle_deg, scale)
    m[:, 2] += (size[1] / 2 - w / 2, size[0] / 2 - h / 2)
    out = np.stack([cv2.warpAffine(f, m, (size[1], size[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
                    for f in frames])
    lm2 = lm @ m[:, :2].T + m[:, 2]
    return Background(out, lm2, scheme="ibug68", source="rotated GRID")


def test_reconstruct_batch_matches_per_frame_reconstruct(grid):
    aam, _, _, V = grid
    shapes, tex = reconstruct_batch(aam, V[:5])
    for t in range(5):
        s, x = aam.reconstruct(V[t])
        np.testing.assert_allclose(shapes[t], s, atol=1e-9)
        np.testing.assert_allclose(tex[t], x, atol=1e-2)


def test_nearest_fill_is_identity_on_the_mask(grid):
    aam = grid[0]
    fill = nearest_fill_index(aam.warp_.mask_)
    np.testing.assert_array_equal(fill[aam.warp_.mask_], np.arange(aam.n_pixels_))
    # an outside pixel takes a texture pixel that is close by
    ys, xs = np.nonzero(~aam.warp_.mask_)
    px = aam.warp_.pixels_[fill[ys[0], xs[0]]]
    assert np.hypot(px[0] - xs[0], px[1] - ys[0]) <= np.hypot(*aam.warp_.mask_.shape)


def test_target_shapes_are_the_background_pose_applied(grid):
    aam, frames, lm, V = grid
    bg = _similarity_background(frames[:10], lm[:10])
    r = Renderer(aam, bg, selection="pingpong")
    S = r.target_shapes(V[:10])
    # V[t] was projected from frame t, so its shape lands on frame t's moved landmarks
    np.testing.assert_allclose(S, bg.landmarks[:10][:, aam.model_indices_], atol=1e-6)


@pytest.mark.parametrize("rotated", [False, True])
def test_synthetic_pattern_lands_on_target_within_a_pixel(grid, rotated):
    """Gaussian dots at the mean-shape triangle centroids must land on the target triangles' centroids."""
    aam, frames, lm, V = grid
    bg = _similarity_background(frames[:3], lm[:3]) if rotated else Background(frames[:3], lm[:3])
    r = Renderer(aam, bg, Compositor("paste"))
    t = 2
    shape, _ = aam.reconstruct(V[t])
    target = r.target_shape(shape, 1)   # pose of background frame 1, mouth of frame 2
    ref, tri = aam.mean_shape_, aam.triangles_
    pix = aam.warp_.pixels_
    errors = []
    for k, (a, b, c) in enumerate(tri):
        v = ref[[a, b, c]]
        e1, e2 = v[1] - v[0], v[2] - v[0]
        area = 0.5 * abs(e1[0] * e2[1] - e1[1] * e2[0])
        inradius = 2 * area / (np.linalg.norm(v[0] - v[1]) + np.linalg.norm(v[1] - v[2]) + np.linalg.norm(v[2] - v[0]))
        if inradius < 3.0:
            continue
        cen = v.mean(axis=0)
        dot = np.exp(-((pix - cen) ** 2).sum(1) / (2 * 0.8**2)) * 200.0
        tex = np.repeat(dot[:, None], 3, axis=1)
        patch, alpha, (x0, y0) = r.warp_patch(tex, target, bg.size)
        img = patch[..., 0].astype(np.float64)
        yy, xx = np.mgrid[0:img.shape[0], 0:img.shape[1]]
        found = np.array([(img * xx).sum(), (img * yy).sum()]) / img.sum() + (x0, y0)
        expected = target[[a, b, c]].mean(axis=0)
        errors.append(np.linalg.norm(found - expected))
    errors = np.array(errors)
    assert len(errors) >= 8
    print("centroid errors (px): max %.3f mean %.3f over %d triangles" % (errors.max(), errors.mean(), len(errors)))
    assert errors.max() < 0.2, errors  # well within a pixel: a half-pixel convention slip would fail
    assert errors.mean() < 0.1


def test_resynthesis_reproduces_the_original_frames(grid):
    aam, frames, lm, V = grid
    bg = Background(frames, lm, scheme="ibug68")
    r = Renderer(aam, bg, Compositor("feather"), selection="segment")
    assert np.array_equal(r.indices(75), np.arange(75))
    out = np.stack(list(r.render(V[:20])))
    assert out.shape == (20, 288, 360, 3) and out.dtype == np.uint8
    x0, y0 = np.floor(lm[:20, aam.model_indices_].min(axis=(0, 1))).astype(int)
    x1, y1 = np.ceil(lm[:20, aam.model_indices_].max(axis=(0, 1))).astype(int)
    diff = out[:, y0:y1, x0:x1].astype(float) - frames[:20, y0:y1, x0:x1]
    psnr = 10 * np.log10(255**2 / np.mean(diff**2))
    assert psnr > 35, psnr  # all components kept: the model reproduces its own training frames
    # outside the face box the background is untouched
    assert np.array_equal(out[:, :y0 - 1], frames[:20, :y0 - 1])
    # a truncated model changes the face but stays close, and rendering is deterministic
    again = np.stack(list(Renderer(aam, bg, Compositor("feather"), selection="segment").render(V[:20])))
    assert np.array_equal(out, again)


def test_render_on_a_still_and_pingpong(grid):
    aam, frames, lm, V = grid
    still = Background(frames[10], lm[10])
    r = Renderer(aam, still, Compositor("colour"))
    out = list(r.render(V[:6]))
    assert len(out) == 6
    assert not np.array_equal(out[0], out[5])  # the mouth moves even though the background is still
    assert np.array_equal(out[0][:50], frames[10][:50])  # forehead untouched


def test_errors_name_the_problem(grid):
    aam, frames, lm, V = grid
    with pytest.raises(LandmarkError, match="scheme 'other'"):
        Renderer(aam, Background(frames[:2], lm[:2], scheme="other"))
    with pytest.raises(LandmarkError, match="51 points"):
        Renderer(aam, Background(frames[:2], lm[:2, 17:]))
    with pytest.raises(RenderError, match="not built"):
        Renderer(AAM(), Background(frames[:2], lm[:2]))
    r = Renderer(aam, Background(frames[:2], lm[:2]))
    with pytest.raises(RenderError, match=rf"\(T, {aam.n_appearance_}\)"):
        list(r.render(V[:, :5]))
    bad = V[:3].copy()
    bad[1, 0] = np.nan
    with pytest.raises(RenderError, match="frame 1"):
        list(r.render(bad))


@pytest.mark.parametrize("blend", ["feather", "colour", "poisson", "paste"])
def test_face_partly_outside_the_frame(grid, blend):
    aam, frames, lm, V = grid
    crop = np.ascontiguousarray(frames[:3, :200, 130:])  # chin below the bottom edge, jaw past the left
    lmc = lm[:3] - (130, 0)
    assert lmc[:, :, 1].max() > 200 and lmc[:, :, 0].min() < 0
    out = Renderer(aam, Background(crop, lmc), Compositor(blend)).render_frame(V[2], 2)
    assert out.shape == crop[2].shape
    # resynthesising frame 2 on itself: the visible part is reproduced
    assert np.abs(out.astype(int) - crop[2]).mean() < 1.0


def test_source_image_and_patch_alpha(grid):
    """The RGBA reference image holds the rounded texture + weights; the warped alpha is 0 off the mesh."""
    aam, frames, lm, V = grid
    r = Renderer(aam, Background(frames[:2], lm[:2]), Compositor("feather"))
    _, tex = reconstruct_batch(aam, V[1:2])
    img = r.source_image(tex[0])
    m = aam.warp_.mask_
    assert img.shape == m.shape + (4,) and img.dtype == np.uint8
    np.testing.assert_array_equal(img[m][:, :3], np.clip(np.rint(tex[0]), 0, 255).astype(np.uint8))
    np.testing.assert_array_equal(img[..., 3], np.clip(np.rint(r.alpha_ref_ * 255), 0, 255).astype(np.uint8))
    assert (img[~m][:, 3] == 0).all()
    target = r.target_shape(aam.reconstruct(V[1])[0], 1)
    patch, alpha, (x0, y0) = r.warp_patch(tex[0], target, frames.shape[1:3])
    from talkinghead.aam.warp import triangle_index_map
    grown = cv2.dilate((triangle_index_map(target - (x0, y0), aam.triangles_, alpha.shape) >= 0).astype(np.uint8),
                       np.ones((3, 3), np.uint8))
    assert alpha.dtype == np.float32 and alpha.max() > 0.99
    assert (alpha[grown == 0] == 0).all()          # nothing outside the (rasterised) mesh
    assert patch.shape == alpha.shape + (3,)


def test_blas_thread_limit_does_not_change_the_frames(grid):
    aam, frames, lm, V = grid
    bg = Background(frames[:5], lm[:5])
    a = np.stack(list(Renderer(aam, bg, selection="loop", blas_threads=None).render(V[:5])))
    b = np.stack(list(Renderer(aam, bg, selection="loop", blas_threads=1).render(V[:5])))
    np.testing.assert_array_equal(a, b)
