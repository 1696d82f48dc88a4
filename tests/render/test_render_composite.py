import cv2
import numpy as np
import pytest

from talkinghead.errors import RenderError
from talkinghead.render.composite import (
    Compositor,
    alpha_blend,
    erode_mask,
    feather_mask,
    match_colour,
    patch_box,
    poisson_blend,
)


def _disk_mask(h=81, w=101, r=30):
    yy, xx = np.mgrid[0:h, 0:w]
    return ((xx - w // 2) ** 2 + (yy - h // 2) ** 2 <= r * r).astype(np.uint8), (w // 2, h // 2)


def test_feather_mask_zero_at_border_one_inside_and_monotone():
    mask, (cx, cy) = _disk_mask()
    erode, feather = 3.0, 5.0
    a = feather_mask(mask, erode, feather)
    assert a.dtype == np.float32 and a.shape == mask.shape
    assert a.min() >= 0 and a.max() <= 1
    d = cv2.distanceTransform(np.pad(mask, 1), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    assert np.all(a[d <= erode] == 0)  # includes everything outside the mask
    assert np.all(a[d >= erode + 2 * feather] == 1)
    ramp = (d > erode) & (d < erode + 2 * feather)
    assert np.all((a[ramp] > 0) & (a[ramp] < 1))
    # along a ray from the centre outwards alpha never increases
    ray = a[cy, cx:]
    assert np.all(np.diff(ray) <= 1e-6)
    # the mask touching the array border still gets alpha 0 there (outside counts as background)
    full = np.ones((20, 20), np.uint8)
    b = feather_mask(full, 1, 2)
    assert np.all(b[0] == 0) and b[10, 10] == 1


def test_erode_mask_shrinks_by_radius():
    mask, (cx, cy) = _disk_mask(r=20)
    e = erode_mask(mask, 4)
    assert e[cy, cx - 15] == 1 and e[cy, cx - 17] == 0 and e.sum() < mask.sum()


def test_alpha_blend_endpoints_and_mix():
    bg = np.full((4, 5, 3), 100, np.uint8)
    fg = np.full((4, 5, 3), 200, np.uint8)
    alpha = np.array([[0, 0.25, 0.5, 0.75, 1.0]] * 4, np.float32)
    out = alpha_blend(bg, fg, alpha)
    np.testing.assert_array_equal(out[0, :, 0], [100, 125, 150, 175, 200])


def test_match_colour_matches_lab_statistics():
    rng = np.random.default_rng(0)
    tgt = rng.normal([150, 110, 90], 12, size=(40, 50, 3)).clip(0, 255).astype(np.uint8)
    src = (tgt.astype(np.float32) * 0.7 + 20).clip(0, 255).astype(np.uint8)  # darker, less contrast
    mask = np.ones((40, 50), np.uint8)
    out = match_colour(src, tgt, mask)
    lab = lambda im: cv2.cvtColor(im, cv2.COLOR_RGB2LAB).reshape(-1, 3).astype(np.float64)
    np.testing.assert_allclose(lab(out).mean(0), lab(tgt).mean(0), atol=1.0)
    np.testing.assert_allclose(lab(out).std(0), lab(tgt).std(0), rtol=0.1, atol=0.6)
    assert np.abs(lab(src).mean(0) - lab(tgt).mean(0)).max() > 5  # it really had to change something


def test_poisson_blend_keeps_position_and_identity():
    rng = np.random.default_rng(1)
    frame = cv2.GaussianBlur(rng.integers(0, 255, (90, 120, 3), dtype=np.uint8), (9, 9), 3)
    mask, _ = _disk_mask(41, 51, 15)
    x0, y0 = 30, 20
    patch = frame[y0:y0 + 41, x0:x0 + 51].copy()
    out = poisson_blend(frame, patch, mask, (x0, y0))
    # cloning a region onto itself changes (almost) nothing: the placement is exact
    assert np.abs(out.astype(int) - frame.astype(int)).max() <= 3
    shifted = poisson_blend(frame, frame[y0 + 3:y0 + 44, x0:x0 + 51].copy(), mask, (x0, y0))
    assert np.abs(shifted.astype(int) - frame.astype(int)).max() > 10
    # a face touching the frame corner still blends; the outermost pixels stay as they were
    bright = frame[:41, :51].copy()
    bright[15:25, 20:30] = np.clip(bright[15:25, 20:30].astype(int) + 80, 0, 255)  # a square with edges
    corner = poisson_blend(frame, bright, np.ones((41, 51), np.uint8), (0, 0))
    assert np.array_equal(corner[0], frame[0]) and np.array_equal(corner[:, 0], frame[:, 0])
    assert corner[20, 25].mean() > frame[20, 25].mean() + 40
    with pytest.raises(RenderError, match="does not fit"):
        poisson_blend(frame, patch, mask, (100, 0))


def test_compositor_blends_are_seamless_and_stay_inside():
    bg = np.full((100, 120, 3), 90, np.uint8)
    patch = np.full((41, 51, 3), 170, np.uint8)
    mask, (cx, cy) = _disk_mask(41, 51, 18)
    for blend in ("feather", "colour", "poisson", "paste"):
        comp = Compositor(blend, erode=2, feather=4)
        alpha = comp.alpha(mask)
        out = comp(bg, patch, alpha, (30, 25))
        assert out.shape == bg.shape and out is not bg
        outside = np.ones(bg.shape[:2], bool)
        outside[25:66, 30:81] = mask == 0
        tol = 1 if blend == "poisson" else 0  # cv2's Poisson solver rounds the whole box
        assert np.abs(out[outside].astype(int) - 90).max() <= tol, blend  # nothing leaks outside the face
        if blend in ("feather", "paste"):
            assert out[25 + cy, 30 + cx, 0] == 170
        if blend == "feather":
            row = out[25 + cy, 30:81, 0].astype(int)
            assert np.abs(np.diff(row)).max() < 40  # a ramp, not a step of 80
        if blend == "paste":
            row = out[25 + cy, 30:81, 0].astype(int)
            assert np.abs(np.diff(row)).max() == 80
    with pytest.raises(RenderError, match="unknown blend"):
        Compositor("smudge")
    with pytest.raises(RenderError, match="does not fit"):
        Compositor()(bg, patch, Compositor().alpha(mask), (100, 0))


def test_colour_blend_removes_lighting_offset():
    rng = np.random.default_rng(2)
    bg = cv2.GaussianBlur(rng.integers(60, 200, (80, 80, 3), dtype=np.uint8), (7, 7), 2)
    mask, _ = _disk_mask(40, 40, 16)
    region = bg[20:60, 20:60]
    patch = np.clip(region.astype(int) + 40, 0, 255).astype(np.uint8)  # same texture, brighter light
    feather = Compositor("feather", 1, 3)
    colour = Compositor("colour", 1, 3)
    err_f = np.abs(feather(bg, patch, feather.alpha(mask), (20, 20)).astype(int) - bg).mean()
    err_c = np.abs(colour(bg, patch, colour.alpha(mask), (20, 20)).astype(int) - bg).mean()
    assert err_c < 0.25 * err_f


def test_patch_box_clips_and_rejects_outside():
    pts = np.array([[10.2, 5.5], [30.7, 40.1]])
    assert patch_box(pts, (50, 60), margin=2) == (8, 3, 34, 44)
    assert patch_box(pts, (20, 20), margin=2) == (8, 3, 20, 20)
    with pytest.raises(RenderError, match="outside"):
        patch_box(pts + 100, (50, 60))


def test_colour_blend_measures_in_the_seam_band_not_the_mouth():
    from talkinghead.render.composite import colour_stats_mask

    bg = np.full((120, 120, 3), (150, 120, 110), np.uint8)
    mask, (cx, cy) = _disk_mask(81, 81, 38)
    patch = np.full((81, 81, 3), (190, 150, 135), np.uint8)  # same skin, brighter light
    yy, xx = np.mgrid[0:81, 0:81]
    patch[(xx - cx) ** 2 + (yy - cy) ** 2 <= 12**2] = (40, 10, 20)  # an open mouth the background lacks
    comp = Compositor("colour", erode=1, feather=4)
    alpha = comp.alpha(mask)
    band = colour_stats_mask(alpha)
    assert band.sum() > 50 and not band[cy, cx] and np.all(alpha[band] < 1)
    out = comp(bg, patch, alpha, (20, 20))
    skin = out[20 + cy, 20 + cx - 25].astype(int)  # inside alpha == 1, outside the mouth
    assert np.abs(skin - (150, 120, 110)).max() <= 3
    assert out[20 + cy, 20 + cx].max() < 80  # the mouth stays dark
