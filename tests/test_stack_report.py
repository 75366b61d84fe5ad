"""``rung_report`` scores against hand-computed values (β matters; the reference rung is itself)."""

import math

import numpy as np
import pytest

import lfsim
from lfsim.stack import rung_report
from tolerances import tol


def test_rung_report_divides_by_beta():
    # front = rear = 0.5 everywhere: the ideal stack shows 0.25 on every constrained ray. With
    # β = 0.5 the display means 0.25/β = 0.5; targets 0.51 are off by 0.01 → MSE 1e-4 → 40 dB.
    disp = lfsim.Display.prototype().crop(24, 16)
    eyes = lfsim.eyes_from_head([0.0, 0.0, 0.75])
    half = np.full((2, 16, 24, 3), 0.5, np.float32)
    targets = np.full((2, 16, 24, 3), 0.51, np.float32)
    rep = rung_report((half, half), eyes, disp, targets=targets, beta=0.5, rungs=("ideal",), reference="ideal")
    r = rep["rungs"]["ideal"]
    assert rep["beta"] == 0.5 and rep["reference"] == "ideal"
    assert r["mean_brightness"] == pytest.approx(0.25, abs=tol.f32_abs)
    np.testing.assert_allclose(r["psnr_target_db"], [40.0, 40.0], atol=tol.db_f32)
    assert r["psnr_vs_reference_db"] is None
    # β = 0.25 shows 1.0 against 0.51: 20·log10(1/0.49)
    rep = rung_report((half, half), eyes, disp, targets=targets, beta=0.25, rungs=("ideal",), reference="ideal")
    np.testing.assert_allclose(rep["rungs"]["ideal"]["psnr_target_db"], -20 * math.log10(0.49), atol=tol.db_f32)
