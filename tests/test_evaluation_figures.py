"""The experiment runner end to end on tiny setups: cases → sweep → figure + CSV + JSON.

Fast: native-pitch crops of a few dozen pixels, a handful of iterations, analytic targets.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

import lfsim
from lfsim.evaluation.cases import (case_eyes, conventional_views_for_fov, head_at_angle, run_case,
                                    viewer_eyes)
from lfsim.evaluation.config import experiment_from_dict
from lfsim.metrics import psnr_per_view
from lfsim.synthetic import planes_views
from lfsim.evaluation.figures import RunContext, run_experiment
from lfsim.factorization import factorize, reconstruct

TINY = {"scene": {"source": "synthetic", "depths_cm": [-3.0, 0.0, 2.0], "seed": 1},
        "display": {"crop": [48, 32]}, "viewer": {"head_cm": [0.0, 0.0, 75.0]},
        "factorize": {"iterations": 8, "beta_paper": 0.5}}


def _read(out, name):
    rows = list(csv.DictReader((out / f"{name}.csv").open()))
    rec = json.loads((out / f"{name}.json").read_text())
    for ext in ("png", "svg"):
        assert (out / f"{name}.{ext}").stat().st_size > 1000
    return rows, rec


def test_views_rule_and_geometry_helpers():
    assert conventional_views_for_fov(5) == 8 and conventional_views_for_fov(110) == 216
    assert conventional_views_for_fov(57.5) == 112
    h = head_at_angle(30.0, 75.0)
    assert np.hypot(h[0], h[2]) == pytest.approx(75.0) and math.degrees(math.atan2(h[0], h[2])) == pytest.approx(30.0)
    eyes = viewer_eyes({"head_cm": h})
    # the eye line is perpendicular to the line of sight and the eyes are one IPD apart
    d = eyes[1] - eyes[0]
    assert np.linalg.norm(d) == pytest.approx(0.065) and np.dot(d, np.asarray(h) / 100) == pytest.approx(0, abs=1e-12)
    e, ev = case_eyes({"mode": "tracked", "viewer": {"head_cm": [0, 0, 75], "views_per_eye": 3},
                       "evaluate": {"offset_cm": [1.0, 0.0, 0.0]}})
    assert e.shape == (6, 3) and ev.shape == (2, 3)
    np.testing.assert_allclose(ev[:, 0], [-0.0325 + 0.01, 0.0325 + 0.01])
    e, ev = case_eyes({"mode": "conventional", "conventional": {"fov_deg": 20.0, "views": 5}})
    assert e.shape == (5, 3) and np.array_equal(e, ev)


def test_factorize_case_matches_direct_computation(small_display):
    case = {"kind": "factorize", **TINY, "factorize": {**TINY["factorize"], "rank": 2}, "keep": ["perceived", "masks"]}
    x = run_case(case)
    d = lfsim.Display.prototype().crop(48, 32)
    eyes = lfsim.eyes_from_head([0, 0, 0.75])
    L = planes_views(eyes, d, [-0.03, 0.0, 0.02], seed=1)
    r = factorize(L, eyes, d, rank=2, beta=0.25, iterations=8, seed=0)
    R = reconstruct(r.masks, eyes, d)
    want = psnr_per_view(R, L, beta=0.25, weights=lfsim.tracked_weights(eyes, d))
    assert x["beta"] == 0.25 and x["beta_paper"] == 0.5
    np.testing.assert_allclose(x["psnr_views_db"], want, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(x["arrays"]["front"], r.masks.front)
    assert x["psnr_db"] == pytest.approx(np.mean(want)) and len(x["history"]["energy"]) == 8


def test_tracked_calibration_case_matches_the_compensated_pipeline(stack_table_cache):
    """stack.calibration = "tracked": the tracked case factorizes with the tn model's ray gain and
    drives the panels with the head-aimed calibration (docs/physics.md §5); off-axis this beats
    the on-axis calibration. A conventional case ignores it; a bad value is an error."""
    from lfsim.stack import StackParams, simulate
    from lfsim.stack.compensation import model_ray_gain

    head = [12.0, -6.0, 70.0]
    base = {"kind": "factorize", **TINY, "viewer": {"head_cm": head}, "factorize": {**TINY["factorize"], "rank": 2}}
    on = run_case({**base, "stack": {"model": "tn"}})
    x = run_case({**base, "stack": {"model": "tn", "calibration": "tracked"}})
    d = lfsim.Display.prototype().crop(48, 32)
    eyes = viewer_eyes({"head_cm": head})
    L = planes_views(eyes, d, [-0.03, 0.0, 0.02], seed=1)
    tracked = StackParams(calibration="tracked")         # the gain of the panels' own calibration (issue 11)
    r = factorize(L, eyes, d, rank=2, beta=0.25, iterations=8, seed=0,
                  ray_gain=model_ray_gain(d, eyes, model="tn", params=tracked))
    P = simulate(r.masks, eyes, d, model="tn", params=tracked)
    want = psnr_per_view(P, L, beta=0.25, weights=lfsim.tracked_weights(eyes, d))
    np.testing.assert_allclose(x["psnr_views_db"], want, rtol=0, atol=1e-4)
    assert x["psnr_db"] > on["psnr_db"] + 3.0
    conv = {**base, "mode": "conventional", "conventional": {"fov_deg": 10.0, "views": 3}}
    a = run_case({**conv, "stack": {"model": "tn"}})
    b = run_case({**conv, "stack": {"model": "tn", "calibration": "tracked"}})
    assert a["psnr_views_db"] == b["psnr_views_db"]
    with pytest.raises(ValueError, match="calibration"):
        run_case({**base, "stack": {"model": "tn", "calibration": "viewer"}})


def test_rank_and_fov_figures_write_consistent_outputs(tmp_path):
    ctx = RunContext(out=tmp_path, progress=False, inline=True)
    raw = {"figure": "rank", **TINY, "sweep": {"ranks": [1, 2], "configs": [{"label": "a"},
                                                                          {"label": "b", "factorize": {"beta_paper": 1.0}}]}}
    exp = experiment_from_dict(raw, name="rank_tiny")
    outs = run_experiment(exp, ctx)
    rows, rec = _read(tmp_path, "rank_tiny")
    assert [r["config"] for r in rows] == ["a", "a", "b", "b"] and [int(r["rank"]) for r in rows] == [1, 2, 1, 2]
    # CSV and JSON hold the same numbers; the JSON carries the exact setup
    for r, j in zip(rows, rec["rows"]):
        assert float(r["psnr_db"]) == pytest.approx(j["psnr_db"], rel=1e-12)
        assert math.isfinite(j["psnr_db"])
    assert rec["setup"]["sweep"]["ranks"] == [1, 2] and rec["figure"] == "rank"
    assert "native-pitch" in rec["caption"] and "β_paper" in rec["caption"]
    assert float(rows[3]["beta"]) == pytest.approx(1.0 / 2)
    # rerun: every case comes from the store (no recomputation: case files untouched)
    store = tmp_path / "cases" / "rank_tiny"
    stamp = {p.name: p.stat().st_mtime_ns for p in store.iterdir()}
    assert len(stamp) == 4
    run_experiment(exp, ctx)
    assert {p.name: p.stat().st_mtime_ns for p in store.iterdir()} == stamp
    assert set(outs) == {"png", "svg", "csv", "json"}


def test_fov_figure_views_rule(tmp_path):
    ctx = RunContext(out=tmp_path, progress=False, inline=True)
    raw = {"figure": "fov", **TINY, "display": {"crop": [96, 16]}, "factorize": {**TINY["factorize"], "rank": 2},
           "sweep": {"fovs_deg": [5.0, 40.0], "views_min": 3, "views_max": 12}}
    run_experiment(experiment_from_dict(raw, name="fov_tiny"), ctx)
    rows, rec = _read(tmp_path, "fov_tiny")
    assert [int(r["conventional_views"]) for r in rows] == [3, round(3 + 9 * 35 / 105)]
    assert all(math.isfinite(float(r["tracked_psnr_db"])) for r in rows)


def test_weights_figure_counts(tmp_path):
    ctx = RunContext(out=tmp_path, progress=False, inline=True)
    raw = {"figure": "weights", "conventional": {"fov_deg": 10.0, "vfov_deg": 10.0, "views": 3, "vviews": 2},
           "sweep": {"resolution": [20, 10], "view_sets_cm": [{"label": "A", "heads_cm": [[0.0, 0.0, 75.0]]}]}}
    run_experiment(experiment_from_dict(raw, name="w"), ctx)
    rows, _ = _read(tmp_path, "w")
    d = lfsim.Display.prototype().crop(20, 10)
    assert int(rows[0]["nz"]) == lfsim.conventional_weights((10.0, 10.0), (3, 2), 0.75, d).nz
    assert int(rows[0]["views"]) == 6 and int(rows[1]["views"]) == 2
    assert int(rows[1]["nz"]) == lfsim.tracked_weights(lfsim.eyes_from_head([0, 0, 0.75]), d).nz <= 2 * 200


def test_unknown_family_and_method_are_errors(tmp_path):
    ctx = RunContext(out=tmp_path, progress=False, inline=True)
    with pytest.raises(ValueError, match="figure 'nope' unknown"):
        run_experiment(experiment_from_dict({"figure": "nope"}, name="x"), ctx)
    with pytest.raises(ValueError, match="unknown factorization method 'magic'"):
        run_experiment(experiment_from_dict({"figure": "speed", **TINY, "sweep": {"methods": ["magic"]}}, name="y"), ctx)


def test_case_keeps_only_the_scene_keys_its_source_uses():
    from lfsim.evaluation.cases import base_case

    cfg = {"scene": {"source": "synthetic", "name": "forest", "noise_target_db": 38.0, "seed": 2, "center_cm": 0.0}}
    assert base_case(cfg)["scene"] == {"source": "synthetic", "seed": 2, "center_cm": 0.0}
    cfg = {"scene": {"source": "constant", "value": 0.0, "depths_cm": [1.0]}}
    assert base_case(cfg)["scene"] == {"source": "constant", "value": 0.0}
    cfg = {"scene": {"source": "render", "name": "fairy", "depths_cm": [1.0], "spp": 4}}
    assert base_case(cfg)["scene"] == {"source": "render", "name": "fairy", "spp": 4}
