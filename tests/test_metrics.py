"""PSNR / MSE over constrained rays with the β convention."""

import numpy as np
import pytest

from lfsim.metrics import mse, mse_per_view, psnr, psnr_per_view
from tolerances import tol


def test_psnr_value():
    L = np.full((2, 4, 5, 3), 0.5)
    R = 0.25 * (L + 0.01)                                   # R/β − L = 0.01 with β = 0.25
    assert mse(R, L, beta=0.25) == pytest.approx(1e-4)
    assert psnr(R, L, beta=0.25) == pytest.approx(40.0)
    assert psnr(R, L, beta=0.25, peak=2.0) == pytest.approx(40.0 + 20 * np.log10(2))
    assert psnr(L, L) == np.inf


def test_weights_and_per_view():
    rng = np.random.default_rng(0)
    L = rng.uniform(0, 1, (3, 6, 7, 3))
    R = L.copy()
    R[1] += 0.1
    R[2, :2] = 99.0                                         # garbage on unconstrained rays
    w = np.ones((3, 6, 7), bool)
    w[2, :2] = False
    pv = mse_per_view(R, L, weights=w)
    np.testing.assert_allclose(pv, [0.0, 0.01, 0.0], atol=tol.exact64)
    n = 3 * w.sum(axis=(1, 2))
    assert mse(R, L, weights=w) == pytest.approx((pv * n).sum() / n.sum())
    assert psnr_per_view(R, L, weights=w)[1] == pytest.approx(20.0)


def test_per_ray_beta():
    L = np.full((1, 2, 2, 3), 0.4)
    beta = np.array([[[0.5, 0.25], [1.0, 0.1]]])
    R = beta[..., None] * L                                 # exact at every ray's own β
    assert mse(R, L, beta=beta) < 1e-30
    assert mse(R, L, beta=0.5) > 0.0


def test_single_view_and_errors():
    L = np.ones((4, 4, 3)) * 0.3
    assert psnr(L * 0.5, L, beta=0.5) == np.inf
    with pytest.raises(ValueError, match="differ in shape"):
        psnr(L, L[:2])
    with pytest.raises(ValueError, match="beta must be positive"):
        psnr(L, L, beta=0.0)
    with pytest.raises(ValueError, match="weights must be"):
        psnr(L, L, weights=np.ones((3, 3), bool))
    with pytest.raises(ValueError, match="non-finite"):
        psnr(L * np.nan, L)
    with pytest.raises(ValueError, match="no constrained rays"):
        mse(L, L, weights=np.zeros((4, 4), bool))


def test_quality_report_counts_and_coverage():
    from lfsim.metrics import quality_report

    L = np.full((2, 16, 16, 3), 0.5)
    R = L.copy()
    R[1] = 0.25                                             # view 1 uniformly darker
    R[:, 0] = 99.0                                          # garbage on the unconstrained first row
    w = np.ones((2, 16, 16), bool)
    w[:, 0] = False
    rep = quality_report(R, L, weights=w)
    assert rep["rays"] == "constrained"
    assert rep["n_rays"] == 2 * 15 * 16 and rep["n_rays_per_view"] == [240, 240]
    assert rep["psnr_db_per_view"][0] is None               # perfect view: +inf → None
    assert rep["psnr_db_per_view"][1] == pytest.approx(-20 * np.log10(0.25))
    assert rep["psnr_db"] == pytest.approx(-20 * np.log10(0.25) + 10 * np.log10(2))
    assert rep["ssim_per_view"][0] == pytest.approx(1.0)
    assert rep["delta_e2000_mean_per_view"][0] == 0.0 and rep["delta_e2000_p95_per_view"][1] > 5.0
    win = quality_report(R, L, weights=w, rays="window")
    assert win["n_rays"] == 2 * 256 and win["psnr_db"] < 0.0   # the edge garbage now counts
    tiny = quality_report(R[:, :8, :8], L[:, :8, :8])
    assert tiny["ssim"] is None and tiny["ssim_per_view"] == [None, None]
    with pytest.raises(ValueError, match="non-finite"):
        quality_report(R * np.nan, L)
