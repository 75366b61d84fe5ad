"""End-to-end quality: a three-depth scene seen by two tracked eyes (DESIGN.md §5, Fig. 6(a))."""

import numpy as np

import lfsim
from lfsim.factorization import factorize, reconstruct
from lfsim.synthetic import planes_views
from tolerances import tol


def test_two_eyes_three_depths_rank4_above_30db():
    """Native-pitch 128×96 crop, eyes at 75 cm, planes at −15, 0, +10 cm with hard edges.

    Rank 4 reaches > 30 dB in 100 iterations at the paper's brightness (β_paper = 0.5 → lfsim
    β = 0.125); rank 1 cannot (the scene is not a single product of two layers), which shows
    the threshold is discriminating.
    """
    d = lfsim.Display.prototype().crop(128, 96)
    eyes = lfsim.eyes_from_head([0.0, 0.0, 0.75])
    views = planes_views(eyes, d, depths_m=(-0.15, 0.0, 0.10), seed=0, edges=True)
    beta = lfsim.beta_from_paper(0.5, 4)
    w = lfsim.tracked_weights(eyes, d)
    res4 = factorize(views, eyes, d, rank=4, beta=beta, iterations=100)
    p4 = lfsim.psnr(reconstruct(res4.masks, eyes), views, beta=beta, weights=w)
    assert p4 > 30.0
    assert abs(p4 - res4.history[-1]["psnr_db"]) < tol.db_history
    res1 = factorize(views, eyes, d, rank=1, beta=beta, iterations=100)
    p1 = lfsim.psnr(reconstruct(res1.masks, eyes), views, beta=beta, weights=w)
    assert p1 < 30.0 < p4
    assert np.all(np.diff([h["psnr_db"] for h in res4.history[-20:]]) > -0.05)
