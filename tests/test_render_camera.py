"""The view camera: pixel grid on z = 0, parallax off it, textured plane vs an analytic ray-cast."""

import math

import lfsim
import numpy as np
import pytest

from lfsim.render import (project_to_pixel, raycast_textured_plane, render_views, view_camera,
                          bilinear_lookup)
from tolerances import tol

PP = 0.0311e-2



def marker_scene(tmp_path, x, y, z, radius):
    """An emissive disk facing the viewer (radius metres) on black: the point marker."""
    p = tmp_path / f"marker_{x}_{y}_{z}.xml"
    p.write_text(f"""<scene version="3.0.0">
      <default name="depth_offset_m" value="0.0"/>
      <shape type="disk">
        <transform name="to_world"><scale value="{radius!r}"/>
          <translate x="{x!r}" y="{y!r}" z="{z!r}"/><translate z="$depth_offset_m"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="1"/></emitter>
      </shape></scene>""")
    return p


def centroid(img):
    """Continuous pixel coordinates (u, v) of the image's centroid (pixel centres at +0.5)."""
    w = img.sum(-1)
    rows, cols = np.mgrid[0:w.shape[0], 0:w.shape[1]]
    s = w.sum()
    return float(((cols + 0.5) * w).sum() / s), float(((rows + 0.5) * w).sum() / s)


EYES = np.array([[0.0, 0.0, 0.75], [0.0325, 0.0, 0.75], [-0.21, 0.07, 0.55],
                 [0.35, -0.12, 0.9], [0.05, 0.18, 0.40]])


def test_view_camera_parameters():
    d = lfsim.Display.prototype()
    cam = view_camera([0.0, 0.0, 0.75], d)
    assert cam["fov_x_deg"] == pytest.approx(2 * math.degrees(math.atan(0.5 * 1920 * PP / 0.75)))
    assert cam["principal_point"] == [0.0, 0.0]
    w = d.crop(64, 48, (0, 0))                       # top-left corner window
    cam = view_camera([0.1, 0.05, 0.6], w)
    cx, cy = w.center_m
    assert cam["principal_point"][0] == pytest.approx((cx - 0.1) / (64 * PP))
    assert cam["principal_point"][1] == pytest.approx(-(cy - 0.05) / (48 * PP))
    with pytest.raises(ValueError, match="behind the display"):
        view_camera([0.0, 0.0, -0.1], d)


def test_project_to_pixel_on_reference_plane_is_eye_independent(small_display):
    pts = small_display.pixel_centers()[[3, 10, 40], [5, 30, 60]]          # (3, 3) on z = 0
    for e in EYES:
        uv = project_to_pixel(pts, e, small_display)
        np.testing.assert_allclose(uv, [[5.5, 3.5], [30.5, 10.5], [60.5, 40.5]], atol=tol.float64)


@pytest.mark.parametrize("offset", [None, (700, 200)])
def test_marker_on_reference_plane_lands_on_same_pixel_from_every_eye(variant, tmp_path, offset):
    d = lfsim.Display.prototype().crop(64, 48, offset)
    row, col = 13, 41
    x, y, _ = d.pixel_centers()[row, col]
    scene = marker_scene(tmp_path, float(x), float(y), 0.0, 0.3 * PP)        # well inside one pixel
    views = render_views(scene, EYES, d, spp=64, cache=False, variant=variant)
    for i, img in enumerate(views):
        w = img.sum(-1)
        assert np.unravel_index(np.argmax(w), w.shape) == (row, col), f"eye {EYES[i]}"
        assert w[row, col] / w.sum() > 0.999, f"eye {EYES[i]}: energy leaks out of the pixel"
    # the pixel's value is the disk's area fraction of the pixel (radiance 1, box filter of one
    # pixel); binomial sampling error at 2048 spp: σ ≈ 0.01, tolerance ≈ 3σ
    img = render_views(scene, EYES[2:3], d, spp=2048, cache=False, variant=variant)[0]
    assert img[row, col, 0] == pytest.approx(math.pi * 0.3 ** 2, abs=0.03)


@pytest.mark.parametrize("z,offset", [(-0.12, None), (-0.03, None), (0.0, None), (0.04, None), (0.10, None),
                                      (-0.08, (1700, 60)), (0.0, (1700, 60)), (0.05, (30, 1000))])
def test_marker_at_depth_shows_predicted_parallax(variant, tmp_path, z, offset):
    """Centroids to 0.05 px: at z = 0 the sub-pixel position itself (pixel centres on pixel
    centres, for centred and corner windows, i.e. large principal-point offsets), and off it
    the parallax the geometry predicts."""
    d = lfsim.Display.prototype().crop(64, 48, offset)
    eyes = np.array([[-0.0325, 0.0, 0.75], [0.0325, 0.0, 0.75], [0.0, 0.02, 0.6], [0.03, -0.04, 0.7]])
    # for a corner window the eyes stay 20 % of the way toward the panel centre: the marker
    # stays in view while the frustum is strongly off-axis
    eyes[:, :2] += 0.8 * np.asarray(d.center_m)
    # a marker whose projections centre on the window (plus a sub-pixel offset), radius 1.2 px:
    # the box-filtered image's centroid is the centroid of the projected disk (a disk parallel
    # to the display projects to a disk); mean over eyes of e + (m − e)t = target, solved for m
    t_all = eyes[:, 2] / (eyes[:, 2] - z)
    target = np.asarray(d.center_m) + [0.0007, -0.0004]
    mxy = (target - np.mean(eyes[:, :2] * (1 - t_all[:, None]), axis=0)) / t_all.mean()
    m = np.array([mxy[0], mxy[1], z])
    scene = marker_scene(tmp_path, float(m[0]), float(m[1]), z, 1.2 * PP)
    # 256 spp: the centroid's Monte Carlo error (≈ 10 partly covered edge pixels of σ ≈ 0.03)
    # is ≈ 0.016 px, a third of the 0.05 px tolerance
    views = render_views(scene, eyes, d, spp=256, cache=False, variant=variant)
    for e, img in zip(eyes, views):
        t = e[2] / (e[2] - z)                                  # ray e → m meets z = 0 at e + (m − e)t
        px, py = e[0] + (m[0] - e[0]) * t, e[1] + (m[1] - e[1]) * t
        u_pred = (px - d.center_m[0]) / PP + d.width / 2
        v_pred = -(py - d.center_m[1]) / PP + d.height / 2
        assert 3 < u_pred < d.width - 3 and 3 < v_pred < d.height - 3      # the disk is fully in view
        u, v = centroid(img)
        assert abs(u - u_pred) < 0.05 and abs(v - v_pred) < 0.05, (e, z, (u, v), (u_pred, v_pred))
    # the two eyes 6.5 cm apart see the marker shifted by Δe·z/(e_z − z) (DESIGN.md §2)
    du = centroid(views[1])[0] - centroid(views[0])[0]
    assert du == pytest.approx(0.065 * (-z) / (0.75 - z) / PP, abs=0.07)


@pytest.fixture(scope="module")
def texture():
    from PIL import Image

    from lfsim.render import load_scene_file

    sf = load_scene_file("plane")                               # makes the texture if missing
    tex = [a for a in sf.assets if a.name == "test_pattern.png"][0]
    return np.asarray(Image.open(tex), dtype=np.float64) / 255.0


def psnr(a, b):
    return 10 * np.log10(1.0 / np.mean((np.asarray(a, np.float64) - b) ** 2))


@pytest.mark.parametrize("z,offset", [(-0.15, None), (0.0, (900, 500)), (0.06, (100, 950))])
def test_textured_plane_matches_analytic_raycast(variant, texture, z, offset):
    d = lfsim.Display.prototype().crop(64, 48, offset)
    size = 0.12                                                  # texel ≈ 1.5 px: fine detail
    params = {"depth_offset_m": z, "plane_size_m": size,
              "center_x_m": d.center_m[0] + 0.01, "center_y_m": d.center_m[1] - 0.005}
    eyes = np.array([[0.0, 0.0, 0.75], [0.12, -0.05, 0.6], [-0.25, 0.1, 0.8]])
    views = render_views("plane", eyes, d, spp=64, params=params, cache=False, variant=variant)
    ref = raycast_textured_plane(texture, eyes, d, plane_z_m=z,
                                 plane_center_m=(params["center_x_m"], params["center_y_m"]),
                                 plane_size_m=size, supersample=8)
    for i in range(len(eyes)):
        p = psnr(views[i], ref[i])
        assert p > 35.0, f"eye {eyes[i]}"                       # the bar
        # ... which alone would not catch a sub-pixel camera error on this smooth pattern: the
        # reference against itself shifted by 0.5 / 0.25 / 0.1 px gives ≈ 53–58 / 59–64 / 67–72
        # dB at these windows; the render matches to 71–77 dB at 64 spp, so 65 dB rejects any
        # camera error of a quarter pixel or more
        assert p > 65.0, f"eye {eyes[i]}: {p:.1f} dB"
        assert np.std(ref[i]) > 0.05                             # the pattern varies in the window
    # the reference is sensitive to a one-pixel shift: a wrong camera would fail by far
    assert psnr(views[0][:, 1:], ref[0][:, :-1]) < psnr(views[0], ref[0]) - 10


def test_bilinear_lookup_texel_centres_and_midpoints():
    tex = np.arange(12, dtype=np.float64).reshape(3, 4, 1)
    # texel centre (i, j) at ((j + .5)/4, (i + .5)/3)
    assert bilinear_lookup(tex, np.array(2.5 / 4), np.array(1.5 / 3))[0] == pytest.approx(6.0)
    assert bilinear_lookup(tex, np.array(2.0 / 4), np.array(1.5 / 3))[0] == pytest.approx(5.5)
    assert bilinear_lookup(tex, np.array(0.0), np.array(0.0))[0] == pytest.approx(0.0)   # clamped
