import math

import numpy as np
import pytest

import lfsim
from lfsim import geometry as g
from lfsim.geometry import Display
from tolerances import tol


def test_prototype_numbers():
    d = Display.prototype()
    assert (d.width, d.height) == (1920, 1080)
    assert d.pitch_m == pytest.approx(0.0311e-2)
    assert d.spacing_m == pytest.approx(3.3e-2)
    w, h = d.size_m
    assert w == pytest.approx(0.597, abs=1e-3) and h == pytest.approx(0.336, abs=1e-3)
    # paper §3.3: free view cone of 0.7 cm at 75 cm
    assert d.free_cone_width(0.75) == pytest.approx(0.00707, abs=1e-4)


def test_crop_keeps_pitch_and_places_window():
    d = Display.prototype()
    c = d.crop(480, 270)
    assert c.pitch_m == d.pitch_m and c.spacing_m == d.spacing_m
    assert c.center_m == pytest.approx((0.0, 0.0))
    assert c.window_offset == (720, 405)
    # a corner crop: pixel centres coincide with the parent's
    k = d.crop(100, 50, offset=(0, 0))
    np.testing.assert_allclose(k.pixel_centers(), d.pixel_centers()[:50, :100], atol=tol.exact64)
    # nested crops compose
    kk = k.crop(10, 10, offset=(5, 7))
    np.testing.assert_allclose(kk.pixel_centers(), d.pixel_centers()[7:17, 5:15], atol=tol.exact64)
    assert kk.window_offset == (5, 7)


@pytest.mark.parametrize("args", [(2000, 10, None), (10, 10, (1915, 0)), (10, 10, (-1, 0))])
def test_crop_outside_panel_is_an_error(args):
    with pytest.raises(ValueError, match="outside|does not fit"):
        Display.prototype().crop(*args)


def test_pixel_coordinates_round_trip():
    d = Display.prototype().crop(64, 48, offset=(10, 20))
    p = d.pixel_centers()
    u, v = d.to_pixel(p[..., 0], p[..., 1])
    np.testing.assert_allclose(u, np.broadcast_to(np.arange(64)[None, :] + 0.5, u.shape), atol=tol.float64)
    np.testing.assert_allclose(v, np.broadcast_to(np.arange(48)[:, None] + 0.5, v.shape), atol=tol.float64)
    x, y = d.to_metres(u, v)
    np.testing.assert_allclose(x, p[..., 0], atol=1e-15)
    # row 0 is at the top: y decreases with the row index
    assert p[0, 0, 1] > p[-1, 0, 1]


def test_layer_affine_matches_ray_geometry():
    d = Display.prototype().crop(64, 48)
    eyes = np.array([[0.03, -0.02, 0.6], [-0.1, 0.05, 0.9]])
    aff = d.layer_affine(eyes)
    p = d.pixel_centers()
    for i, e in enumerate(eyes):
        for layer, z in (("front", d.front_z), ("rear", d.rear_z)):
            hit = p - (p - e) * z / e[2]                       # ray e → p meets plane z
            u, v = d.to_pixel(hit[..., 0], hit[..., 1])
            u0, v0 = d.to_pixel(p[..., 0], p[..., 1])
            np.testing.assert_allclose(u, aff[f"{layer}_a"][i] * u0 + aff[f"{layer}_bu"][i], atol=tol.float64)
            np.testing.assert_allclose(v, aff[f"{layer}_a"][i] * v0 + aff[f"{layer}_bv"][i], atol=tol.float64)


def test_inter_layer_shift_for_two_eyes():
    # DESIGN.md §2: relative shift between layers for eyes 6.5 cm apart is d·Δe/e_z = 9.2 px
    d = Display.prototype()
    aff = d.layer_affine(g.eyes_from_head([0, 0, 0.75]))
    shift = (aff["rear_bu"] - aff["front_bu"])  # at u = 0 the a-terms cancel between eyes
    rel = (shift[1] - shift[0]) + 0.0
    assert abs(rel) == pytest.approx(0.033 * 0.065 / 0.75 / 0.0311e-2, rel=1e-6)
    assert abs(rel) == pytest.approx(9.2, abs=0.05)


def test_eyes_and_cones():
    e = g.eyes_from_head([0.1, 0.0, 0.75], ipd_m=0.064)
    np.testing.assert_allclose(e, [[0.068, 0, 0.75], [0.132, 0, 0.75]])
    c = g.cone_points(e[0], 0.005, n=7)
    assert c.shape == (7, 3)
    np.testing.assert_allclose(np.linalg.norm(c[1:] - c[0], axis=1), 0.005)
    with pytest.raises(ValueError):
        g.eyes_from_head([0, 0, 0.75], ipd_m=-1)


@pytest.mark.parametrize("bad, msg", [([[0, 0, 0.0]], "behind"), ([[0, 0, -0.2]], "behind"),
                                      ([[0, 0]], "shape"), ([[np.nan, 0, 1]], "non-finite")])
def test_bad_eyes(bad, msg):
    with pytest.raises(ValueError, match=msg):
        g.check_eyes(bad)


def test_conventional_grid():
    e = g.conventional_eyes((30, 30), (40, 40), 0.75)
    assert e.shape == (1600, 3)
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 0.75)
    ang = np.degrees(np.arctan2(e[:, 0], e[:, 2]))
    assert ang.min() == pytest.approx(-15) and ang.max() == pytest.approx(15)
    assert e[0, 1] > e[-1, 1]   # top row first
    one = g.conventional_eyes(5, 8)
    assert one.shape == (8, 3) and np.all(one[:, 1] == 0)


def test_perceived_fov_measure():
    d = Display.prototype()
    # one centred eye at 75 cm: the display subtends 2·atan(29.85/75) horizontally
    h, v = g.perceived_fov_deg([[0, 0, 0.75]], d)
    assert h == pytest.approx(2 * math.degrees(math.atan(0.2986 / 0.75)), abs=0.05)
    # viewers far to both sides widen it
    h2, _ = g.perceived_fov_deg([[-0.6, 0, 0.5], [0.6, 0, 0.5]], d)
    assert h2 > 100


def test_perceived_fov_vertical_by_hand():
    # prototype panel: 1080 px × 0.311 mm = 33.588 cm tall, so the half height is 16.794 cm
    d = Display.prototype()
    half_h = 1080 * 0.000311 / 2
    _, v = g.perceived_fov_deg([[0, 0, 0.75]], d)
    assert v == pytest.approx(2 * math.degrees(math.atan(half_h / 0.75)), abs=tol.float64)
    # eyes above and below (y = ±20 cm at 60 cm): the most oblique rays reach the far edges
    h, v = g.perceived_fov_deg([[0.1, 0.2, 0.6], [0.1, -0.2, 0.6]], d)
    assert v == pytest.approx(2 * math.degrees(math.atan((0.2 + half_h) / 0.6)), abs=tol.float64)
    # horizontal from the horizontal edges only: both eyes at x = 10 cm, half width 29.856 cm
    half_w = 1920 * 0.000311 / 2
    expect_h = math.degrees(math.atan((0.1 + half_w) / 0.6) - math.atan((0.1 - half_w) / 0.6))
    assert h == pytest.approx(expect_h, abs=tol.float64)
    # moving the eyes sideways leaves the vertical FOV alone
    _, v_side = g.perceived_fov_deg([[0.5, 0.2, 0.6], [0.5, -0.2, 0.6]], d)
    assert v_side == pytest.approx(v, abs=tol.float64)


def test_display_dict_round_trip_and_errors():
    d = Display.prototype().crop(100, 60, offset=(3, 4))
    assert Display.from_dict(d.to_dict()) == d
    with pytest.raises(ValueError, match="unknown display field"):
        Display.from_dict({**d.to_dict(), "bogus": 1})
    with pytest.raises(ValueError, match="pitch_m"):
        Display(width=10, height=10, pitch_m=-1, spacing_m=0.03)


def test_crop_keyword_form_is_the_documented_api():
    """`Display.crop(width=, height=, offset=)` (issue 2's public API), offset = (col, row)."""
    d = Display.prototype()
    k = d.crop(width=320, height=200, offset=(16, 40))
    assert k == d.crop(320, 200, (16, 40))
    assert k.shape == (200, 320) and k.window_offset == (16, 40) and k.panel_size == (1920, 1080)
    np.testing.assert_allclose(k.pixel_centers(), d.pixel_centers()[40:240, 16:336], atol=tol.exact64)
    centred = d.crop(width=480, height=270)
    assert centred.window_offset == (720, 405) and centred.center_m == pytest.approx((0.0, 0.0))
    with pytest.raises(ValueError, match=r"offset \(col=1900, row=0\) lies outside"):
        d.crop(width=100, height=10, offset=(1900, 0))


def test_free_cone_width_formula():
    """pp·z/d, linear in z and inverse in d (paper §3.3)."""
    assert g.free_cone_width(0.0311e-2, 0.75, 3.3e-2) == pytest.approx(0.0311e-2 * 0.75 / 3.3e-2, rel=tol.exact64)
    assert g.free_cone_width(1e-3, 1.5, 0.02) == pytest.approx(2 * g.free_cone_width(1e-3, 0.75, 0.02))
    assert g.free_cone_width(1e-3, 1.0, 0.04) == pytest.approx(0.5 * g.free_cone_width(1e-3, 1.0, 0.02))


def test_eyes_from_head_yaw_and_cone_default():
    e = g.eyes_from_head([0.0, 0.1, 0.8], 0.06, yaw_deg=90.0)   # head turned toward +x: eyes along z
    np.testing.assert_allclose(e, [[0.0, 0.1, 0.77], [0.0, 0.1, 0.83]], atol=tol.exact64)
    c = g.cone_points([0.0, 0.0, 0.75], 0.0035)
    assert c.shape == (5, 3)
    np.testing.assert_allclose(c[0], [0, 0, 0.75])
    np.testing.assert_allclose(c[1:, 2], 0.75)                   # in the plane parallel to the display
    with pytest.raises(ValueError, match="behind the display"):
        g.eyes_from_head([0.0, 0.0, 0.01], 0.065, yaw_deg=90.0)


def test_eyes_nearer_than_one_layer_gap_are_refused():
    # prototype: d = 3.3 cm, front panel at z = 1.65 cm (DESIGN §1); the bound is z >= d
    disp = lfsim.Display.prototype()
    assert disp.spacing_m == pytest.approx(0.033)
    g.check_eyes([[0.0, 0.0, 0.033]], display=disp)                 # exactly one gap: accepted
    for z in (0.0165, 0.0329):                                       # at the front panel, just inside
        with pytest.raises(ValueError, match=r"eyes\[0\] .* from the front layer; eyes need z >= 3.30 cm"):
            g.check_eyes([[0.0, 0.0, z]], display=disp)
    g.check_eyes([[0.0, 0.0, 0.0165]])                               # without a display only z > 0
    with pytest.raises(ValueError, match="front layer"):
        disp.layer_affine([[0.0, 0.0, 0.02]])                        # every operator goes through here
