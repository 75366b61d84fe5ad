"""Time-to-quality family (issue 12): the summary logic on hand-made histories with answers worked
out by hand, a tiny end-to-end run (rows for every run and rank, finite clean PSNR, checkpoint
PSNRs equal to the solver's own in-kernel PSNR on analytic targets), the quick experiment (slow),
and bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lfsim.evaluation.config import EXPERIMENTS_DIR, experiment_from_dict, load_experiment
from lfsim.evaluation.families import time_to_quality as ttq
from lfsim.evaluation.figures import RunContext, run_experiment

#: Interpolated values are exact up to float64 rounding of a few operations.
TOL = 1e-9
#: In-kernel float32/float64 PSNR of the solver vs. the host scoring of the re-rendered masks (dB).
PSNR_PATH_TOL_DB = 0.02


# ----------------------------------------------------------------------------- summary logic
def test_quality_level_is_fraction_of_gain():
    assert ttq.quality_level(10.0, 50.0, 0.9) == pytest.approx(46.0, abs=TOL)
    assert ttq.quality_level(-6.0, 54.0, 0.99) == pytest.approx(53.4, abs=TOL)


def test_first_crossing_interpolates_between_points():
    x, y = [0.0, 1.0, 2.0, 3.0], [0.0, 10.0, 20.0, 30.0]
    assert ttq.first_crossing(x, y, 15.0) == pytest.approx(1.5, abs=TOL)
    assert ttq.first_crossing(x, y, 20.0) == pytest.approx(2.0, abs=TOL)      # on a point
    assert ttq.first_crossing(x, y, -1.0) == 0.0                              # already at the start
    assert math.isnan(ttq.first_crossing(x, y, 30.5))                         # never reached
    # not monotone: the first crossing counts (0 → 20 crosses 15 at 0.75)
    assert ttq.first_crossing(x, [0.0, 20.0, 10.0, 30.0], 15.0) == pytest.approx(0.75, abs=TOL)
    # NaN points never reach a level; a point after a NaN is taken as is
    assert ttq.first_crossing(x, [0.0, np.nan, 20.0, 30.0], 15.0) == 2.0
    assert math.isnan(ttq.first_crossing(x, y, float("nan")))


def test_value_at_interpolates_on_time_axis():
    x, y = [0.05, 0.2, 2.0], [10.0, 20.0, 38.0]
    v, held = ttq.value_at(x, y, 0.1)
    assert v == pytest.approx(10.0 + 10.0 * 0.05 / 0.15, abs=TOL) and not held       # 13.333
    v, held = ttq.value_at(x, y, 1.0)
    assert v == pytest.approx(20.0 + 18.0 * 0.8 / 1.8, abs=TOL) and not held        # 28.0
    v, held = ttq.value_at(x, y, 0.01)
    assert math.isnan(v) and not held                                               # before the start
    assert ttq.value_at(x, y, 3.0) == (38.0, True)                                  # after the end


def _hand_runs():
    exact = {"label": "exact", "init": "random", "iteration": [0, 5, 20, 100], "seconds": [0.0, 0.5, 2.0, 10.0],
             "clean_psnr_db": [10.0, 20.0, 30.0, 40.0], "seconds_per_iteration_median": 0.1, "start_seconds": 0.0}
    fast = {"label": "fast", "init": "split", "iteration": [0, 5, 20, 100], "seconds": [0.1, 0.3, 0.9, 3.9],
            "clean_psnr_db": [12.0, 30.0, 40.0, 50.0], "seconds_per_iteration_median": 0.03, "start_seconds": 0.1}
    return [exact, fast]


def test_summarize_group_hand_made_histories():
    ex, fa = ttq.summarize_group(_hand_runs(), levels=(0.9, 0.99), budgets_iterations=(5, 20, 100),
                                 budgets_seconds=(0.1, 1.0), baseline="exact", baseline_iterations=100)
    # best 50 (fast at 100), floor 10 (the random start; fast's split start is not the floor)
    for r in (ex, fa):
        assert r["best_psnr_db"] == 50.0 and r["floor_psnr_db"] == 10.0
        assert r["level90_db"] == pytest.approx(46.0, abs=TOL) and r["level99_db"] == pytest.approx(49.6, abs=TOL)
    # 46 dB: between fast's 20 (40 dB, 0.9 s) and 100 (50 dB, 3.9 s) at f = 0.6
    assert fa["iterations_to_90"] == pytest.approx(68.0, abs=TOL)
    assert fa["seconds_to_90"] == pytest.approx(2.7, abs=TOL)
    assert fa["iterations_to_99"] == pytest.approx(96.8, abs=TOL)
    assert fa["seconds_to_99"] == pytest.approx(3.78, abs=TOL)
    assert math.isnan(ex["seconds_to_90"]) and math.isnan(ex["iterations_to_99"])
    # iteration budgets
    assert (ex["psnr_at_5it"], ex["psnr_at_20it"], ex["psnr_at_100it"]) == (20.0, 30.0, 40.0)
    assert (fa["psnr_at_5it"], fa["psnr_at_20it"], fa["psnr_at_100it"]) == (30.0, 40.0, 50.0)
    # time budgets: exact 0.1 s between (0, 10) and (0.5, 20); 1 s between (0.5, 20) and (2, 30)
    assert ex["psnr_at_0.1s"] == pytest.approx(12.0, abs=TOL)
    assert ex["psnr_at_1s"] == pytest.approx(20.0 + 10.0 / 3.0, abs=TOL)
    assert fa["psnr_at_0.1s"] == pytest.approx(12.0, abs=TOL)                 # its start, at 0.1 s
    assert fa["psnr_at_1s"] == pytest.approx(40.0 + 10.0 * 0.1 / 3.0, abs=TOL)
    assert not ex["psnr_at_1s_held"] and not fa["psnr_at_1s_held"]
    # exact's 100-iteration PSNR (40 dB, 10 s): fast reaches it at iteration 20, 0.9 s
    assert ex["baseline_psnr_db"] == 40.0 and ex["baseline_seconds"] == 10.0
    assert ex["ratio_to_baseline"] == pytest.approx(1.0, abs=TOL)
    assert fa["iterations_to_baseline"] == pytest.approx(20.0, abs=TOL)
    assert fa["ratio_to_baseline"] == pytest.approx(0.09, abs=TOL)
    # median-based: (20 × 0.03 + 0.1) / (100 × 0.1 + 0) = 0.07
    assert fa["ratio_to_baseline_median"] == pytest.approx(0.07, abs=TOL)


def test_summarize_group_clean_peak_and_vs_targets():
    """A baseline whose clean PSNR peaks early (it fits the targets' noise) reaches its own
    100-iteration clean value early; on the PSNR against the targets (monotone) it does at 100."""
    runs = _hand_runs()
    runs[0]["clean_psnr_db"] = [10.0, 35.0, 33.0, 30.0]
    runs[0]["psnr_db"] = [10.0, 20.0, 30.0, 40.0]
    runs[1]["psnr_db"] = [12.0, 30.0, 40.0, 50.0]
    ex, fa = ttq.summarize_group(runs, baseline="exact", baseline_iterations=100)
    # clean: 30 dB between (0 it, 0 s, 10 dB) and (5 it, 0.5 s, 35 dB) at f = 0.8
    assert ex["baseline_psnr_db"] == 30.0
    assert ex["iterations_to_baseline"] == pytest.approx(4.0, abs=TOL)
    assert ex["ratio_to_baseline"] == pytest.approx(0.04, abs=TOL)
    # vs targets: 40 dB, exact at 100 (ratio 1), fast at iteration 20, 0.9 s of 10 s
    assert ex["baseline_psnr_db_vs_targets"] == 40.0
    assert ex["ratio_to_baseline_vs_targets"] == pytest.approx(1.0, abs=TOL)
    assert fa["iterations_to_baseline_vs_targets"] == pytest.approx(20.0, abs=TOL)
    assert fa["ratio_to_baseline_vs_targets"] == pytest.approx(0.09, abs=TOL)


def test_summarize_group_floor_without_random_start():
    runs = _hand_runs()
    runs[0]["init"] = "rank1"
    ex, _ = ttq.summarize_group(runs, baseline="exact", baseline_iterations=100)
    assert ex["floor_psnr_db"] == 10.0                      # the lowest start when none is random
    runs[0]["clean_psnr_db"] = [15.0, 20.0, 30.0, 40.0]
    ex, _ = ttq.summarize_group(runs, baseline="exact", baseline_iterations=100)
    assert ex["floor_psnr_db"] == 12.0


def test_run_label():
    assert ttq.run_label({"method": "exact"}) == "exact"
    assert ttq.run_label({"method": "mm-jacobi", "init": "split", "options": {"mm_relax": 1.9}}) == "mm-jacobi/split ω=1.9"
    assert ttq.run_label({"method": "exact", "label": "mine"}) == "mine"


# ----------------------------------------------------------------------------- end to end, tiny
TINY = {
    "figure": "time_to_quality",
    "title": "tiny time to quality",
    "caption": "test",
    "scene": {"source": "synthetic", "depths_cm": [-3.0, 0.0, 2.0], "seed": 2},
    "display": {"crop": [48, 24]},
    "viewer": {"head_cm": [0.0, 0.0, 75.0]},
    "factorize": {"iterations": 6, "beta_paper": 0.5, "seed": 0},
    "sweep": {"ranks": [2, 3], "runs": [{"method": "exact"}, {"method": "mm-jacobi", "init": "split",
                                                             "options": {"mm_relax": 1.9}}],
              "checkpoints": [1, 3, 6], "budgets_iterations": [3, 6], "baseline_iterations": 6, "main_rank": 2},
}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("ttq-tiny")
    exp = experiment_from_dict(TINY, name="tinyttq")
    run_experiment(exp, RunContext(out=out, progress=False, inline=True))
    return out, json.loads((out / "tinyttq.json").read_text())["rows"]


def test_tiny_rows_every_run_and_rank(tiny):
    out, rows = tiny
    for ext in ("png", "svg", "csv"):
        assert (out / f"tinyttq.{ext}").stat().st_size > 200
    cps = [r for r in rows if r["kind"] == "checkpoint"]
    summ = [r for r in rows if r["kind"] == "summary"]
    runs = {"exact", "mm-jacobi/split ω=1.9"}
    assert {(r["run"], r["rank"]) for r in summ} == {(m, k) for m in runs for k in (2, 3)}
    for m in runs:
        for k in (2, 3):
            pts = [r for r in cps if r["run"] == m and r["rank"] == k]
            assert [r["iteration"] for r in pts] == [0, 1, 3, 6]
            assert all(math.isfinite(r["clean_psnr_db"]) for r in pts)
            assert np.all(np.diff([r["seconds_cumulative"] for r in pts]) > 0)
            assert all(r["replay_energy_rel"] == 0.0 for r in pts)          # deterministic replays
    for r in summ:
        assert math.isfinite(r["best_psnr_db"]) and math.isfinite(r["psnr_at_6it"])
        if r["run"] == "exact":
            assert r["ratio_to_baseline"] == pytest.approx(1.0, abs=1e-6)


def test_checkpoint_psnr_matches_solver_history():
    """On analytic targets the clean score of the re-rendered checkpoint masks (host numpy) equals the
    PSNR the solver computes inside its kernels for the same iteration (a separate code path)."""
    from lfsim.evaluation.cases import case_display, case_eyes, case_targets, time_to_quality_case
    from lfsim.factorization import factorize
    from lfsim.masks import beta_from_paper

    case = {"kind": "time_to_quality", "mode": "tracked", "scene": TINY["scene"], "display": TINY["display"],
            "viewer": TINY["viewer"], "factorize": {"method": "exact", "rank": 2, "iterations": 6, "beta_paper": 0.5},
            "checkpoints": [2, 6]}
    x = time_to_quality_case(case)
    d = case_display(case)
    eyes, _ = case_eyes(case)
    views = case_targets(case["scene"], eyes, d)
    ref = factorize(views, eyes, d, rank=2, beta=beta_from_paper(0.5, 2), iterations=6, method="exact", seed=0)
    hist = [h["psnr_db"] for h in ref.history]
    assert x["iteration"] == [0, 2, 6]
    for k, p in zip(x["iteration"][1:], x["clean_psnr_db"][1:]):
        assert p == pytest.approx(hist[k - 1], abs=PSNR_PATH_TOL_DB)
    # the time axis: start time plus the sum of the timed run's per-iteration seconds
    assert x["seconds"][2] == pytest.approx(x["start_seconds"] + sum(x["history"]["seconds"][:6]), rel=1e-12)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("sweep, match", [
    ({"runs": [{"method": "nope"}]}, "method 'nope' is not registered"),
    ({"runs": [{"method": "exact", "init": "zeros"}]}, "init 'zeros'"),
    ({"runs": [{"method": "exact", "relax": 1}]}, "unknown key 'relax'"),
    ({"runs": [{"method": "exact", "options": {"omega": 1}}]}, "option 'omega'"),
    ({"budgets_iterations": [4]}, "iteration budget 4 is not a checkpoint"),
    ({"baseline": "apg-ad"}, "baseline: 'apg-ad' is not the label of a run"),
    ({"levels": [1.5]}, "levels: 1.5"),
])
def test_bad_sweep_names_the_file(sweep, match):
    raw = {**TINY, "sweep": {**TINY["sweep"], **sweep}}
    exp = experiment_from_dict(raw, name="bad", source="bad.toml")
    with pytest.raises(ValueError, match=match):
        ttq.cases(exp)


def test_bad_case_checkpoints():
    from lfsim.evaluation.cases import time_to_quality_case

    case = {"scene": TINY["scene"], "display": TINY["display"], "factorize": {"iterations": 4}, "checkpoints": [3, 2]}
    with pytest.raises(ValueError, match="checkpoints"):
        time_to_quality_case(case)


def test_experiment_file_loads_full_and_quick():
    for quick in (False, True):
        exp = load_experiment(EXPERIMENTS_DIR / "time_to_quality.toml", quick=quick)
        cs = ttq.cases(exp)
        # full: 2 scenes × 2 crops × 3 ranks × 5 runs; quick: 1 crop × 2 ranks × 2 runs
        assert len(cs) == (2 * 2 * 3 * 5 if not quick else 1 * 1 * 2 * 2)
        assert all(c["kind"] == "time_to_quality" for c in cs)
    full = ttq.cases(load_experiment(EXPERIMENTS_DIR / "time_to_quality.toml"))
    assert {(c["scene"]["name"], c["scene"]["noise_target_db"]) for c in full} == {("fairy", 38.0), ("glasses", 38.0)}
    assert {(c["scene"]["name"], *c["display"]["crop"], c["factorize"]["rank"]) for c in full} == {
        (sc, w, h, t) for sc in ("fairy", "glasses") for w, h in ((480, 270), (960, 540)) for t in (2, 4, 8)}


def test_pairs_outside_crops_times_ranks_are_refused():
    exp = load_experiment(EXPERIMENTS_DIR / "time_to_quality.toml")
    exp.config["sweep"]["pairs"] = [[480, 270, 4], [640, 360, 4]]
    with pytest.raises(ValueError, match=r"pairs: \[640, 360, 4\] is not a \(crop, rank\)"):
        ttq.cases(exp)


@pytest.mark.parametrize("pairs, match", [
    ([["nope", 480, 270, 4]], r"pairs: scene 'nope' is not a label of scenes \(fairy, glasses\)"),
    ([["fairy", 480, 270]], r"pairs: entry \['fairy', 480, 270\] must be \[W, H, T\]"),
    ([[480, 270, 4.5]], r"pairs: entry \[480, 270, 4.5\] must be \[W, H, T\]"),
    ([["fairy", 960, 540, 3]], r"pairs: \[960, 540, 3\] is not a \(crop, rank\)"),
])
def test_bad_pairs_name_the_entry(pairs, match):
    exp = load_experiment(EXPERIMENTS_DIR / "time_to_quality.toml")
    exp.config["sweep"]["pairs"] = pairs
    with pytest.raises(ValueError, match=match):
        ttq.cases(exp)


def test_labelled_pairs_select_one_scene():
    exp = load_experiment(EXPERIMENTS_DIR / "time_to_quality.toml")
    exp.config["sweep"]["pairs"] = [["glasses", 960, 540, 8], [480, 270, 2]]
    got = {(c["scene"]["name"], *c["display"]["crop"], c["factorize"]["rank"]) for c in ttq.cases(exp)}
    assert got == {("glasses", 960, 540, 8), ("fairy", 480, 270, 2), ("glasses", 480, 270, 2)}


@pytest.mark.slow
def test_quick_experiment(tmp_path):
    exp = load_experiment(EXPERIMENTS_DIR / "time_to_quality.toml", quick=True)
    run_experiment(exp, RunContext(out=tmp_path, progress=False, inline=True))
    rows = json.loads((tmp_path / "time_to_quality.json").read_text())["rows"]
    summ = [r for r in rows if r["kind"] == "summary"]
    assert {(r["method"], r["rank"]) for r in summ} == {(m, k) for m in ("exact", "mm-jacobi") for k in (2, 4)}
    assert all(math.isfinite(r["clean_psnr_db"]) for r in rows if r["kind"] == "checkpoint")


def _fake_result(method, init, psnr, secs, se):
    return {"iteration": [0, 3, 6], "seconds": secs, "clean_psnr_db": psnr, "clean_psnr_se_db": se,
            "psnr_db": psnr, "energy": [3.0, 2.0, 1.0], "replay_energy_rel": [0.0, 0.0, 0.0],
            "clean_psnr_db_final": psnr[-1], "reference": "noise-corrected", "history": {}, "start_seconds": secs[0],
            "compile_seconds": 0.5, "seconds_per_iteration_median": (secs[-1] - secs[0]) / 6, "method": method,
            "init": init, "options": {}, "target_noise_psnr_db": 38.2, "beta": 0.125, "beta_paper": 0.5, "rank": 4}


def test_rows_and_caption_render_scene_without_running():
    """Rows, caption and plot from hand-made results of a rendered scene (per-checkpoint standard
    errors, the ≤ 1/5 sentence): apg reaches exact's 6-iteration 30 dB at 0.4 s of exact's 2 s."""
    raw = {**TINY, "scene": {"source": "render", "name": "fairy", "noise_target_db": 38.0},
           "sweep": {**TINY["sweep"], "ranks": [4], "main_rank": 4,
                     "runs": [{"method": "exact"}, {"method": "apg-ad"}]}}
    exp = experiment_from_dict(raw, name="fake")
    results = [_fake_result("exact", "random", [10.0, 20.0, 30.0], [0.0, 1.0, 2.0], [0.1, 0.2, None]),
               _fake_result("apg-ad", "random", [10.0, 30.0, 40.0], [0.1, 0.4, 0.7], [0.1, 0.3, 0.25])]
    rows = ttq.rows(exp, results)
    summ = {r["run"]: r for r in rows if r["kind"] == "summary"}
    assert summ["apg-ad"]["ratio_to_baseline"] == pytest.approx(0.2, abs=TOL)
    assert summ["apg-ad"]["seconds_to_99"] == pytest.approx(0.4 + 0.97 * 0.3, abs=TOL)   # level 39.7 dB
    text = ttq.caption(exp, rows, results)
    assert "apg-ad (fairy, 48×24) in 0.20× exact's time" in text
    assert "standard error ≤ 0.30 dB" in text
    assert "peaks before" not in text                      # exact's clean PSNR rises to its 6th iteration
    results[0]["clean_psnr_db"] = [10.0, 35.0, 30.0]       # now it peaks at 3 and reaches 30 dB at 0.8 s
    text = ttq.caption(exp, ttq.rows(exp, results), results)
    assert "reaches its 6-iteration value at 0.40× (fairy, 48×24) of its time" in text and "apg-ad (fairy" in text
    assert "Targets: rendered scene 'fairy' at 48×24 T = 4." in text
    fig = ttq.plot(exp, rows, results)
    assert len([a for a in fig.axes if a.get_visible()]) == 2
