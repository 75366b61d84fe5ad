import numpy as np
import pytest

import lfsim
from lfsim.synthetic import TexturedPlane, default_planes, planes_views, raycast_planes
from tolerances import tol


def test_plane_on_reference_plane_has_no_parallax(small_display):
    # A plane at z = 0 looks identical from every eye (the target grid is the reference plane).
    eyes = np.array([[-0.1, 0.02, 0.6], [0.0, 0.0, 0.75], [0.2, -0.05, 1.0]])
    v = planes_views(eyes, small_display, depths_m=(0.0,))
    np.testing.assert_allclose(v[0], v[1], atol=tol.f32_abs)
    np.testing.assert_allclose(v[0], v[2], atol=tol.f32_abs)


def test_parallax_matches_geometry(small_display):
    # A patch at depth z, seen from eyes Δx apart, moves by −Δx·z/(e_z − z) on the reference plane
    # (against the eye for z > 0, with it for z < 0).
    d = small_display
    z = 0.05
    r = np.arange(24) - 11.5
    blob = np.exp(-(r[:, None] ** 2 + r[None, :] ** 2) / (2 * 3.0 ** 2))[..., None].repeat(3, -1)
    plane = TexturedPlane(z, (0.0, 0.0), (24 * d.pitch_m, 24 * d.pitch_m), blob, texel_m=d.pitch_m)
    e = np.array([[0.0, 0, 0.75], [0.03, 0, 0.75]])
    v = raycast_planes([plane], e, d)[..., 0]
    cols = [np.sum(v[i].sum(0) * (np.arange(d.width) + 0.5)) / v[i].sum() for i in range(2)]
    expected_px = -0.03 * z / (0.75 - z) / d.pitch_m
    assert cols[1] - cols[0] == pytest.approx(expected_px, abs=0.02)


def test_occlusion_nearest_plane_wins(small_display):
    planes = default_planes(small_display, (-0.02, 0.01), seed=3)
    v = raycast_planes(planes, [[0, 0, 0.75]], small_display)
    front_only = raycast_planes(planes[1:], [[0, 0, 0.75]], small_display)
    covered = front_only[0].sum(-1) > 0
    assert covered.any() and (~covered).any()
    np.testing.assert_allclose(v[0][covered], front_only[0][covered])


def test_values_in_range_and_deterministic(small_display, two_eyes):
    a = planes_views(two_eyes, small_display, seed=5)
    b = planes_views(two_eyes, small_display, seed=5)
    np.testing.assert_array_equal(a, b)
    assert a.dtype == np.float32 and 0 < a.min() and a.max() < 1
    assert not np.array_equal(a, planes_views(two_eyes, small_display, seed=6))


def test_plane_behind_eye_is_an_error(small_display):
    with pytest.raises(ValueError, match="not in front"):
        planes_views([[0, 0, 0.01]], small_display, depths_m=(0.02,))
