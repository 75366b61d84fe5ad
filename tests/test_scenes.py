"""The scenes: resolver, assets made on demand, depth offset, framing, and that they render."""

import shutil

import lfsim
import numpy as np
import pytest

from lfsim.render import SCENES_DIR, load_scene_file, render_views, resolve_scene, scene_names

SCENES = ["glasses", "fairy", "forest"]
HALF_W, HALF_H = 0.5 * 1920 * 0.0311e-2, 0.5 * 1080 * 0.0311e-2
VIEWER = np.array([0.0, 0.0, 0.75])



def load(name, **params):
    import mitsuba as mi

    sf = load_scene_file(name)
    return mi.load_file(str(sf.path), **sf.check_params(params))


def shape_points(shape):
    """World-space vertices of a mesh, or the 8 corners of another shape's bounding box."""
    import mitsuba as mi

    if isinstance(shape, mi.Mesh):
        return np.array(mi.traverse(shape)["vertex_positions"], dtype=np.float64).reshape(-1, 3)
    b = shape.bbox()
    lo, hi = np.array(b.min), np.array(b.max)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def test_resolver_names_and_paths(tmp_path):
    assert {"glasses", "fairy", "forest", "plane"} <= set(scene_names())
    assert resolve_scene("glasses") == (SCENES_DIR / "glasses.xml").resolve()
    assert resolve_scene(SCENES_DIR / "forest.xml") == (SCENES_DIR / "forest.xml").resolve()
    with pytest.raises(FileNotFoundError, match="scene 'glases'.*known scenes: fairy, forest, glasses"):
        resolve_scene("glases")
    with pytest.raises(FileNotFoundError, match="nothere.xml"):
        resolve_scene(tmp_path / "nothere.xml")
    sf = load_scene_file("forest")
    assert sf.defaults == {"depth_offset_m": "0.0"}
    assert all(a.is_file() for a in sf.assets) and len(sf.assets) == 2
    assert sf.check_params({"depth_offset_m": -0.3}) == {"depth_offset_m": "-0.3"}


def test_malformed_and_bad_defaults(tmp_path):
    (tmp_path / "a.xml").write_text("<scene><default name='x' value='1'/>")
    with pytest.raises(ValueError, match=r"a.xml: malformed scene XML"):
        load_scene_file(tmp_path / "a.xml")
    (tmp_path / "b.xml").write_text("<shape type='sphere'/>")
    with pytest.raises(ValueError, match="not a Mitsuba scene"):
        load_scene_file(tmp_path / "b.xml")
    (tmp_path / "c.xml").write_text("<scene version='3.0.0'><default name='x'/></scene>")
    with pytest.raises(ValueError, match="<default> needs both name and value"):
        load_scene_file(tmp_path / "c.xml")
    (tmp_path / "d.xml").write_text("<scene version='3.0.0'><shape type='ply'>"
                                    "<string name='filename' value='meshes/none.ply'/></shape></scene>")
    with pytest.raises(FileNotFoundError, match="none.ply does not exist"):
        load_scene_file(tmp_path / "d.xml")


def test_assets_are_generated_on_demand_deterministically(tmp_path):
    """A fresh copy of scenes/ without meshes/textures renders: the resolver makes them."""
    load_scene_file("forest")                                    # the checkout's own copies
    for f in list(SCENES_DIR.glob("*.xml")) + [SCENES_DIR / "make_assets.py"]:
        shutil.copy(f, tmp_path / f.name)
    sf = load_scene_file(tmp_path / "forest.xml")
    made = sorted(p.name for p in tmp_path.rglob("*.ply"))
    assert made == ["forest_crowns_v2.ply", "forest_trunks_v2.ply"]    # only what the scene needs
    for a in sf.assets:
        assert a.read_bytes() == (SCENES_DIR / a.relative_to(tmp_path)).read_bytes()
    assert not [p for p in tmp_path.rglob(".*tmp*")], "temporary files left behind"


@pytest.mark.parametrize("name", SCENES)
def test_depth_offset_moves_the_whole_scene(variant, name):
    a, b = load(name), load(name, depth_offset_m=0.1)
    def ordered(scene):                     # shape order is not stable across (parallel) loads
        return sorted(scene.shapes(), key=lambda s: (s.id(), *np.array(s.bbox().min)[:2], *np.array(s.bbox().max)[:2]))
    assert len(a.shapes()) == len(b.shapes())
    for sa, sb in zip(ordered(a), ordered(b)):
        lo_a, hi_a, lo_b, hi_b = (np.array(v) for v in (sa.bbox().min, sa.bbox().max, sb.bbox().min, sb.bbox().max))
        np.testing.assert_allclose(lo_b - lo_a, [0, 0, 0.1], atol=2e-5, err_msg=sa.id())
        np.testing.assert_allclose(hi_b - hi_a, [0, 0, 0.1], atol=2e-5, err_msg=sa.id())


@pytest.mark.parametrize("name,offset", [(n, o) for n in SCENES for o in (-0.75, 0.0, 0.3)]
                         + [("forest", 0.5), ("forest", 0.75)])
def test_scene_fills_the_panel(variant, name, offset):
    """Every ray through the panel from the central viewer and from a conventional view 55° off
    axis hits the scene (no empty background), over the depth experiment's range of offsets
    (the forest, the depth experiment's scene, up to +0.75 m)."""
    import mitsuba as mi

    scene = load(name, depth_offset_m=offset)
    xs, ys = np.meshgrid(np.linspace(-HALF_W, HALF_W, 41), np.linspace(-HALF_H, HALF_H, 23))
    targets = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], 1)
    a = np.radians(55)
    for eye in (VIEWER, np.array([0.75 * np.sin(a), 0.0, 0.75 * np.cos(a)]), np.array([-0.2, 0.15, 0.6])):
        d = targets - eye
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        rays = mi.Ray3f(o=mi.Point3f(*[np.full(len(d), c, np.float32) for c in eye]),
                        d=mi.Vector3f(*[d[:, k].astype(np.float32) for k in range(3)]))
        hit = np.array(scene.ray_intersect(rays).is_valid())
        assert hit.all(), f"{name} at offset {offset}, eye {eye}: {np.count_nonzero(~hit)} rays see nothing"


def aabb_distance(point, shape):
    """Distance from a point to a shape's axis-aligned bounding box (a lower bound of the
    distance to the shape itself), metres."""
    b = shape.bbox()
    lo, hi = np.array(b.min, dtype=np.float64), np.array(b.max, dtype=np.float64)
    return float(np.linalg.norm(np.maximum(0.0, np.maximum(lo - point, point - hi))))


def test_forest_stays_in_front_of_the_viewer_over_the_depth_experiment(variant):
    """Fig. 7 moves the forest from -0.75 to +0.75 m toward a viewer at 75 cm: no geometry may
    come within 5 cm of the eyes (and no tree within 10 cm of the viewer's plane), at any offset."""
    eyes = lfsim.eyes_from_head(VIEWER)
    heads = [VIEWER, VIEWER + [0.1, 0.05, 0.0], VIEWER + [-0.15, -0.03, 0.0]]   # moving about a bit
    for offset in np.linspace(-0.75, 0.75, 13):
        scene = load("forest", depth_offset_m=float(offset))
        for shape in scene.shapes():
            for head in heads:
                for e in lfsim.eyes_from_head(head):
                    d = aabb_distance(e, shape)
                    assert d >= 0.05, f"forest/{shape.id()} at offset {offset:+.3f} m: {d:.3f} m from eye {e}"
            if not shape.id().startswith("env_"):
                front = float(shape_points(shape)[:, 2].max())
                assert front <= VIEWER[2] - 0.10 + 1e-6, (offset, shape.id(), front)
                assert front == pytest.approx(-0.157 + offset, abs=0.01) or shape.id() == "trunks"
    # the sweep is a rigid translation: the spread of the trees keeps its depth range
    trees = np.concatenate([shape_points(s) for s in load("forest", depth_offset_m=0.75).shapes()
                            if not s.id().startswith("env_")])
    assert trees[:, 2].max() - trees[:, 2].min() > 0.7
    assert eyes[:, 2].min() - trees[:, 2].max() > 0.15


@pytest.mark.parametrize("name", SCENES)
def test_objects_stay_in_the_frustum(variant, name):
    """Objects (not env_*) project inside the panel from the central viewer: no window violations."""
    scene = load(name)
    for shape in scene.shapes():
        if shape.id().startswith("env_"):
            continue
        q = shape_points(shape)
        t = VIEWER[2] / (VIEWER[2] - q[:, 2])
        x, y = q[:, 0] * t, q[:, 1] * t
        assert np.all(q[:, 2] < 0.5), f"{name}/{shape.id()} too close to the viewer"
        assert np.abs(x).max() < HALF_W and np.abs(y).max() < HALF_H, f"{name}/{shape.id() or 'merged'}"


def test_scene_content_matches_its_purpose(variant):
    import mitsuba as mi

    def objects(name):
        return [s for s in load(name).shapes() if not s.id().startswith("env_")]

    glasses = objects("glasses")
    jug = [s for s in glasses if s.id() == "jug"][0]
    assert shape_points(jug)[:, 2].max() > 0.05                 # the jug reaches toward the viewer
    from lfsim.render import analyse_scene
    assert analyse_scene(load("glasses"))["transmission"]        # dielectric glassware
    fairy = np.concatenate([shape_points(s) for s in objects("fairy") if isinstance(s, mi.Mesh)])
    assert np.percentile(np.abs(fairy[:, 2]), 95) < 0.06        # detail concentrated near z = 0
    trees = np.concatenate([shape_points(s) for s in objects("forest")])
    assert trees[:, 2].max() - trees[:, 2].min() > 0.7          # a large depth range


@pytest.mark.parametrize("name", SCENES + ["plane"])
def test_scenes_render_at_a_crop(variant, name, small_display):
    eyes = lfsim.eyes_from_head([0.0, 0.0, 0.75])
    views, info = render_views(name, eyes, small_display, spp=4, cache=False, return_info=True, variant=variant)
    assert views.shape == (2, 48, 64, 3) and views.dtype == np.float32
    assert np.isfinite(views).all() and views.min() >= 0
    assert 0.005 < views.mean() < 1.0, f"{name}: badly exposed (mean {views.mean():.3f})"
    assert [v["spp"] for v in info.views] == [4, 4]


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENES)
def test_scenes_render_full_panel(variant, name):
    d = lfsim.Display.prototype()
    views = render_views(name, [[0.0, 0.0, 0.75]], d, spp=4, cache=False, variant=variant)
    assert views.shape == (1, 1080, 1920, 3)
    assert np.isfinite(views).all() and 0.01 < views.mean() < 1.0
