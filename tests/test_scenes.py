"""The scenes: resolver, assets made on demand (in the cache, by lfsim's own builder only),
depth offset, framing, and that they render."""

import hashlib
import shutil
import threading
from pathlib import Path

import lfsim
import numpy as np
import pytest

from lfsim import LfsimWarning

from lfsim.render import SCENES_DIR, load_scene_file, render_views, resolve_scene, scene_names

SCENES = ["glasses", "fairy", "forest"]
HALF_W, HALF_H = 0.5 * 1920 * 0.0311e-2, 0.5 * 1080 * 0.0311e-2
VIEWER = np.array([0.0, 0.0, 0.75])



def load(name, **params):
    from lfsim.render.views import load_mitsuba_scene

    sf = load_scene_file(name)
    return load_mitsuba_scene(sf, sf.check_params(params))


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
    with pytest.raises(FileNotFoundError, match=r"d.xml: referenced file 'meshes/none.ply' .* does not exist"):
        load_scene_file(tmp_path / "d.xml")
    (tmp_path / "e.xml").write_text("<scene version='3.0.0'><shape type='ply'>"
                                    "<string name='filename' value='$lfsim_assets/$x.ply'/></shape></scene>")
    with pytest.raises(ValueError, match="file names with parameters"):
        load_scene_file(tmp_path / "e.xml")


def _package_files():
    return sorted(p.relative_to(SCENES_DIR).as_posix() for p in SCENES_DIR.rglob("*") if p.is_file()
                  and "__pycache__" not in p.parts)


def test_assets_are_generated_in_the_cache_deterministically(tmp_path, monkeypatch):
    """lfsim's own scenes get their meshes/textures generated on demand into
    <LFSIM_CACHE>/assets/<key>/, where the key is the builder's source digest: never into the
    package (or source tree), only what the scene needs, byte-identical in two caches."""
    from lfsim.render import assets

    before = _package_files()
    key = hashlib.sha256(Path(assets.__file__).read_bytes()).hexdigest()[:16]
    digests = []
    for run in ("a", "b"):
        monkeypatch.setenv("LFSIM_CACHE", str(tmp_path / run))
        sf = load_scene_file("forest")
        root = tmp_path / run / "assets" / key
        assert sf.builtin and sf.asset_root == root
        assert sf.assets == (root / "meshes" / "forest_trunks_v2.ply", root / "meshes" / "forest_crowns_v2.ply")
        made = sorted(p.relative_to(tmp_path / run).as_posix() for p in (tmp_path / run).rglob("*") if p.is_file())
        assert made == [f"assets/{key}/meshes/forest_crowns_v2.ply", f"assets/{key}/meshes/forest_crowns_v2.ply.sha256",
                        f"assets/{key}/meshes/forest_trunks_v2.ply", f"assets/{key}/meshes/forest_trunks_v2.ply.sha256"]
        for a in sf.assets:
            side = a.with_name(a.name + ".sha256")
            assert side.read_text().strip() == hashlib.sha256(a.read_bytes()).hexdigest()
        assert sf.loader_params == {"lfsim_assets": root.as_posix()}
        digests.append(sf.digest())
    for name in ("forest_trunks_v2.ply", "forest_crowns_v2.ply"):
        a, b = (tmp_path / r / "assets" / key / "meshes" / name for r in "ab")
        assert a.read_bytes() == b.read_bytes() and a.read_bytes().startswith(b"ply\n")
    assert digests[0] == digests[1], "the scene digest depends on where the cache is"
    assert _package_files() == before == ["README.md", "fairy.xml", "forest.xml", "glasses.xml", "plane.xml"]


def test_a_damaged_asset_is_reported_and_rebuilt(tmp_path, monkeypatch):
    """An asset changed after it was built (planted or truncated) is not rendered: the load
    warns with its path and rebuilds it to the builder's bytes."""
    monkeypatch.setenv("LFSIM_CACHE", str(tmp_path))
    tex = load_scene_file("plane").assets[0]
    good = tex.read_bytes()
    tex.write_bytes(good[: len(good) // 2])                      # truncated by someone else
    with pytest.warns(lfsim.LfsimWarning, match=r"test_pattern.png did not match the checksum"):
        sf = load_scene_file("plane")
    assert sf.assets[0].read_bytes() == good
    tex.with_name(tex.name + ".sha256").unlink()                 # interrupted before the sidecar
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_scene_file("plane")                                 # silently completed
    assert tex.read_bytes() == good and tex.with_name(tex.name + ".sha256").is_file()


def test_a_changed_builder_builds_into_a_new_folder(tmp_path, monkeypatch):
    from lfsim.render import assets

    monkeypatch.setenv("LFSIM_CACHE", str(tmp_path))
    first = load_scene_file("plane").assets[0]
    monkeypatch.setattr(assets, "builder_key", lambda: "0123456789abcdef")
    second = load_scene_file("plane").assets[0]
    assert second == tmp_path / "assets" / "0123456789abcdef" / "textures" / "test_pattern.png"
    assert second.is_file() and first.is_file() and first != second


def test_assets_built_once_by_concurrent_loads(tmp_path, monkeypatch):
    """Threads loading the same scene into an empty cache all see complete, identical files."""
    monkeypatch.setenv("LFSIM_CACHE", str(tmp_path))
    start, results, errors = threading.Barrier(4), [], []

    def work():
        try:
            start.wait(timeout=30)
            sf = load_scene_file("plane")
            results.append(sf.assets[0].read_bytes())
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not errors and len(results) == 4
    assert all(r == results[0] for r in results) and results[0].startswith(b"\x89PNG")
    assert not [p for p in tmp_path.rglob("*") if ".tmp-" in p.name], "temporary files left behind"


def test_unknown_folder_never_runs_its_asset_script(tmp_path, monkeypatch, capsys):
    """A scene outside lfsim's scene folder with a missing asset: a one-line error naming the
    scene file and the asset; the folder's make_assets.py is never imported or run."""
    from lfsim.cli import main

    monkeypatch.setenv("LFSIM_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    sentinel = tmp_path / "SENTINEL"
    (folder / "make_assets.py").write_text(
        f"open({str(sentinel)!r}, 'w').write('ran at import')\n"
        "ASSETS = {'textures/test_pattern.png': None, 'meshes/m.ply': None}\n"
        f"def build(names, root=None, force=False):\n    open({str(sentinel)!r}, 'w').write('ran')\n    return []\n")
    # one of lfsim's own scenes copied elsewhere, and a scene with a plain relative reference
    shutil.copy(SCENES_DIR / "plane.xml", folder / "plane.xml")
    (folder / "own.xml").write_text("<scene version='3.0.0'><shape type='ply'>"
                                    "<string name='filename' value='meshes/m.ply'/></shape></scene>")
    with pytest.raises(FileNotFoundError) as exc:
        load_scene_file(folder / "plane.xml")
    msg = str(exc.value)
    assert "\n" not in msg and str(folder / "plane.xml") in msg and "'$lfsim_assets/textures/test_pattern.png'" in msg
    assert not sentinel.exists()
    rc = main(["render", str(folder / "own.xml"), "--viewer-cm", "0,0,75", "--crop", "8,6", "--spp", "2",
               "--out", str(tmp_path / "v.exr"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("lfsim render: error: ") and str(folder / "own.xml") in err and "meshes/m.ply" in err
    assert not sentinel.exists(), "the scene folder's make_assets.py ran"
    assert not (tmp_path / "v.exr").exists() and not (folder / "meshes").exists()


def test_a_copied_scene_with_its_assets_renders_like_the_original(tmp_path, variant, monkeypatch):
    """$lfsim_assets of a scene outside lfsim's folder is the scene's own folder."""
    monkeypatch.setenv("LFSIM_CACHE", str(tmp_path / "cache"))
    src = load_scene_file("plane")
    (tmp_path / "copy" / "textures").mkdir(parents=True)
    shutil.copy(src.path, tmp_path / "copy" / "plane.xml")
    shutil.copy(src.assets[0], tmp_path / "copy" / "textures" / "test_pattern.png")
    sf = load_scene_file(tmp_path / "copy" / "plane.xml")
    assert not sf.builtin and sf.asset_root == tmp_path / "copy" and sf.digest() == src.digest()
    d = lfsim.Display.prototype().crop(8, 6)
    eyes = [[0.0, 0.0, 0.75]]
    a = render_views(src, eyes, d, spp=2, cache=False, variant=variant)
    b = render_views(sf, eyes, d, spp=2, cache=False, variant=variant)
    np.testing.assert_array_equal(a, b)
    assert a.mean() > 0.05                          # the texture was found (an emissive plane)


def test_lfsim_assets_is_not_a_user_parameter():
    sf = load_scene_file("plane")
    assert "lfsim_assets" not in sf.defaults
    with pytest.raises(ValueError, match="lfsim_assets is set by lfsim"):
        sf.check_params({"lfsim_assets": "/tmp"})


def test_unwritable_asset_cache_warns_and_builds_elsewhere(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("LFSIM_CACHE", str(tmp_path / "file" / "cache"))
    with pytest.warns(LfsimWarning) as rec:
        sf = load_scene_file("plane")
    (msg,) = [str(w.message) for w in rec]
    assert "\n" not in msg and "textures/test_pattern.png" in msg and "LFSIM_CACHE" in msg
    assert str(sf.asset_root) in msg and not str(sf.asset_root).startswith(str(tmp_path))
    assert all(a.is_file() for a in sf.assets)
    assert (tmp_path / "file").read_text() == "not a folder"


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
