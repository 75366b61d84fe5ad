"""Target noise PSNR and the noise-corrected PSNR estimator on analytic scenes with known noise."""

import numpy as np
import pytest

import lfsim
from lfsim.factorization import factorize, reconstruct
from lfsim.metrics import (noise_corrected_psnr, psnr, recorded_noise_psnr_db, target_noise_psnr_db,
                           target_noise_psnr_db_per_view)
from lfsim.synthetic import planes_views

SIGMA = 10 ** (-30 / 20)                            # 30 dB per-ray noise (peak 1)


@pytest.fixture(scope="module")
def scene():
    d = lfsim.Display.prototype().crop(48, 32)
    eyes = lfsim.eyes_from_head([0.0, 0.0, 0.75])
    L = planes_views(eyes, d, depths_m=(-0.15, 0.0, 0.10), seed=0).astype(np.float64)
    rng = np.random.default_rng(1)
    A = L + rng.normal(0, SIGMA, L.shape)           # factorization input
    B = L + rng.normal(0, SIGMA, L.shape)           # independent render (own seeds)
    return d, eyes, L, A, B


def test_corrected_psnr_matches_clean_after_factorizing_noisy_targets(scene):
    d, eyes, L, A, B = scene
    beta = lfsim.beta_from_paper(0.5, 4)
    w = lfsim.tracked_weights(eyes, d)
    res = factorize(A.astype(np.float32), eyes, d, rank=4, beta=beta, iterations=60)
    R = reconstruct(res.masks, eyes)
    clean = psnr(R, L, beta=beta, weights=w)
    naive = psnr(R, A, beta=beta, weights=w)
    # the naive score against the factorization's own noisy input is biased upward
    assert naive > clean + 5.0
    est = noise_corrected_psnr(R, A, B, beta=beta, weights=w)
    assert abs(est.psnr_db - clean) < 0.5
    assert est.naive_psnr_db < clean - 1.0          # against B, uncorrected: biased down by σ_B²
    assert 0 < est.se_db < 0.5
    assert est.noise_var_b == pytest.approx(SIGMA ** 2, rel=0.1)
    assert est.target_noise_psnr_db == pytest.approx(30.0, abs=0.3)
    assert est.n_rays == int(w.masks.sum())
    np.testing.assert_allclose(est.psnr_db_per_view, lfsim.psnr_per_view(R, L, beta=beta, weights=w), atol=0.7)
    d_ = est.to_dict()
    assert d_["n_rays"] == est.n_rays and len(d_["psnr_db_per_view"]) == 2


def test_estimator_unbiased_and_standard_error_calibrated():
    """A display error of known MSE (constant 0.02 offset → 33.98 dB) seen through noisy A, B.

    Over 40 noise draws the mean estimate is the clean MSE and the reported standard error
    matches the spread of the estimates.
    """
    L = planes_views(lfsim.eyes_from_head([0.0, 0.0, 0.75]), lfsim.Display.prototype().crop(32, 24), seed=2)
    rng = np.random.default_rng(5)
    est, se = [], []
    for _ in range(40):
        A = L + rng.normal(0, SIGMA, L.shape)
        B = L + rng.normal(0, SIGMA, L.shape)
        R = A + 0.02                                # reproduces A's noise exactly, plus the offset
        r = noise_corrected_psnr(R, A, B)
        est.append(r.mse)
        se.append(r.mse_se)
    est = np.array(est)
    # truth: E[(R − L)²] = 0.02² + σ² (R carries A's noise, which the clean reference lacks)
    truth = 0.02 ** 2 + SIGMA ** 2
    assert abs(est.mean() - truth) < 3 * est.std() / np.sqrt(len(est))
    assert 0.6 < np.mean(se) / est.std() < 1.6


def test_target_noise_psnr_equal_and_unequal_spp(scene):
    _, _, L, A, B = scene
    assert target_noise_psnr_db(A, B) == pytest.approx(30.0, abs=0.2)
    np.testing.assert_allclose(target_noise_psnr_db_per_view(A, B), [30.0, 30.0], atol=0.3)
    # B with a quarter of A's samples: σ_B = 2 σ_A; A's own noise is still 30 dB
    rng = np.random.default_rng(7)
    B4 = L + rng.normal(0, 2 * SIGMA, L.shape)
    assert target_noise_psnr_db(A, B4, spp=(512, 128)) == pytest.approx(30.0, abs=0.2)
    assert target_noise_psnr_db(A, B4) < 27.0       # the equal-noise assumption would be wrong here
    # the corrected estimator with unequal sample counts: R = L + 0.01 against noisy B4
    r = noise_corrected_psnr(L + 0.01, A, B4, spp=(512, 128))
    assert r.psnr_db == pytest.approx(40.0, abs=0.5)
    assert target_noise_psnr_db(L, L) == np.inf


def test_single_view_ndim_and_masks(scene):
    _, _, L, A, B = scene
    assert target_noise_psnr_db(A[0], B[0]) == pytest.approx(target_noise_psnr_db_per_view(A, B)[0])
    r1 = noise_corrected_psnr(L[0] + 0.01, A[0], B[0])
    # one view, error 10× below the noise: within three standard errors
    assert abs(r1.psnr_db - 40.0) < 3 * r1.se_db and r1.n_rays == 32 * 48
    w = np.zeros(L.shape[:3], bool)
    w[:, :16] = True
    r = noise_corrected_psnr(L + 0.01, A, B, weights=w)
    assert r.n_rays == 2 * 16 * 48
    assert noise_corrected_psnr(L + 0.01, A, B, weights=w, rays="window").n_rays == 2 * 32 * 48


def test_nan_and_bad_arguments(scene):
    _, _, L, A, B = scene
    Bn = B.copy()
    Bn[0, 3, 4, 1] = np.nan
    with pytest.raises(ValueError, match="independent views contain non-finite"):
        noise_corrected_psnr(L, A, Bn)
    with pytest.raises(ValueError, match="independent views contain non-finite"):
        target_noise_psnr_db(A, Bn)
    with pytest.raises(ValueError, match="target views contain non-finite"):
        target_noise_psnr_db_per_view(Bn, A)
    with pytest.raises(ValueError, match="perceived views contain non-finite"):
        noise_corrected_psnr(L * np.nan, A, B)
    with pytest.raises(ValueError, match="independent render .* differ in shape"):
        noise_corrected_psnr(L, A, B[:1])
    with pytest.raises(ValueError, match="spp must be two positive sample counts"):
        target_noise_psnr_db(A, B, spp=(0, 4))
    with pytest.raises(ValueError, match="block must be a positive integer"):
        noise_corrected_psnr(L, A, B, block=0)


def test_recorded_noise_from_views_meta(tmp_path):
    rec = {"views": [{"eye_m": [0, 0, 0.75], "noise_psnr_db": 41.25}, {"eye_m": [0.06, 0, 0.75], "noise_psnr_db": None}]}
    np.testing.assert_array_equal(recorded_noise_psnr_db(rec), [41.25, np.inf])
    np.testing.assert_array_equal(recorded_noise_psnr_db({"meta": {"render": rec}}), [41.25, np.inf])
    with pytest.raises(ValueError, match="no render noise record"):
        recorded_noise_psnr_db({"eyes_m": [[0, 0, 0.75]]})
    with pytest.raises(ValueError, match="noise_psnr_db is NaN"):
        recorded_noise_psnr_db({"views": [{"noise_psnr_db": float("nan")}]})
    # from a views file: the record lfsim render writes, and a file without one (named)
    d = lfsim.Display.prototype().crop(8, 6)
    eyes = lfsim.eyes_from_head([0.0, 0.0, 0.75])
    views = np.full((2, 6, 8, 3), 0.5, np.float32)
    p = lfsim.save_views(tmp_path / "v.exr", views, eyes, d, meta={"render": rec})
    np.testing.assert_array_equal(recorded_noise_psnr_db(p), [41.25, np.inf])
    q = lfsim.save_views(tmp_path / "plain.exr", views, eyes, d)
    with pytest.raises(ValueError, match=r"plain\.exr: no render noise record"):
        recorded_noise_psnr_db(q)
