"""PSNR on sRGB-encoded values, rays="constrained"|"window", against hand-computed values."""

import numpy as np
import pytest

from lfsim.metrics import mse, psnr, psnr_per_view, psnr_srgb, psnr_srgb_per_view, srgb_encode
from tolerances import tol


def _srgb(x):
    """IEC 61966-2-1 encoding written out by hand (for the test only)."""
    x = np.asarray(x, dtype=float)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def test_srgb_encode_values():
    assert srgb_encode(0.5) == pytest.approx(0.7353569830524495, abs=tol.float64)   # 1.055·0.5^(1/2.4) − 0.055
    assert srgb_encode(0.001) == pytest.approx(0.01292, abs=tol.exact64)           # linear segment, 12.92·x
    assert srgb_encode(0.0) == 0.0 and srgb_encode(1.0) == pytest.approx(1.0)
    assert srgb_encode(-0.2) == 0.0 and srgb_encode(3.0) == pytest.approx(1.0)  # clipped to [0, 1]


def test_srgb_encode_ndim_and_nan():
    x = np.random.default_rng(0).uniform(0, 1, (2, 3, 4, 3))
    np.testing.assert_allclose(srgb_encode(x), _srgb(x), atol=tol.exact64)
    np.testing.assert_allclose(srgb_encode(x[0, 0, 0]), _srgb(x[0, 0, 0]), atol=tol.exact64)
    with pytest.raises(ValueError, match="non-finite"):
        srgb_encode(np.array([0.2, np.nan]))


def test_psnr_srgb_uniform_pair():
    L = np.full((2, 4, 5, 3), 0.5)
    R = 0.5 * np.full_like(L, 0.25)                 # R/β = 0.25 with β = 0.5
    d = _srgb(0.5) - _srgb(0.25)                    # 0.7354 − 0.5371
    assert psnr_srgb(R, L, beta=0.5) == pytest.approx(-20 * np.log10(d), abs=tol.float64)
    np.testing.assert_allclose(psnr_srgb_per_view(R, L, beta=0.5), [-20 * np.log10(d)] * 2, atol=tol.float64)
    assert psnr_srgb(L, L) == np.inf
    # above white is clipped: R/β = 1.5 scores as 1.0
    assert psnr_srgb(np.full_like(L, 1.5), L) == pytest.approx(-20 * np.log10(1 - _srgb(0.5)), abs=tol.float64)
    # dark scenes: the same linear error costs more after encoding
    Ld = np.full((1, 4, 4, 3), 0.05)
    assert psnr_srgb(Ld + 0.01, Ld) < psnr(Ld + 0.01, Ld)


def test_psnr_srgb_random_against_formula_and_mask():
    rng = np.random.default_rng(1)
    L = rng.uniform(0, 1, (3, 6, 7, 3))
    R = np.clip(L + rng.normal(0, 0.05, L.shape), 0, 1)
    w = rng.uniform(size=(3, 6, 7)) < 0.6
    R_bad = R.copy()
    R_bad[~w] = np.nan                              # unconstrained rays are never looked at
    sq = (_srgb(R) - _srgb(L)) ** 2
    exp = 10 * np.log10(1 / sq[w].mean())
    assert psnr_srgb(R_bad, L, weights=w) == pytest.approx(exp, abs=tol.float64)
    exp_v = [10 * np.log10(1 / sq[i][w[i]].mean()) for i in range(3)]
    np.testing.assert_allclose(psnr_srgb_per_view(R_bad, L, weights=w), exp_v, atol=tol.float64)


def test_rays_window_scores_every_ray():
    L = np.full((1, 4, 4, 3), 0.5)
    R = L.copy()
    R[0, 0] += 0.1                                  # error on the first row only
    w = np.ones((1, 4, 4), bool)
    w[0, 0] = False                                 # ... which is unconstrained
    assert psnr(R, L, weights=w) == np.inf
    assert mse(R, L, weights=w, rays="window") == pytest.approx(0.01 / 4)  # 4 of 16 rays off by 0.1
    assert psnr_per_view(R, L, weights=w, rays="window")[0] == pytest.approx(10 * np.log10(400))
    assert psnr_srgb(R, L, weights=w, rays="window") < np.inf
    with pytest.raises(ValueError, match="rays must be one of constrained, window"):
        psnr(R, L, rays="all")


def test_psnr_srgb_single_view_and_nan():
    rng = np.random.default_rng(2)
    L = rng.uniform(0, 1, (5, 6, 3))
    R = rng.uniform(0, 1, (5, 6, 3))
    assert psnr_srgb(R, L) == pytest.approx(psnr_srgb(R[None], L[None]))
    with pytest.raises(ValueError, match="non-finite"):
        psnr_srgb(R * np.nan, L)
    with pytest.raises(ValueError, match="non-finite"):
        psnr_srgb_per_view(R, L * np.nan)
    with pytest.raises(ValueError, match="no constrained rays"):
        psnr_srgb(R, L, weights=np.zeros((5, 6), bool))
