"""The tracking family (issue 12 "warm starts that hold"): head paths, the acceptance summary on
hand-made rows, a tiny run over methods × paths, the ``[sweep] paths`` schema, and warm starts
of every method starting where the previous masks left off."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lfsim.evaluation.config import experiment_from_dict, load_experiment
from lfsim.evaluation.families import tracking
from lfsim.evaluation.figures import RunContext, run_experiment


# ----------------------------------------------------------------------------- head paths
def test_paths_are_centred_with_the_given_speed():
    sw = tracking.Sweep.of({"paths": [{"speed_cm_frame": 0.2, "frames": 40}, {"speed_cm_frame": 1.7, "frames": 3}]})
    p, q = tracking.paths_of(sw)
    # 0.2 cm/frame over 39 steps: ±3.9 cm; 1.7 over 2 steps: ±1.7 cm
    assert p.path_cm == pytest.approx((-3.9, 3.9)) and p.frames == 40 and p.speed_cm_frame == 0.2
    assert q.path_cm == pytest.approx((-1.7, 1.7))
    old = tracking.paths_of(tracking.Sweep.of({"path_cm": [-4.0, 4.0], "frames": 41}))
    assert len(old) == 1 and old[0].speed_cm_frame == pytest.approx(0.2) and old[0].path_cm == (-4.0, 4.0)


# ----------------------------------------------------------------------------- acceptance
def _rows(method, speed, k, values):
    return [{"method": method, "speed_cm_frame": speed, "k": k, "frame": f, "clean_psnr_db": v}
            for f, v in enumerate(values)]


def test_acceptance_on_hand_made_rows():
    """Known gaps and margins; k = 4 is the swept k nearest 5 (k = 6 ties and loses)."""
    slow_a = [39.0] * 12
    slow_a[3], slow_a[11] = 30.0, 38.5                        # frame 3: before the settle frames
    cold_a = [35.0] * 12
    cold_a[3] = 29.5
    slow_b = [39.5] * 12
    slow_b[10] = 37.0
    rows = (_rows("best", 0.2, "converged", [40.0] * 12) + _rows("best", 1.7, "converged", [41.0] * 3)
            + _rows("A", 0.2, 4, slow_a) + _rows("A", 0.2, "cold-4", cold_a)
            + _rows("B", 0.2, 4, slow_b) + _rows("B", 0.2, "cold-4", [30.0] * 12)
            + _rows("A", 1.7, 4, [40.0, 33.0, 34.0]) + _rows("A", 1.7, "cold-4", [32.0] * 3)
            + _rows("B", 1.7, 4, [40.0, 31.0, 35.0]) + _rows("B", 1.7, "cold-4", [32.0] * 3))
    # distractors: other k, other series, per-method converged rows (only "best" is the reference)
    for m in ("A", "B"):
        for v, n in ((0.2, 12), (1.7, 3)):
            rows += _rows(m, v, 1, [0.0] * n) + _rows(m, v, 6, [0.0] * n) + _rows(m, v, "cold-6", [99.0] * n)
            rows += _rows(m, v, "converged", [10.0] * n)
    acc = tracking.acceptance(rows)
    assert acc["k"] == 4
    per = {(p["method"], p["speed_cm_frame"]): p for p in acc["per_method"]}
    a, b, af, bf = per["A", 0.2], per["B", 0.2], per["A", 1.7], per["B", 1.7]
    assert a["gap_from_frame"] == 10 and af["gap_from_frame"] == 2      # a 3-frame path: its last frame
    assert a["max_gap_db"] == pytest.approx(1.5) and b["max_gap_db"] == pytest.approx(3.0)
    assert a["min_margin_db"] == pytest.approx(0.5) and b["min_margin_db"] == pytest.approx(7.0)
    assert af["max_gap_db"] == pytest.approx(7.0) and bf["max_gap_db"] == pytest.approx(6.0)
    assert af["min_margin_db"] == pytest.approx(1.0) and af["mean_margin_db"] == pytest.approx(11.0 / 3.0)
    assert bf["min_margin_db"] == pytest.approx(-1.0)
    assert (a["within_gap"], a["at_or_above_cold"], b["within_gap"], b["at_or_above_cold"]) == (True, True, False, True)
    # B has the best mean warm PSNR on the slow path but misses the gap; A meets everything
    assert acc["best_method"] == "B" and (acc["holds_slow"], acc["holds_fast"]) == (False, False)
    assert acc["methods_holding"] == ["A"] and acc["holds"] is True
    assert (acc["slow_speed_cm_frame"], acc["fast_speed_cm_frame"]) == (0.2, 1.7)


def test_acceptance_needs_warm_rows():
    with pytest.raises(ValueError, match="no warm rows"):
        tracking.acceptance(_rows("best", 0.2, "converged", [40.0] * 3))


# ----------------------------------------------------------------------------- a tiny run
def test_tiny_run_has_every_method_speed_and_k(tmp_path):
    exp = load_experiment("tracking", quick=True)
    exp.config["display"]["crop"] = [40, 20]                   # tiny: seconds
    exp.config["sweep"]["paths"] = [{"speed_cm_frame": 0.2, "frames": 3}, {"speed_cm_frame": 1.7, "frames": 2}]
    exp.config["sweep"]["cold_iterations"] = 6
    run_experiment(exp, RunContext(out=tmp_path, progress=False, inline=True))
    rec = json.loads((tmp_path / "tracking.json").read_text())
    rows = rec["rows"]
    want = {(m, v, k) for m in ("exact", "mm-jacobi") for v in (0.2, 1.7)
            for k in (1, 5, "cold-1", "cold-5", "converged")}
    got = {(r["method"], r["speed_cm_frame"], r["k"]) for r in rows if r["method"] != "best"}
    assert got == want
    for m, v, k in want:
        n = [r for r in rows if (r["method"], r["speed_cm_frame"], r["k"]) == (m, v, k)]
        assert [r["frame"] for r in n] == list(range(3 if v == 0.2 else 2))
    assert np.isfinite([r["clean_psnr_db"] for r in rows]).all()
    assert {r["target_noise_psnr_db"] for r in rows} == {"inf"}          # analytic targets (JSON: "inf")
    # the reference rows: per frame the best converged clean PSNR over the methods
    for v, n in ((0.2, 3), (1.7, 2)):
        for f in range(n):
            conv = [r["clean_psnr_db"] for r in rows if r["k"] == "converged" and r["method"] != "best"
                    and r["speed_cm_frame"] == v and r["frame"] == f]
            best = [r for r in rows if r["method"] == "best" and r["speed_cm_frame"] == v and r["frame"] == f]
            assert len(best) == 1 and best[0]["clean_psnr_db"] == max(conv)
            assert best[0]["best_method"] in ("exact", "mm-jacobi")
    acc = rec["extra"]["acceptance"]
    assert acc["k"] == 5 and len(acc["per_method"]) == 4
    assert "0.2 cm/frame × 3 frames" in rec["caption"] and "Acceptance at k = 5" in rec["caption"]
    # the warm start's frame 0 is the converged cold start (same seed and iterations)
    for m in ("exact", "mm-jacobi"):
        w0 = [r for r in rows if (r["method"], r["speed_cm_frame"], r["k"], r["frame"]) == (m, 0.2, 5, 0)][0]
        c0 = [r for r in rows if (r["method"], r["speed_cm_frame"], r["k"], r["frame"]) == (m, 0.2, "converged", 0)][0]
        assert w0["clean_psnr_db"] == pytest.approx(c0["clean_psnr_db"], abs=1e-9)


# ----------------------------------------------------------------------------- schema
@pytest.mark.parametrize("paths, match", [
    ([{"speed_cm_frame": 0.2, "frames": 4, "speed": 1.0}], r"paths\[0\]: unknown key 'speed'"),
    ([{"speed_cm_frame": 0.0, "frames": 4}], r"paths\[0\] key 'speed_cm_frame'.*must be > 0"),
    ([{"speed_cm_frame": 0.2, "frames": 1}], r"paths\[0\] key 'frames'.*must be >= 2"),
    ([{"speed_cm_frame": 0.2}], r"paths\[0\]: missing key 'frames'"),
    ([{"speed_cm_frame": 0.2, "frames": 4}, {"speed_cm_frame": -1.0, "frames": 4}], r"paths\[1\] key 'speed_cm_frame'"),
])
def test_bad_paths_name_the_key(paths, match):
    with pytest.raises(ValueError, match=match):
        experiment_from_dict({"figure": "tracking", "sweep": {"paths": paths}}, name="bad")


def test_unknown_method_is_an_error():
    with pytest.raises(ValueError, match=r"methods\[1\].*'nope'"):
        experiment_from_dict({"figure": "tracking", "sweep": {"methods": ["exact", "nope"]}}, name="bad")


# ----------------------------------------------------------------------------- warm starts
@pytest.mark.parametrize("method", ["exact", "paper-shader", "mm-jacobi", "apg-ad", "adam-ad"])
def test_warm_start_continues_from_the_masks(method):
    """A warm start carries the masks: from converged masks one more iteration keeps the energy
    near where it was (within 10 %), far below one iteration from the random init."""
    import lfsim
    from lfsim.evaluation.cases import viewer_eyes
    from lfsim.evaluation.config import Viewer
    from lfsim.factorization import factorize
    from lfsim.synthetic import planes_views

    d = lfsim.Display.prototype().crop(48, 24)
    eyes = viewer_eyes(Viewer.of({}))
    L = planes_views(eyes, d, depths_m=[-0.03, 0.0, 0.02], seed=1)
    kw = dict(rank=2, beta=0.25, method=method, history_psnr=False)
    conv = factorize(L, eyes, d, iterations=60, **kw)
    warm = factorize(L, eyes, d, iterations=1, init=conv.masks, **kw)
    cold = factorize(L, eyes, d, iterations=1, **kw)
    assert warm.initial_energy == pytest.approx(conv.history[-1]["energy"], rel=1e-5)   # starts at the masks
    assert warm.history[-1]["energy"] <= 1.1 * warm.initial_energy
    assert warm.history[-1]["energy"] < 0.01 * cold.history[-1]["energy"]
