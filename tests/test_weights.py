"""Constrained-ray sets W (tracked vs conventional) and their statistics."""

import numpy as np
import pytest

import lfsim
from lfsim.weights import Weights, conventional_weights, tracked_weights


def _brute_force_mask(eyes, display):
    """Per-ray loop over the geometry of docs/geometry.md (independent of the tables)."""
    H, W = display.shape
    out = np.zeros((len(eyes), H, W), bool)
    P = display.pixel_centers()                                      # (H, W, 3) metres
    for i, e in enumerate(eyes):
        ok = np.ones((H, W), bool)
        for z in (display.front_z, display.rear_z):
            hit = P - (P - e) * z / e[2]
            u, v = display.to_pixel(hit[..., 0], hit[..., 1])
            ok &= (u >= 0.5) & (u <= W - 0.5) & (v >= 0.5) & (v <= H - 0.5)
        out[i] = ok
    return out


def test_tracked_mask_matches_brute_force(small_display):
    eyes = np.array([[-0.0325, 0.0, 0.75], [0.2, -0.1, 0.5], [0.0, 0.0, 0.3]])
    w = tracked_weights(eyes, small_display)
    assert isinstance(w, Weights)
    np.testing.assert_array_equal(w.masks, _brute_force_mask(eyes, small_display))
    assert w.nz == int(w.masks.sum()) and 0 < w.fraction < 1
    np.testing.assert_array_equal(w.per_view, w.masks.reshape(3, -1).sum(1))


def test_frontal_eye_border(small_display):
    """A frontal eye at 75 cm loses only a ≤1-pixel border: the layer shift is s·(u − u_e)."""
    w = tracked_weights([[small_display.center_m[0], small_display.center_m[1], 0.75]], small_display)
    H, W = small_display.shape
    assert w.masks[0, 1:-1, 1:-1].all()
    assert w.nz >= (H - 2) * (W - 2)


def test_conventional_is_denser():
    """Paper Fig. 2: 40 × 40 views over 30° vs 4 tracked views on a 100 × 100 patch."""
    d = lfsim.Display.prototype().crop(100, 100)
    conv = conventional_weights((30.0, 30.0), (40, 40), 0.75, d)
    eyes = np.concatenate([lfsim.eyes_from_head([0.0, 0.0, 0.75]), lfsim.eyes_from_head([0.0, 0.01, 0.75])])
    tr = tracked_weights(eyes, d)
    assert conv.masks.shape == (1600, 100, 100) and tr.masks.shape == (4, 100, 100)
    assert conv.nz > 100 * tr.nz
    # oblique views lose more of the window than frontal ones
    pv = conv.per_view.reshape(40, 40)
    assert pv[20, 20] > pv[0, 0]


def test_pairs_nearest_pixels(small_display, two_eyes):
    w = tracked_weights(two_eyes, small_display)
    f, r = w.pairs()
    assert f.shape == r.shape == (w.nz,)
    H, W = small_display.shape
    assert f.min() >= 0 and f.max() < H * W and r.min() >= 0 and r.max() < H * W
    # first constrained ray of view 0: the hit points lie in the returned pixels
    i, row, col = np.argwhere(w.masks)[0]
    p = small_display.pixel_centers()[row, col]
    e = two_eyes[i]
    for z, idx in ((small_display.front_z, f[0]), (small_display.rear_z, r[0])):
        hit = p - (p - e) * z / e[2]
        u, v = small_display.to_pixel(hit[0], hit[1])
        assert (int(np.floor(v)), int(np.floor(u))) == divmod(int(idx), W)
    # parallax: the left eye (x < 0) sees the rear pixel to the right of the front pixel, by
    # 2·s·(u − u_e) ≈ 2 · (3.3/150) · 104.5 px ≈ 4.6 px on average; the right eye mirrored
    view = np.argwhere(w.masks)[:, 0]
    shift = (r % W - f % W).astype(float)
    assert np.mean(shift[view == 0]) == pytest.approx(4.6, abs=0.6)
    assert np.mean(shift[view == 1]) == pytest.approx(-4.6, abs=0.6)


def test_conventional_requires_display():
    with pytest.raises(ValueError, match="display is required"):
        conventional_weights(10.0, 3, 0.75)


def test_bad_eyes(small_display):
    with pytest.raises(ValueError, match="behind the display"):
        tracked_weights([[0.0, 0.0, -0.2]], small_display)


def test_fig2_setup_nz_matches_brute_force():
    """The paper's Fig. 2 setup (100 × 100 pixels; conventional 40 × 40 views over 30° × 30° at
    75 cm; tracked: two viewers' eye pairs): nz is the count of in-window rays of the per-ray
    geometry, view by view."""
    d = lfsim.Display.prototype().crop(100, 100)
    conv = conventional_weights((30.0, 30.0), (40, 40), 0.75, d)
    some = [0, 39, 780, 819, 1560, 1599]                             # corners and centre row
    np.testing.assert_array_equal(conv.masks[some], _brute_force_mask(conv.eyes[some], d))
    eyes = np.concatenate([lfsim.eyes_from_head([-0.2, 0.0, 0.75]), lfsim.eyes_from_head([0.25, 0.05, 0.9])])
    tr = tracked_weights(eyes, d)
    assert tr.nz == int(_brute_force_mask(eyes, d).sum())
    # a viewer 20-25 cm off-axis loses a band of ~s·|u - u_e| ≈ 14 px per layer on one side
    assert np.all(tr.per_view > 0.5 * 100 * 100) and tr.per_view.max() < 100 * 100
    f, r = tr.pairs()                                                # one (front, rear) pair per constraint
    assert f.size == r.size == tr.nz
    assert conv.nz == int(conv.per_view.sum()) and conv.nz > 100 * tr.nz
