"""Cross-check: an ideal polarizer stack against Mitsuba 3's polarized variant (normal incidence).

Mitsuba's ``retarder`` is wrong for oblique rays (mitsuba3 #1963) and it has no twisted media, so
only ideal ``polarizer`` stacks are compared, with an orthographic camera looking straight
through them at an unpolarized area light.
"""

import math

import numpy as np
import pytest

import lfsim  # noqa: F401  (selects libLLVM before Dr.Jit/Mitsuba load)
from lfsim.stack import LCDStack, SheetPolarizer, TNCell
from tolerances import tol

VARIANTS = ("llvm_ad_mono_polarized", "scalar_mono_polarized", "scalar_spectral_polarized")


@pytest.fixture(scope="module")
def mi():
    mitsuba = pytest.importorskip("mitsuba")
    for v in VARIANTS:
        if v in mitsuba.variants():
            mitsuba.set_variant(v)
            return mitsuba
    pytest.skip("no polarized Mitsuba variant installed")


def _render(mi, angles_deg):
    T = mi.ScalarTransform4f
    d = {"type": "scene", "integrator": {"type": "path", "max_depth": 8},
         "sensor": {"type": "orthographic",
                    "to_world": T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]) @ T().scale([0.2, 0.2, 1]),
                    "film": {"type": "hdrfilm", "width": 4, "height": 4, "rfilter": {"type": "box"}},
                    "sampler": {"type": "independent", "sample_count": 4}},
         "light": {"type": "rectangle", "to_world": T().translate([0, 0, -1]),
                   "emitter": {"type": "area", "radiance": {"type": "spectrum", "value": 1.0}}}}
    for i, a in enumerate(angles_deg):
        d[f"pol{i}"] = {"type": "rectangle", "to_world": T().translate([0, 0, 0.5 * i]),
                        "bsdf": {"type": "polarizer", "theta": {"type": "spectrum", "value": float(a)}}}
    img = np.asarray(mi.render(mi.load_dict(d), seed=1))
    return float(img[..., 0].mean())


@pytest.mark.parametrize("delta_deg", [0.0, 25.0, 60.0, 90.0])
def test_ideal_polarizer_pair_matches_mitsuba(mi, delta_deg):
    base = _render(mi, [])
    ours = LCDStack(rear_polarizer=SheetPolarizer.ideal(15.0), middle_polarizer=SheetPolarizer.ideal(15.0 + delta_deg),
                    rear_cell=TNCell(enabled=False), front_cell=TNCell(enabled=False)).single_panel([0.5], [0.0], [0.0])
    ratio = _render(mi, [15.0, 15.0 + delta_deg]) / base
    assert ratio == pytest.approx(float(ours[1, 0, 0]), abs=tol.mc_ratio)
    assert ratio == pytest.approx(0.5 * math.cos(math.radians(delta_deg)) ** 2, abs=tol.mc_ratio)


def test_three_ideal_polarizers_match_mitsuba(mi):
    """Crossed pair with a 45° polarizer between: ⅛ of the light (both models)."""
    base = _render(mi, [])
    ratio = _render(mi, [0.0, 45.0, 90.0]) / base
    # lfsim: rear | (no cell) | middle | (no cell) | front, through the front 4-vector dot product
    st = LCDStack(rear_polarizer=SheetPolarizer.ideal(0.0), middle_polarizer=SheetPolarizer.ideal(45.0),
                  front_polarizer=SheetPolarizer.ideal(90.0), rear_cell=TNCell(enabled=False),
                  front_cell=TNCell(enabled=False), levels=2, grid=3)
    rear, front = st.evaluate([1.0], [0.0], [0.0])
    ours = float(np.sum(rear[1, 0, 0] * front[1, 0, 0]))
    assert ratio == pytest.approx(0.125, abs=tol.mc_ratio)
    assert ours == pytest.approx(ratio, abs=tol.mc_ratio)
