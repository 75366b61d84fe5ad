"""SSIM over constrained rays: hand-computed values, scikit-image agreement, masks, errors."""

import numpy as np
import pytest
from skimage.metrics import structural_similarity

from lfsim.metrics import ssim, ssim_per_view
from lfsim.metrics.ssim import ssim_map
from tolerances import tol

C1 = (0.01 * 1.0) ** 2                              # K1 = 0.01, data range 1 (Wang et al. 2004)


def _srgb(x):
    x = np.asarray(x, dtype=float)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def test_identical_is_one_and_uniform_pair_is_luminance_term():
    L = np.full((2, 16, 20, 3), 0.5)
    assert ssim(L, L) == pytest.approx(1.0)
    np.testing.assert_allclose(ssim_per_view(L, L), [1.0, 1.0])
    R = np.full_like(L, 0.25)
    # uniform images: zero variances, SSIM = (2ab + C1)/(a² + b² + C1)
    a, b = 0.25, 0.5
    assert ssim(R, L, space="linear") == pytest.approx((2 * a * b + C1) / (a * a + b * b + C1), abs=tol.float64)
    a, b = _srgb(0.25), _srgb(0.5)
    assert ssim(R, L) == pytest.approx((2 * a * b + C1) / (a * a + b * b + C1), abs=tol.float64)
    # β: R/β is compared
    assert ssim(0.4 * L, L, beta=0.4) == pytest.approx(1.0)


def test_window_equals_scikit_image_on_random_views():
    rng = np.random.default_rng(0)
    L = rng.uniform(0, 1, (2, 24, 32, 3))
    R = np.clip(L + rng.normal(0, 0.1, L.shape), 0, 1)
    kw = dict(channel_axis=-1, data_range=1.0, gaussian_weights=True, sigma=1.5, use_sample_covariance=False)
    lin = [structural_similarity(R[i], L[i], **kw) for i in range(2)]
    enc = [structural_similarity(_srgb(R[i]), _srgb(L[i]), **kw) for i in range(2)]
    np.testing.assert_allclose(ssim_per_view(R, L, rays="window", space="linear"), lin, atol=tol.float64)
    np.testing.assert_allclose(ssim_per_view(R, L, rays="window"), enc, atol=tol.float64)
    assert ssim(R, L, space="linear") == pytest.approx(np.mean(lin))   # equal counts per view


def test_constrained_rays_only():
    rng = np.random.default_rng(1)
    L = rng.uniform(0, 1, (1, 24, 32, 3))
    R = np.clip(L + rng.normal(0, 0.05, L.shape), 0, 1)
    w = np.zeros((1, 24, 32), bool)
    w[:, :, :16] = True                             # left half constrained
    R_bad = R.copy()
    R_bad[~w] = 1.0 - L[~w]                         # garbage on unconstrained rays
    s = ssim(R, L, weights=w)
    assert ssim(R_bad, L, weights=w) == pytest.approx(s)
    assert ssim(R_bad, L, rays="window") < s - 0.1
    smap, m = ssim_map(R, L, weights=w)
    assert m.sum() == (24 - 10) * (16 - 5)          # 5-pixel border dropped, right half unscored
    assert s == pytest.approx(smap[m].mean())
    # a view with no scored pixel is NaN per view
    w2 = np.ones((2, 24, 32), bool)
    w2[1] = False
    pv = ssim_per_view(np.concatenate([R, R]), np.concatenate([L, L]), weights=w2)
    assert np.isnan(pv[1]) and pv[0] == pytest.approx(ssim(R, L))


def test_single_view_ndim():
    rng = np.random.default_rng(2)
    L = rng.uniform(0, 1, (16, 16, 3))
    R = rng.uniform(0, 1, (16, 16, 3))
    assert ssim(R, L) == pytest.approx(ssim_per_view(R[None], L[None])[0])


def test_errors():
    L = np.full((1, 16, 16, 3), 0.5)
    bad = L.copy()
    bad[0, 0, 0, 0] = np.nan                        # even on an unconstrained ray: windows reach it
    w = np.ones((1, 16, 16), bool)
    w[0, 0, 0] = False
    with pytest.raises(ValueError, match="non-finite"):
        ssim(bad, L, weights=w)
    with pytest.raises(ValueError, match="non-finite"):
        ssim_per_view(L, bad)
    with pytest.raises(ValueError, match=r"at least 11×11 pixels.*got 8×16"):
        ssim(L[:, :, :8], L[:, :, :8])
    with pytest.raises(ValueError, match="space must be one of srgb, linear"):
        ssim(L, L, space="lab")
