"""Time to quality (issue 12): clean PSNR against wall time for every method on fixed problems
at equal β, and per method the time and iterations to reach 90 % / 99 % of the best quality any
method reaches, the PSNR at fixed iteration and time budgets, and the time to reach the
baseline's (``exact``) 100-iteration PSNR (``figure = "time_to_quality"``).

One ``time_to_quality`` case (:func:`lfsim.evaluation.cases.time_to_quality_case`) per
(scene, crop, rank, run); a run is a method with its start and method options.

Quality levels
--------------
For a group (scene, crop, rank), ``best`` is the highest clean PSNR any run reaches at any
checkpoint and ``floor`` the clean PSNR of the seeded random start (iteration 0 of the
``random``-start runs; the lowest iteration-0 PSNR if no run starts randomly). The level ``q``
(0.9, 0.99) is the fraction ``q`` of the dB gain from the floor to the best:

    level_q = floor + q · (best − floor)          [dB]

— not ``q · best`` (0.9 × 35 dB = 31.5 dB would call a picture 3.5 dB from the best "90 %"
whatever the start). Every crossing (time or iterations to a level) is the first checkpoint
interval where the run's clean PSNR reaches the level, linearly interpolated between the two
checkpoints (iteration and time alike); NaN if the run never reaches it. The PSNR at a time
budget is linearly interpolated on the time axis between checkpoints (NaN before the run's first
point, the start; the last checkpoint's PSNR, flagged ``*_held``, after its end).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..cases import base_case
from ..config import Experiment, Section, deep_merge
from ._common import brightness_note, caption as std_caption, score_note, sweep_of, with_sections

__all__ = ["Sweep", "cases", "rows", "plot", "caption", "extra", "quality_level", "first_crossing",
           "value_at", "summarize_group", "run_label"]

#: Checkpoint iterations (masks scored there) when ``sweep.checkpoints`` is empty.
DEFAULT_CHECKPOINTS = (1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100, 150, 200)


@dataclass(frozen=True)
class Sweep(Section):
    """``[sweep]`` of the time-to-quality family.

    Attributes
    ----------
    scenes : tuple of tables
        ``{label = ..., scene = {...}}``, each merged over ``[scene]`` (default: ``[scene]`` alone).
    crops : tuple of tables
        ``{crop = [W, H], label = ...}`` display windows (px; default ``[display] crop``).
    ranks : tuple of int
        Sub-frames T.
    runs : tuple of tables
        ``{method = ..., init = "random" | "split" | "rank1", options = {CoreOptions fields}, label = ...}``.
    checkpoints : tuple of int
        Iterations at which the masks are scored (≤ ``factorize.iterations``).
    budgets_iterations, budgets_seconds : tuple
        PSNR reported at these iteration counts (each a checkpoint) and wall times (s).
    levels : tuple of float
        Fractions q in (0, 1] of the dB gain from the floor to the best (module docstring).
    baseline : str
        Label of the run whose ``baseline_iterations``-iteration PSNR every run is timed to.
    baseline_iterations : int
        A checkpoint.
    main_rank : int
        Rank of the PSNR-vs-time panels (the others go to the bar chart).
    pairs : tuple of [W, H, T] or ["scene label", W, H, T]
        The (crop, rank) combinations to run, for every scene or for the labelled one
        (default: every crop at every rank for every scene).
    """

    scenes: tuple = ()
    crops: tuple = ()
    ranks: tuple = (2, 4, 8)
    pairs: tuple = ()
    runs: tuple = ()
    checkpoints: tuple = ()
    budgets_iterations: tuple = (5, 20, 100)
    budgets_seconds: tuple = (0.1, 1.0)
    levels: tuple = (0.9, 0.99)
    baseline: str = "exact"
    baseline_iterations: int = 100
    main_rank: int = 4


# ----------------------------------------------------------------------------- summary logic
def quality_level(floor_db: float, best_db: float, q: float) -> float:
    """``floor + q (best − floor)`` (dB): the fraction ``q`` of the dB gain from ``floor`` to ``best``."""
    return float(floor_db) + float(q) * (float(best_db) - float(floor_db))


def first_crossing(x, y, level: float) -> float:
    """The first ``x`` where the piecewise-linear curve ``y(x)`` reaches ``level``.

    Parameters
    ----------
    x : (K,) float
        Increasing abscissae (iterations or cumulative seconds).
    y : (K,) float
        Values (dB); NaN points count as not reaching the level and break the segment.

    Returns
    -------
    float
        ``x[0]`` if ``y[0] ≥ level``; else, for the first ``j`` with ``y[j] ≥ level``, the linear
        interpolation between ``(x[j−1], y[j−1])`` and ``(x[j], y[j])`` (``x[j]`` if ``y[j−1]`` is
        NaN); NaN if no point reaches the level.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    hit = np.nonzero(np.isfinite(y) & (y >= level))[0]
    if not hit.size or not math.isfinite(level):
        return float("nan")
    j = int(hit[0])
    if j == 0 or not np.isfinite(y[j - 1]):
        return float(x[j])
    f = (level - y[j - 1]) / (y[j] - y[j - 1])
    return float(x[j - 1] + f * (x[j] - x[j - 1]))


def value_at(x, y, x0: float) -> tuple[float, bool]:
    """``(y(x0), held)``: ``y`` linearly interpolated at ``x0`` over increasing ``x``.

    NaN before ``x[0]``; after ``x[-1]`` the last value with ``held = True`` (the run ended before
    ``x0``: a method that keeps iterating would show at least that for a monotone method).
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if not x.size or x0 < x[0]:
        return float("nan"), False
    if x0 > x[-1]:
        return float(y[-1]), True
    return float(np.interp(x0, x, y)), False


def summarize_group(runs: list[dict], *, levels=(0.9, 0.99), budgets_iterations=(5, 20, 100),
                    budgets_seconds=(0.1, 1.0), baseline: str | None = "exact",
                    baseline_iterations: int = 100) -> list[dict]:
    """Summary rows of one (scene, crop, rank) group.

    Parameters
    ----------
    runs : list of dict
        ``{"label", "init", "iteration": (K,), "seconds": (K,) cumulative s, "clean_psnr_db": (K,),
        "seconds_per_iteration_median", "start_seconds"}`` per run; point 0 is the start.
    levels, budgets_iterations, budgets_seconds, baseline, baseline_iterations
        As in :class:`Sweep`.

    Returns
    -------
    list of dict
        Per run: ``best_psnr_db``, ``floor_psnr_db``, per level ``q`` (``p`` = 100 q, e.g. 90, 99):
        ``level{p}_db``, ``iterations_to_{p}``, ``seconds_to_{p}``; ``psnr_at_{n}it`` per
        iteration budget; ``psnr_at_{t}s`` and ``psnr_at_{t}s_held`` per time budget;
        ``baseline_psnr_db`` (the baseline's PSNR at ``baseline_iterations``),
        ``baseline_seconds`` (its time there), ``iterations_to_baseline``,
        ``seconds_to_baseline``, ``ratio_to_baseline`` (seconds over the baseline's) and
        ``ratio_to_baseline_median`` (the same from iterations × median s/iteration + start,
        robust to load spikes). With ``"psnr_db"`` (K,) in every run (PSNR against the
        factorization's targets), the five baseline columns again with suffix ``_vs_targets``,
        computed on that curve (the solver's objective; monotone for the MU/MM methods, where
        the clean PSNR may peak and fall as the masks fit the targets' noise).
    """
    p = [np.asarray(r["clean_psnr_db"], float) for r in runs]
    finite = np.concatenate([v[np.isfinite(v)] for v in p]) if p else np.zeros(0)
    best = float(finite.max()) if finite.size else float("nan")
    starts = [v[0] for r, v in zip(runs, p) if r.get("init", "random") in (None, "random") and np.isfinite(v[0])]
    starts = starts or [v[0] for v in p if np.isfinite(v[0])]
    floor = float(min(starts)) if starts else float("nan")
    base = next((r for r in runs if r["label"] == baseline), None)
    b_psnr = b_sec = b_med = float("nan")
    if base is not None and baseline_iterations in list(base["iteration"]):
        j = list(base["iteration"]).index(baseline_iterations)
        b_psnr, b_sec = float(base["clean_psnr_db"][j]), float(base["seconds"][j])
        b_med = baseline_iterations * float(base["seconds_per_iteration_median"]) + float(base.get("start_seconds", 0.0))
    out = []
    for r, v in zip(runs, p):
        it, sec = np.asarray(r["iteration"], float), np.asarray(r["seconds"], float)
        row = {"label": r["label"], "best_psnr_db": best, "floor_psnr_db": floor}
        for q in levels:
            tag = _pct(q)
            lv = quality_level(floor, best, q)
            row[f"level{tag}_db"] = lv
            row[f"iterations_to_{tag}"] = first_crossing(it, v, lv)
            row[f"seconds_to_{tag}"] = first_crossing(sec, v, lv)
        for n in budgets_iterations:
            row[f"psnr_at_{int(n)}it"] = float(v[list(it).index(n)]) if n in it else float("nan")
        for t in budgets_seconds:
            val, held = value_at(sec, v, float(t))
            row[f"psnr_at_{t:g}s"], row[f"psnr_at_{t:g}s_held"] = val, held
        k = first_crossing(it, v, b_psnr)
        s = first_crossing(sec, v, b_psnr)
        med = k * float(r["seconds_per_iteration_median"]) + float(r.get("start_seconds", 0.0))
        row.update({"baseline_psnr_db": b_psnr, "baseline_seconds": b_sec, "iterations_to_baseline": k,
                    "seconds_to_baseline": s, "ratio_to_baseline": s / b_sec if b_sec > 0 else float("nan"),
                    "ratio_to_baseline_median": med / b_med if b_med > 0 else float("nan")})
        out.append(row)
    if all("psnr_db" in r for r in runs):
        # the same baseline test on the solver's objective: PSNR against the (noisy) targets
        vt = summarize_group([{**{k: v for k, v in r.items() if k != "psnr_db"}, "clean_psnr_db": r["psnr_db"]}
                              for r in runs], levels=(), budgets_iterations=(),
                             budgets_seconds=(), baseline=baseline, baseline_iterations=baseline_iterations)
        for row, t in zip(out, vt):
            row.update({f"{k}_vs_targets": t[k] for k in ("baseline_psnr_db", "iterations_to_baseline",
                                                          "seconds_to_baseline", "ratio_to_baseline",
                                                          "ratio_to_baseline_median")})
    return out


def _pct(q: float) -> str:
    return f"{100 * float(q):g}"


# ----------------------------------------------------------------------------- sweep
def run_label(run: dict) -> str:
    """A run's label: ``label``, else ``method[/init][ ω=…]`` (e.g. ``mm-jacobi/split ω=1.9``)."""
    if run.get("label"):
        return str(run["label"])
    s = str(run["method"])
    if run.get("init") not in (None, "random"):
        s += f"/{run['init']}"
    for k, v in sorted((run.get("options") or {}).items()):
        s += f" ω={v:g}" if k == "mm_relax" else f" {k}={v}"
    return s


def _where(exp: Experiment) -> str:
    return f"{exp.path or exp.name}: [sweep]"


def _runs(exp: Experiment) -> list[dict]:
    from ...factorization import METHODS, CoreOptions
    from ...factorization._common import INIT_OPTIONS

    sw = sweep_of(Sweep, exp)
    runs = [dict(r) for r in sw.runs] or [{"method": exp.factorize.method}]
    names = {f.name for f in fields(CoreOptions)}
    for r in runs:
        unknown = sorted(set(r) - {"method", "init", "options", "label"})
        if unknown:
            raise ValueError(f"{_where(exp)} runs: unknown key {unknown[0]!r} (known: init, label, method, options)")
        if r.get("method") not in METHODS:
            raise ValueError(f"{_where(exp)} runs: method {r.get('method')!r} is not registered "
                             f"(known: {', '.join(sorted(METHODS))})")
        if r.get("init", "random") not in INIT_OPTIONS:
            raise ValueError(f"{_where(exp)} runs: init {r['init']!r} of {r['method']} is not one of "
                             f"{', '.join(INIT_OPTIONS)}")
        bad = sorted(set(r.get("options") or {}) - names)
        if bad:
            raise ValueError(f"{_where(exp)} runs: option {bad[0]!r} of {r['method']} is not a CoreOptions field")
    labels = [run_label(r) for r in runs]
    if len(set(labels)) != len(labels):
        raise ValueError(f"{_where(exp)} runs: labels {labels} are not unique (give each a label)")
    return runs


def _checkpoints(exp: Experiment) -> list[int]:
    sw = sweep_of(Sweep, exp)
    iters = int(exp.factorize.iterations)
    cps = sorted({int(k) for k in (sw.checkpoints or DEFAULT_CHECKPOINTS) if int(k) <= iters} | {iters})
    if cps[0] < 1:
        raise ValueError(f"{_where(exp)} checkpoints: {cps[0]} must be >= 1")
    for n in list(sw.budgets_iterations) + [sw.baseline_iterations]:
        if int(n) not in cps:
            raise ValueError(f"{_where(exp)}: iteration budget {n} is not a checkpoint ({cps}; "
                             f"factorize.iterations = {iters})")
    for q in sw.levels:
        if not 0.0 < float(q) <= 1.0:
            raise ValueError(f"{_where(exp)} levels: {q} must be in (0, 1]")
    return cps


def _scenes(exp: Experiment) -> list[tuple[str, dict]]:
    sw = sweep_of(Sweep, exp)
    base = dict(exp.config.get("scene") or {})
    if not sw.scenes:
        return [(base.get("name") or base.get("source", "scene"), base)]
    out = []
    for s in sw.scenes:
        s = dict(s)
        if "scene" not in s:
            raise ValueError(f"{_where(exp)} scenes: entry {s} has no 'scene' table")
        out.append((str(s.get("label") or s["scene"].get("name", "scene")), deep_merge(base, dict(s["scene"]))))
    return out


def _crops(exp: Experiment) -> list[tuple[int, int]]:
    sw = sweep_of(Sweep, exp)
    crops = [c["crop"] for c in sw.crops] or [exp.display.crop or (480, 270)]
    return [(int(c[0]), int(c[1])) for c in crops]


def _pairs(exp: Experiment) -> set | None:
    """``{(scene label or None, W, H, T)}`` of ``[sweep] pairs`` (None: every combination);
    ValueError naming an entry that is malformed or not a (scene, crop, rank) of the sweep."""
    sw = sweep_of(Sweep, exp)
    if not sw.pairs:
        return None
    labels = [sl for sl, _ in _scenes(exp)]
    known = {(cr[0], cr[1], int(r)) for cr in _crops(exp) for r in sw.ranks}
    out = set()
    for p in sw.pairs:
        p = list(p)
        label = p.pop(0) if len(p) == 4 and isinstance(p[0], str) else None
        if len(p) != 3 or not all(isinstance(v, int) and not isinstance(v, bool) for v in p):
            raise ValueError(f"{_where(exp)} pairs: entry {p if label is None else [label, *p]} must be "
                             "[W, H, T] or [\"scene label\", W, H, T] with integers")
        if label is not None and label not in labels:
            raise ValueError(f"{_where(exp)} pairs: scene {label!r} is not a label of scenes ({', '.join(labels)})")
        if tuple(p) not in known:
            raise ValueError(f"{_where(exp)} pairs: {p} is not a (crop, rank) of crops × ranks")
        out.add((label, *p))
    return out


def _index(exp: Experiment) -> list[tuple[str, tuple, int, dict]]:
    """(scene label, crop, rank, run) of each case, in case order."""
    sw = sweep_of(Sweep, exp)
    pairs = _pairs(exp)

    def wanted(sl, cr, r):
        return pairs is None or (None, cr[0], cr[1], r) in pairs or (sl, cr[0], cr[1], r) in pairs

    return [(sl, cr, int(r), run) for sl, _ in _scenes(exp) for cr in _crops(exp) for r in sw.ranks
            if wanted(sl, cr, int(r)) for run in _runs(exp)]


def cases(exp: Experiment) -> list[dict]:
    """One ``time_to_quality`` case per (scene, crop, rank, run)."""
    from ..cases import clean_scene

    base = base_case(exp.config, kind="time_to_quality")
    scenes = dict(_scenes(exp))
    cps = _checkpoints(exp)
    bl = sweep_of(Sweep, exp).baseline
    if bl not in [run_label(r) for r in _runs(exp)]:
        raise ValueError(f"{_where(exp)} baseline: {bl!r} is not the label of a run "
                         f"({', '.join(run_label(r) for r in _runs(exp))})")
    out = []
    for sl, cr, rank, run in _index(exp):
        fact = {"method": run["method"], "rank": rank}
        if run.get("init") not in (None, "random"):
            fact["init"] = run["init"]
        c = with_sections(base, scene=clean_scene(scenes[sl]), display={"crop": list(cr)}, factorize=fact,
                          checkpoints=cps)
        if run.get("options"):
            c["options"] = dict(run["options"])
        out.append(c)
    return out


# ----------------------------------------------------------------------------- rows
def _groups(exp: Experiment, results: list[dict]):
    """{(scene, crop, rank): [(run label, result)]} in case order."""
    g: dict = {}
    for (sl, cr, rank, run), x in zip(_index(exp), results):
        g.setdefault((sl, cr, rank), []).append((run_label(run), x))
    return g


def _summaries(exp: Experiment, results: list[dict]) -> dict:
    sw = sweep_of(Sweep, exp)
    out = {}
    for key, runs in _groups(exp, results).items():
        rr = [{"label": lab, "init": x["init"], "iteration": x["iteration"], "seconds": x["seconds"],
               "clean_psnr_db": x["clean_psnr_db"], "psnr_db": x["psnr_db"],
               "seconds_per_iteration_median": x["seconds_per_iteration_median"],
               "start_seconds": x["start_seconds"]} for lab, x in runs]
        out[key] = summarize_group(rr, levels=sw.levels, budgets_iterations=[int(n) for n in sw.budgets_iterations],
                                   budgets_seconds=[float(t) for t in sw.budgets_seconds], baseline=sw.baseline,
                                   baseline_iterations=int(sw.baseline_iterations))
    return out


def rows(exp: Experiment, results: list[dict]) -> list[dict]:
    """Per run and checkpoint one ``kind = "checkpoint"`` row, then per run one ``kind = "summary"`` row."""
    out = []
    for (sl, cr, rank, run), x in zip(_index(exp), results):
        for j, it in enumerate(x["iteration"]):
            out.append({"kind": "checkpoint", "scene": sl, "width": cr[0], "height": cr[1], "rank": rank,
                        "run": run_label(run), "method": x["method"], "init": x["init"], "iteration": it,
                        "seconds_cumulative": x["seconds"][j], "clean_psnr_db": x["clean_psnr_db"][j],
                        "clean_psnr_se_db": x["clean_psnr_se_db"][j], "psnr_db": x["psnr_db"][j],
                        "energy": x["energy"][j], "replay_energy_rel": x["replay_energy_rel"][j],
                        "target_noise_psnr_db": x["target_noise_psnr_db"]})
    res = dict(zip([(sl, cr, r, run_label(run)) for sl, cr, r, run in _index(exp)], results))
    for (sl, cr, rank), summ in _summaries(exp, results).items():
        for s in summ:
            x = res[(sl, cr, rank, s["label"])]
            out.append({"kind": "summary", "scene": sl, "width": cr[0], "height": cr[1], "rank": rank,
                        "run": s["label"], "method": x["method"], "init": x["init"],
                        **{k: v for k, v in s.items() if k != "label"},
                        "start_seconds": x["start_seconds"], "compile_seconds": x["compile_seconds"],
                        "seconds_per_iteration_median": x["seconds_per_iteration_median"],
                        "final_clean_psnr_db": x["clean_psnr_db_final"],
                        "target_noise_psnr_db": x["target_noise_psnr_db"]})
    return out


# ----------------------------------------------------------------------------- figure
def plot(exp: Experiment, rows: list[dict], results: list[dict]):
    from ...plotting.time_to_quality import plot_time_to_quality

    sw = sweep_of(Sweep, exp)
    ranks = sorted({int(r) for r in sw.ranks})
    main = int(sw.main_rank) if int(sw.main_rank) in ranks else ranks[len(ranks) // 2]
    panels = []
    summ = _summaries(exp, results)
    for (sl, cr, rank), runs in _groups(exp, results).items():
        if rank != main:
            continue
        panels.append({"title": f"{sl}, {cr[0]}×{cr[1]}, T = {rank}",
                       "runs": [{"label": lab, "seconds": x["seconds"], "psnr_db": x["clean_psnr_db"]} for lab, x in runs],
                       "levels": [summ[(sl, cr, rank)][0][f"level{_pct(q)}_db"] for q in sw.levels],
                       "level_labels": [f"{_pct(q)} %" for q in sw.levels],
                       "baseline_db": summ[(sl, cr, rank)][0]["baseline_psnr_db"],
                       "baseline_label": f"{sw.baseline}, {sw.baseline_iterations} iterations"})
    q = max(float(v) for v in sw.levels)
    bars = []
    for (sl, cr, rank), summ_rows in summ.items():
        bars.append({"group": f"{sl}\n{cr[0]}×{cr[1]}", "rank": rank,
                     "values": {s["label"]: s[f"seconds_to_{_pct(q)}"] for s in summ_rows}})
    labels = [run_label(r) for r in _runs(exp)]
    fig, _ = plot_time_to_quality(panels, bars, labels=labels, bar_ylabel=f"wall time to {_pct(q)} % level (s)",
                                  title=exp.title or "Time to quality")
    return fig


def _score_view(results: list[dict]) -> list[dict]:
    """Results as :func:`._common.score_note` reads them: one standard error per case (the largest
    over its checkpoints, NaN-free) and the targets' noise PSNR."""
    out = []
    for x in results:
        se = [float(v) for v in x["clean_psnr_se_db"] if v is not None and math.isfinite(float(v))]
        out.append({"target_noise_psnr_db": x["target_noise_psnr_db"], "clean_psnr_se_db": max(se) if se else None})
    return out


def caption(exp: Experiment, rows: list[dict], results: list[dict]) -> str:
    sw = sweep_of(Sweep, exp)
    q = max(float(v) for v in sw.levels)
    crit = [r for r in rows if r.get("kind") == "summary" and r["rank"] == int(sw.main_rank)
            and r["run"] != sw.baseline and np.isfinite(r["ratio_to_baseline"])]
    best = min(crit, key=lambda r: r["ratio_to_baseline"]) if crit else None
    crit_s = ""
    own = [r for r in rows if r.get("kind") == "summary" and r["rank"] == int(sw.main_rank) and r["run"] == sw.baseline
           and np.isfinite(r["ratio_to_baseline"]) and r["ratio_to_baseline"] < 0.999]

    def where(r):
        return f"{r['scene']}, {r['width']}×{r['height']}"

    if own:
        crit_s += (f" The clean PSNR of {sw.baseline} itself peaks before {sw.baseline_iterations} iterations (the masks "
                   f"then fit the targets' noise): at T = {sw.main_rank} it first reaches its "
                   f"{sw.baseline_iterations}-iteration value at "
                   f"{', '.join(format(r['ratio_to_baseline'], '.2f') + '× (' + where(r) + ')' for r in own)} of its "
                   f"time; the CSV columns *_vs_targets give the same test on the PSNR against the targets (the "
                   f"solver's objective).")
    if best is not None:
        crit_s += (f" Fastest to {sw.baseline}'s {sw.baseline_iterations}-iteration clean PSNR at T = {sw.main_rank}: "
                  f"{best['run']} ({where(best)}) in {best['ratio_to_baseline']:.2f}× {sw.baseline}'s time "
                  f"(median-based {best['ratio_to_baseline_median']:.2f}×; the issue asks ≤ 0.2×).")
    vt = [r for r in crit if np.isfinite(r.get("ratio_to_baseline_vs_targets", np.nan))]
    if vt:
        b = min(vt, key=lambda r: r["ratio_to_baseline_vs_targets"])
        crit_s += (f" Against the targets: {b['run']} ({where(b)}) in {b['ratio_to_baseline_vs_targets']:.2f}× "
                   f"(median-based {b['ratio_to_baseline_median_vs_targets']:.2f}×).")
    extra = (f"Top: PSNR against wall time (log axis) at T = {sw.main_rank}, one curve per run (method/start), "
             f"points at the checkpoint iterations {list(_checkpoints(exp))} (and the start at the time it took "
             f"to compute it). Wall time: the sum of the timed run's per-iteration seconds on this machine's CPU "
             f"(Dr.Jit LLVM), after a 2-iteration warm-up that compiles the kernels, every method through its own "
             f"registered core (exact, paper-shader and mm-jacobi frozen with dr.freeze, adam-ad and apg-ad traced "
             f"per iteration on Dr.Jit AD, reusing compiled kernels); no scoring inside the timed run (the masks "
             f"at each checkpoint come from an untimed replay from the same start; CSV replay_energy_rel: its "
             f"energy's relative difference to the timed run's). Dashed lines: the quality levels, a fraction q "
             f"of the dB gain from the seeded random start (floor) to the best PSNR any run reaches in the group, "
             f"level = floor + q·(best − floor); dotted: {sw.baseline}'s {sw.baseline_iterations}-iteration PSNR. "
             f"Bottom: wall time to the "
             f"{_pct(q)} % level per run for every rank (× near the top: not reached within "
             f"{exp.factorize.iterations} iterations). Crossings are linear interpolations between checkpoints; "
             f"CSV summary rows give iterations/seconds to each level, PSNR at {list(sw.budgets_iterations)} "
             f"iterations and at {list(sw.budgets_seconds)} s, and the time to {sw.baseline}'s "
             f"{sw.baseline_iterations}-iteration PSNR and its ratio.{crit_s} {score_note(exp, _score_view(results))} "
             f"{brightness_note(results)}")
    from ..config import Scene
    groups = sorted({(sl, cr, r) for sl, cr, r, _ in _index(exp)})
    scenes = dict(_scenes(exp))
    targets = "; ".join(f"{Scene.of(scenes[sl], where=_where(exp)).describe()} at "
                        + ", ".join(f"{cr[0]}×{cr[1]} T = {r}" for s2, cr, r in groups if s2 == sl)
                        for sl in dict.fromkeys(sl for sl, _, _ in groups))
    return std_caption(exp, extra, crops=sorted({cr for _, cr, _ in groups}),
                       methods=[run_label(r) for r in _runs(exp)], targets=targets)


def extra(exp: Experiment, rows: list[dict], results: list[dict]) -> dict:
    sw = sweep_of(Sweep, exp)
    return {"levels_definition": "level_q = floor + q (best - floor) in dB; floor: clean PSNR of the seeded random "
                                 "start; best: highest clean PSNR any run reaches in the (scene, crop, rank) group",
            "baseline": sw.baseline, "baseline_iterations": int(sw.baseline_iterations),
            "checkpoints": list(_checkpoints(exp))}
