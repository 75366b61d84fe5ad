"""ΔE 2000: Sharma et al. (2005) test pairs, hand-computed cases, another library, errors."""

import numpy as np
import pytest

from lfsim.metrics import delta_e2000, delta_e2000_per_view, lab_from_linear_srgb
from lfsim.metrics.color_difference import delta_e2000_map
from tolerances import tol

# Sharma, Wu, Dalal (2005), Table 1: (L1, a1, b1), (L2, a2, b2), ΔE00 — pairs 1, 2, 7, 17
SHARMA = [
    ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
    ((50.0, 3.1571, -77.2803), (50.0, 0.0, -82.7485), 2.8615),
    ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
    ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
]

# sRGB primaries → XYZ for D65 (IEC 61966-2-1, derived, 4 decimals would do): used to invert Lab
M = np.array([[0.4123908, 0.35758434, 0.18048079],
              [0.21263901, 0.71516868, 0.07219232],
              [0.01933082, 0.11919478, 0.95053215]])
WHITE = M.sum(axis=1)                               # D65, Y = 1


def _lab_to_linear_srgb(lab):
    """CIE Lab (D65, Y_n = 1) → linear sRGB, written out by hand (inverse of CIE 15 formulas)."""
    lab = np.asarray(lab, dtype=float)
    fy = (lab[..., 0] + 16) / 116
    fx, fz = fy + lab[..., 1] / 500, fy - lab[..., 2] / 200
    d = 6 / 29

    def finv(t):
        return np.where(t > d, t ** 3, 3 * d * d * (t - 4 / 29))
    xyz = np.stack([finv(fx), finv(fy), finv(fz)], axis=-1) * WHITE
    return xyz @ np.linalg.inv(M).T


def test_lab_of_white_black_grey():
    np.testing.assert_allclose(lab_from_linear_srgb([1.0, 1.0, 1.0]), [100, 0, 0], atol=tol.float64)
    np.testing.assert_allclose(lab_from_linear_srgb([0.0, 0.0, 0.0]), [0, 0, 0], atol=tol.float64)
    # grey Y = 0.18: L* = 116·0.18^(1/3) − 16
    np.testing.assert_allclose(lab_from_linear_srgb([0.18] * 3), [116 * 0.18 ** (1 / 3) - 16, 0, 0], atol=1e-6)


def test_sharma_pairs():
    lab1 = np.array([p[0] for p in SHARMA])
    lab2 = np.array([p[1] for p in SHARMA])
    R, L = _lab_to_linear_srgb(lab1), _lab_to_linear_srgb(lab2)
    np.testing.assert_allclose(lab_from_linear_srgb(R), lab1, atol=1e-6)       # round trip
    de, m = delta_e2000_map(R[None, None], L[None, None], clip=False)           # out of gamut: no clip
    np.testing.assert_allclose(de[0, 0], [p[2] for p in SHARMA], atol=1e-4)
    assert m.all()


def test_white_black_mean_and_p95():
    # ΔE00(L*=100, L*=0, neutral) = 100: S_L = 1 at L̄' = 50, no chroma terms
    L = np.ones((1, 10, 10, 3))
    R = L.copy()
    R[0, 0, :5] = 0.0                               # 5 of 100 rays black
    mean, p95 = delta_e2000(R, L)
    assert mean == pytest.approx(5.0, abs=1e-6)
    assert p95 == pytest.approx(5.0, abs=1e-6)      # 95th percentile between sorted[94] = 0 and [95] = 100
    assert delta_e2000(L, L) == (0.0, 0.0)
    # β and clipping: R/β = 2 is display white
    assert delta_e2000(0.5 * L, L, beta=0.5) == pytest.approx((0.0, 0.0), abs=tol.float64)
    assert delta_e2000(2.0 * L, L) == pytest.approx((0.0, 0.0), abs=tol.float64)


def test_constrained_rays_and_per_view():
    L = np.ones((2, 4, 4, 3)) * 0.5
    R = L.copy()
    R[1] = 0.0
    R[0, 0] = np.nan                                # unconstrained garbage is never looked at
    w = np.ones((2, 4, 4), bool)
    w[0, 0] = False
    mean, p95 = delta_e2000_per_view(R, L, weights=w)
    L_half = 116 * 0.5 ** (1 / 3) - 16              # grey 0.5 vs black: ΔL* only
    s_l = 1 + 0.015 * (L_half / 2 - 50) ** 2 / np.sqrt(20 + (L_half / 2 - 50) ** 2)
    np.testing.assert_allclose(mean, [0.0, L_half / s_l], atol=1e-6)
    np.testing.assert_allclose(p95, [0.0, L_half / s_l], atol=1e-6)
    pooled, _ = delta_e2000(R, L, weights=w)
    assert pooled == pytest.approx(16 * L_half / s_l / 28, abs=1e-6)           # 12 + 16 rays
    with pytest.raises(ValueError, match="non-finite"):
        delta_e2000(R, L, weights=w, rays="window")


def test_random_against_scikit_image():
    from skimage.color import deltaE_ciede2000, rgb2lab

    rng = np.random.default_rng(0)
    L = rng.uniform(0, 1, (2, 5, 6, 3))
    R = np.clip(L + rng.normal(0, 0.05, L.shape), 0, 1)

    def enc(x):
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    ref = deltaE_ciede2000(rgb2lab(enc(R), channel_axis=-1), rgb2lab(enc(L), channel_axis=-1), channel_axis=-1)
    de, _ = delta_e2000_map(R, L)
    np.testing.assert_allclose(de, ref, atol=0.02)  # scikit-image rounds the sRGB matrix differently
    mean_v, p95_v = delta_e2000_per_view(R, L)
    np.testing.assert_allclose(mean_v, ref.reshape(2, -1).mean(axis=1), atol=0.01)
    np.testing.assert_allclose(p95_v, np.percentile(ref.reshape(2, -1), 95, axis=1), atol=0.02)


def test_single_view_and_errors():
    rng = np.random.default_rng(1)
    L = rng.uniform(0, 1, (3, 4, 3))
    R = rng.uniform(0, 1, (3, 4, 3))
    assert delta_e2000(R, L) == pytest.approx(delta_e2000(R[None], L[None]))
    with pytest.raises(ValueError, match="non-finite"):
        delta_e2000(R, L * np.nan)
    with pytest.raises(ValueError, match="non-finite"):
        lab_from_linear_srgb([np.nan, 0, 0])
    with pytest.raises(ValueError, match="no constrained rays"):
        delta_e2000(R, L, weights=np.zeros((3, 4), bool))
    with pytest.raises(ValueError, match="last axis must hold RGB"):
        lab_from_linear_srgb(np.zeros((2, 2)))
