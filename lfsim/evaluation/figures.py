"""Figure families: from an experiment config to cases, a sweep, a figure and its data files.

Each family is a function ``build(exp, ctx) -> dict`` registered in :data:`FAMILIES` under the
name an experiment file gives in ``figure = "..."``. It turns the config into cases
(:mod:`lfsim.evaluation.cases`), runs them with :func:`lfsim.evaluation.sweep.run_sweep`, draws
the figure with :mod:`lfsim.plotting` and writes, through :func:`write_outputs`,

* ``<out>/<name>.png`` and ``<out>/<name>.svg`` — the figure, setup in the caption;
* ``<out>/<name>.csv`` — the plotted numbers, one row per point;
* ``<out>/<name>.json`` — the same rows plus the exact (merged) setup and run metadata.

Case results are cached under ``<out>/cases/<name>/`` so re-running resumes.
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._files import atomic_write_json, atomic_write_text
from .cases import base_case, clean_scene, conventional_views_for_fov, head_at_angle, run_case
from .config import Experiment, deep_merge
from .sweep import json_clean, run_sweep

__all__ = ["FAMILIES", "RunContext", "run_experiment", "write_outputs", "pareto_front"]


@dataclass
class RunContext:
    """Where and how to run: output folder, Dask scheduler address, threads, progress bars."""

    out: Path
    scheduler: str | None = None
    workers: int = 1
    progress: bool = True
    inline: bool = False

    def sweep(self, exp: Experiment, cases: list[dict], fn=run_case) -> list[dict]:
        store = self.out / "cases" / (exp.name + ("-quick" if exp.quick else ""))
        return run_sweep(cases, fn, store=store, scheduler=self.scheduler, workers=self.workers,
                         progress=self.progress, desc=exp.name, inline=self.inline)


# ----------------------------------------------------------------------------- outputs
def _caption(exp: Experiment, extra: str = "", *, crops=None, methods=None) -> str:
    from ..plotting.style import NATIVE_PITCH_NOTE

    cfg = exp.config
    parts = [cfg.get("caption", "")]
    disp = cfg.get("display", {})
    if crops:
        parts.append(f"Display: {', '.join(f'{w}×{h}' for w, h in crops)} px, each a {NATIVE_PITCH_NOTE}.")
    elif "crop" in disp:
        parts.append(f"Display: {disp['crop'][0]}×{disp['crop'][1]} px {NATIVE_PITCH_NOTE}.")
    scene = cfg.get("scene", {})
    if scene:
        src = scene.get("source", "synthetic")
        what = (f"rendered scene '{scene.get('name', 'glasses')}'" if src == "render" else
                f"analytic textured planes at {scene.get('depths_cm', [-3.0, 0.0, 2.0])} cm" if src == "synthetic"
                else f"constant target {scene.get('value', 0.5)}")
        parts.append(f"Targets: {what}.")
    fact = cfg.get("factorize", {})
    if "beta_paper" in fact and "β_paper" not in extra:           # not twice (_brightness_note)
        parts.append(f"β_paper = {fact['beta_paper']:g} (lfsim β = β_paper/T, e.g. {fact['beta_paper'] / 4:g} at T = 4).")
    if fact:
        its = f", {fact['iterations']} iterations" if "iterations" in fact else ""
        names = ", ".join(methods) if methods else fact.get("method", "exact")
        parts.append(f"Method{'s' if methods and len(methods) > 1 else ''} {names}{its}.")
    if extra:
        parts.append(extra)
    if exp.quick:
        parts.append("[--quick: reduced setup]")
    return " ".join(p for p in parts if p)


def _csv_text(rows: list[dict]) -> str:
    cols = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    return buf.getvalue()


def write_outputs(exp: Experiment, ctx: RunContext, fig, rows: list[dict], *, caption: str,
                  extra: dict | None = None) -> dict:
    """Write the figure (PNG + SVG), its rows (CSV) and rows + setup (JSON); return the paths."""
    from .. import __version__
    from ..plotting.style import add_caption, save_figure

    stem = ctx.out / exp.name
    add_caption(fig, caption)
    paths = save_figure(fig, stem)
    atomic_write_text(stem.with_suffix(".csv"), _csv_text(rows))
    record = {"name": exp.name, "figure": exp.figure, "quick": exp.quick, "caption": caption,
              "setup": exp.config, "source": str(exp.path) if exp.path else None,
              "lfsim_version": __version__, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
              "rows": rows, "extra": extra or {}}
    atomic_write_json(stem.with_suffix(".json"), json_clean(record))
    return {"png": str(paths[0]), "svg": str(paths[1]), "csv": str(stem.with_suffix(".csv")),
            "json": str(stem.with_suffix(".json"))}


# ----------------------------------------------------------------------------- helpers
def _case_variants(exp: Experiment) -> list[tuple[str, dict]]:
    """(label, base case) for each entry of ``sweep.configs`` (or the base config alone)."""
    base = base_case(exp.config)
    configs = exp.section("sweep").get("configs") or [{"label": "default"}]
    out = []
    for c in configs:
        over = {k: v for k, v in c.items() if k != "label"}
        case = deep_merge(base, over)
        if "scene" in case:
            case["scene"] = clean_scene(case["scene"])
        out.append((c.get("label", "default"), case))
    return out


def _with(case: dict, **sections) -> dict:
    out = dict(case)
    for sec, vals in sections.items():
        if isinstance(vals, dict):
            out[sec] = {**out.get(sec, {}), **vals}
        else:
            out[sec] = vals
    return out


def _brightness_note(results: list[dict]) -> str:
    b = sorted({(round(r["beta"], 6), round(r["beta_paper"], 6), r.get("rank")) for r in results if "beta" in r})
    if not b:
        return ""
    bp = sorted({y for _, y, _ in b})
    lo, hi = min(x for x, _, _ in b), max(x for x, _, _ in b)
    span = f"{lo:.3g}" if lo == hi else f"{lo:.3g}–{hi:.3g}"
    return (f"Brightness: β_paper = {', '.join(f'{v:g}' for v in bp)} (sum convention), i.e. perceived brightness "
            f"lfsim β = β_paper/T = {span}.")


# ----------------------------------------------------------------------------- Fig. 6(a)
def build_rank(exp: Experiment, ctx: RunContext) -> dict:
    """PSNR vs. rank for several tracked configurations (paper Fig. 6(a))."""
    from ..plotting.psnr import plot_psnr_vs_rank

    ranks = exp.section("sweep").get("ranks", list(range(1, 9)))
    variants = _case_variants(exp)
    cases = [_with(c, factorize={"rank": int(r)}) for _, c in variants for r in ranks]
    res = ctx.sweep(exp, cases)
    rows, series = [], {}
    for i, (label, _) in enumerate(variants):
        ys = []
        for j, r in enumerate(ranks):
            x = res[i * len(ranks) + j]
            ys.append(x["psnr_db"])
            rows.append({"config": label, "rank": r, "psnr_db": x["psnr_db"], "beta": x["beta"],
                         "beta_paper": x["beta_paper"], "perceived_mean": x["perceived_mean"],
                         "views": x["views"], "nz": x["nz"], "model": cases[i * len(ranks) + j].get("stack", {}).get("model", "ideal"),
                         "factorize_s": x["seconds"]["factorize"]})
        series[label] = ys
    fig, ax = plot_psnr_vs_rank(ranks, series, title=exp.config.get("title", "PSNR vs. rank (tracked)"))
    return write_outputs(exp, ctx, fig, rows, caption=_caption(exp, _brightness_note(res)))


# ----------------------------------------------------------------------------- Fig. 6(b)
def build_fov(exp: Experiment, ctx: RunContext) -> dict:
    """PSNR vs. horizontal FOV: conventional view grid vs. tracked viewer at FOV/2 (Fig. 6(b))."""
    from ..plotting.psnr import plot_psnr_vs_fov

    sw = exp.section("sweep")
    fovs = sw.get("fovs_deg", [5, 20, 35, 50, 65, 80, 95, 110])
    vmin, vmax = sw.get("views_min", 8), sw.get("views_max", 216)
    base = base_case(exp.config)
    dist = base.get("viewer", {}).get("distance_cm", 75.0)
    conv, track, nviews = [], [], []
    for f in fovs:
        n = conventional_views_for_fov(f, views_min=vmin, views_max=vmax)
        nviews.append(n)
        conv.append(_with(base, mode="conventional", conventional={"fov_deg": float(f), "views": n},
                          viewer={"distance_cm": dist}))
        track.append(_with(base, mode="tracked", viewer={"head_cm": head_at_angle(f / 2.0, dist)}))
    res = ctx.sweep(exp, conv + track)
    rc, rt = res[:len(fovs)], res[len(fovs):]
    rows = [{"fov_deg": f, "conventional_views": n, "conventional_psnr_db": a["psnr_db"],
             "tracked_psnr_db": b["psnr_db"], "tracked_head_angle_deg": f / 2.0,
             "conventional_nz": a["nz"], "tracked_nz": b["nz"], "beta": a["beta"], "beta_paper": a["beta_paper"],
             "rank": a["rank"]} for f, n, a, b in zip(fovs, nviews, rc, rt)]
    fig, ax = plot_psnr_vs_fov(fovs, [r["psnr_db"] for r in rc], [r["psnr_db"] for r in rt], views=nviews,
                               title=exp.config.get("title", "PSNR vs. field of view"))
    extra = (f"Conventional: views grow linearly {vmin} → {vmax} over 5°–110°, PSNR averaged over all views; "
             f"tracked: head at FOV/2 from the normal, {dist:g} cm away. {_brightness_note(res)}")
    return write_outputs(exp, ctx, fig, rows, caption=_caption(exp, extra))


# ----------------------------------------------------------------------------- Fig. 7
def build_depth(exp: Experiment, ctx: RunContext) -> dict:
    """PSNR vs. scene depth offset, tracked vs. conventional, ranks (Fig. 7) + perceived views."""
    from ..plotting.psnr import plot_psnr_vs_depth

    sw = exp.section("sweep")
    offsets = sw.get("depth_offsets_cm", [-75, -50, -25, 0, 25, 50])
    ranks = sw.get("ranks", [1, 2, 4, 6, 8])
    show = sw.get("show_depths_cm", [offsets[0], 0.0, offsets[-1]])
    show_rank = sw.get("show_rank", 4)
    base = base_case(exp.config)
    # the sweep axis is the scene centre's z (the paper's measure); the scene parameter moves the
    # scene, whose centre sits at scene.center_cm when the parameter is 0
    center0 = float(base.get("scene", {}).get("center_cm", 0.0))
    conv_cfg = exp.section("conventional") or {"fov_deg": 10.0, "views": conventional_views_for_fov(10.0)}
    cases, index = [], []
    for mode in ("tracked", "conventional"):
        for r in ranks:
            for d in offsets:
                c = _with(base, mode=mode, factorize={"rank": int(r)}, scene={"depth_offset_cm": float(d) - center0})
                if mode == "conventional":
                    c["conventional"] = dict(conv_cfg)
                if r == show_rank and any(abs(d - s) < 1e-9 for s in show):
                    c["keep"] = ["perceived"]
                cases.append(c)
                index.append((mode, r, d))
    res = ctx.sweep(exp, cases)
    rows, series, images = [], {}, {}
    for (mode, r, d), x in zip(index, res):
        series.setdefault((mode, r), []).append(x["psnr_db"])
        rows.append({"mode": mode, "rank": r, "depth_offset_cm": d, "scene_param_offset_cm": d - center0,
                     "psnr_db": x["psnr_db"], "beta": x["beta"],
                     "beta_paper": x["beta_paper"], "views": x["views"]})
        if "arrays" in x:
            # the view nearest the centre: tracked left eye / conventional middle view
            k = 0 if mode == "tracked" else x["arrays"]["perceived"].shape[0] // 2
            images[(mode, d)] = x["arrays"]["perceived"][k] / x["beta"]
    fig, ax = plot_psnr_vs_depth(offsets, series, images=images,
                                 title=exp.config.get("title", "PSNR vs. scene depth"))
    extra = (f"Depth offset = z of the scene centre (scene centre {center0:+g} cm at parameter 0). "
             f"Conventional: {conv_cfg.get('views')} views over {conv_cfg.get('fov_deg')}°; tracked: 2 eyes. "
             f"Images: perceived views (÷β) at rank {show_rank}. {_brightness_note(res)}")
    return write_outputs(exp, ctx, fig, rows, caption=_caption(exp, extra))


# ----------------------------------------------------------------------------- speed vs accuracy
def pareto_front(points) -> np.ndarray:
    """Indices of the Pareto-optimal points (min cost, max value) of ``points`` (M, 2) = (cost, value).

    A point is on the front if no other point has lower-or-equal cost and higher-or-equal value
    with at least one strict. NaN points are never on the front. Sorted by cost.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    ok = np.all(np.isfinite(p), axis=1)
    idx = [i for i in np.nonzero(ok)[0]
           if not np.any(ok & (p[:, 0] <= p[i, 0]) & (p[:, 1] >= p[i, 1])
                         & ((p[:, 0] < p[i, 0]) | (p[:, 1] > p[i, 1])))]
    return np.asarray(sorted(idx, key=lambda i: (p[i, 0], -p[i, 1])), dtype=int)


# ----------------------------------------------------------------------------- Fig. 2
def build_weights(exp: Experiment, ctx: RunContext) -> dict:
    """W for a small display: conventional view grid vs. tracked views at two position sets (Fig. 2)."""
    from ..geometry import Display, eyes_from_head
    from ..plotting.weights import plot_weight_matrices
    from ..weights import conventional_weights, tracked_weights

    sw = exp.section("sweep")
    w, h = sw.get("resolution", [100, 100])
    display = Display.prototype().crop(int(w), int(h))
    conv = exp.section("conventional") or {"fov_deg": 30.0, "vfov_deg": 30.0, "views": 40, "vviews": 40}
    dist = exp.section("viewer").get("distance_cm", 75.0) / 100.0
    ipd = exp.section("viewer").get("ipd_cm", 6.5) / 100.0
    panels, rows = [], []
    wc = conventional_weights((conv.get("fov_deg", 30.0), conv.get("vfov_deg", 30.0)),
                              (conv.get("views", 40), conv.get("vviews", 40)), dist, display)
    f, r = wc.pairs()
    label = (f"conventional: {conv.get('views', 40)}×{conv.get('vviews', 40)} views over "
             f"{conv.get('fov_deg', 30.0):g}°×{conv.get('vfov_deg', 30.0):g}°")
    panels.append({"label": label, "front": f, "rear": r, "nz": wc.nz})
    rows.append({"panel": label, "views": int(wc.eyes.shape[0]), "nz": wc.nz, "fraction": wc.fraction})
    for vs in sw.get("view_sets_cm", [{"label": "tracked set A", "heads_cm": [[-10.0, 0.0, 75.0], [10.0, 0.0, 75.0]]}]):
        eyes = np.concatenate([eyes_from_head(np.asarray(hd) / 100.0, ipd) for hd in vs["heads_cm"]])
        wt = tracked_weights(eyes, display)
        f, r = wt.pairs()
        label = f"tracked: {len(eyes)} views, {vs.get('label', '')}"
        panels.append({"label": label, "front": f, "rear": r, "nz": wt.nz})
        rows.append({"panel": label, "views": int(len(eyes)), "nz": wt.nz, "fraction": wt.fraction,
                     "heads_cm": ";".join(",".join(f"{x:g}" for x in hd) for hd in vs["heads_cm"])})
    fig, axes = plot_weight_matrices(panels, w * h, bins=int(min(400, w * h)),
                                     title=exp.config.get("title", "Weight matrix W"))
    extra = (f"Display {w}×{h} px, a native-pitch crop of the prototype panel; rows of W = rear pixels, columns = front pixels; "
             f"a ray constrains the pair of pixels it crosses (nearest pixel per layer). Viewer distance {dist * 100:g} cm.")
    return write_outputs(exp, ctx, fig, rows, caption=(exp.config.get("caption", "") + " " + extra).strip())


# ----------------------------------------------------------------------------- Fig. 1
def build_patterns(exp: Experiment, ctx: RunContext) -> dict:
    """The T front and rear patterns for one perspective and the two perceived views (Fig. 1)."""
    from ..plotting.patterns import plot_patterns

    case = base_case(exp.config)
    case["keep"] = ["perceived", "masks"]
    case.setdefault("factorize", {}).setdefault("rank", 4)
    (x,) = ctx.sweep(exp, [case])
    a = x["arrays"]
    perceived = a["perceived"] / x["beta"]
    labels = ["left eye", "right eye"][:perceived.shape[0]]
    fig, axes = plot_patterns(a["front"], a["rear"], perceived, a["targets"], labels=labels,
                              psnr_db=x["psnr_views_db"], title=exp.config.get("title", "Layer patterns"))
    rows = [{"view": lab, "psnr_db": p, "beta": x["beta"], "beta_paper": x["beta_paper"], "rank": x["rank"],
             "front_mean_transmittance": float(np.mean(a["front"])), "rear_mean_transmittance": float(np.mean(a["rear"])),
             "perceived_mean": x["perceived_mean"], "target_mean": x["target_mean"]}
            for lab, p in zip(labels, x["psnr_views_db"])]
    model = case.get("stack", {}).get("model", "ideal")
    extra = (f"Masks shown sRGB-encoded (transmittance); perceived views through the '{model}' stack rung, "
             f"divided by β = {x['beta']:g} (β_paper = {x['beta_paper']:g}) to compare with the targets.")
    return write_outputs(exp, ctx, fig, rows, caption=_caption(exp, extra))


# ----------------------------------------------------------------------------- Fig. 3
def _positions_for_fov(target_h: float, target_v: float, ncols: int, nrows: int, dist: float, display, ipd: float,
                       v_center: float = 0.0):
    """Head angles (deg) on a ncols × nrows grid whose eyes span ``target`` FOV (paper's measure);
    the rows are centred on the vertical angle ``v_center`` (deg, + up)."""
    from ..geometry import perceived_fov_deg
    from .cases import viewer_eyes

    def fov_of(th, ph):
        heads = [head_at_angle(a, dist, v_center + b) for a in (-th, th) for b in (-ph, ph)]
        eyes = np.concatenate([viewer_eyes({"head_cm": h, "ipd_cm": ipd}) for h in heads])
        return perceived_fov_deg(eyes, display)

    def solve(axis, target, other):
        """Bisect one angle so that the FOV along ``axis`` hits ``target`` with the other angle fixed."""
        def val(a):
            return fov_of(a, other)[0] if axis == 0 else fov_of(other, a)[1]

        lo, hi = 0.0, 85.0
        if val(0.0) >= target:
            return 0.0
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if val(mid) < target else (lo, mid)
        return 0.5 * (lo + hi)

    th, ph = 0.0, 0.0
    for _ in range(8):                       # the two angles interact (heads on a sphere): iterate
        th = solve(0, target_h, ph)
        ph = solve(1, target_v, th) if nrows > 1 else 0.0
    cols = np.linspace(-th, th, ncols) if ncols > 1 else np.zeros(1)
    rows = v_center + (np.linspace(ph, -ph, nrows) if nrows > 1 else np.zeros(1))
    return cols, rows


def build_wide_fov(exp: Experiment, ctx: RunContext) -> dict:
    """Perceived views from viewer positions spanning ~100°×40° (paper's FOV measure), tracked
    (re-optimised per position) vs. a conventional display optimised once for its ~10° cone (Fig. 3)."""
    from ..geometry import conventional_eyes, perceived_fov_deg
    from ..plotting.patterns import plot_view_grid
    from .cases import case_display, viewer_eyes

    sw = exp.section("sweep")
    base = base_case(exp.config)
    viewer = base.get("viewer", {})
    dist, ipd = viewer.get("distance_cm", 75.0), viewer.get("ipd_cm", 6.5)
    display = case_display(base)
    th, tv = sw.get("target_fov_deg", [100.0, 40.0])
    cols, rows_deg = _positions_for_fov(th, tv, int(sw.get("columns", 5)), 3 if tv > 0 else 1, dist, display, ipd,
                                        float(sw.get("v_center_deg", 0.0)))
    heads = [[head_at_angle(a, dist, b) for a in cols] for b in rows_deg]
    tracked = [_with(base, mode="tracked", viewer={"head_cm": h}, keep=["perceived"]) for row in heads for h in row]
    conv_cfg = exp.section("conventional") or {"fov_deg": 10.0, "vfov_deg": 10.0, "views": 5, "vviews": 5}
    flat_heads = [h for row in heads for h in row]
    conv = _with(base, mode="conventional", conventional=dict(conv_cfg), viewer={"distance_cm": dist},
                 evaluate={"heads_cm": flat_heads}, keep=["perceived"])
    res = ctx.sweep(exp, tracked + [conv])
    rt, rc = res[:-1], res[-1]
    all_eyes = np.concatenate([viewer_eyes({"head_cm": h, "ipd_cm": ipd}) for h in flat_heads])
    fov_h, fov_v = perceived_fov_deg(all_eyes, display)
    conv_fov = perceived_fov_deg(conventional_eyes(
        (conv_cfg.get("fov_deg", 10.0), conv_cfg.get("vfov_deg", 10.0)),
        (conv_cfg.get("views", 5), conv_cfg.get("vviews", 5)), dist / 100.0), display)
    nr, nc = len(rows_deg), len(cols)
    imgs, notes, rows = [], [], []
    for r in range(nr):
        for mode in ("tracked", "conventional"):
            line_i, line_n = [], []
            for c in range(nc):
                k = r * nc + c
                if mode == "tracked":
                    x = rt[k]
                    img, p = x["arrays"]["perceived"][0] / x["beta"], x["psnr_views_db"][0]
                else:
                    img, p = rc["arrays"]["perceived"][2 * k] / rc["beta"], rc["psnr_views_db"][2 * k]
                line_i.append(img)
                line_n.append(f"{p:.1f} dB")
                rows.append({"mode": mode, "h_angle_deg": float(cols[c]), "v_angle_deg": float(rows_deg[r]),
                             "head_cm": ",".join(f"{v:.2f}" for v in heads[r][c]), "psnr_left_db": p,
                             "psnr_mean_db": float(np.mean(x["psnr_views_db"])) if mode == "tracked"
                             else float(np.mean(rc["psnr_views_db"][2 * k:2 * k + 2])),
                             "beta": rc["beta"], "beta_paper": rc["beta_paper"]})
            imgs.append(line_i)
            notes.append(line_n)
    row_labels = [f"{m}\n{rows_deg[r]:+.0f}° vert." for r in range(nr) for m in ("tracked", "conventional")]
    col_labels = [f"{a:+.0f}° horiz." for a in cols]
    model = base.get("stack", {}).get("model", "ideal")
    fig, axes = plot_view_grid(imgs, row_labels=row_labels, col_labels=col_labels, notes=notes,
                               title=f"{exp.config.get('title', 'Wide field of view')}: perceived FOV "
                                     f"{fov_h:.0f}°×{fov_v:.0f}° (tracked) vs. {conv_fov[0]:.0f}°×{conv_fov[1]:.0f}° "
                                     f"(conventional cone)")
    extra = (f"Perceived views (left eye, ÷β) through the '{model}' stack rung. FOV measured as the paper defines "
             f"it (§3.3: angle between the most oblique rays from opposite sides seen by the viewers, over all "
             f"eye positions and display corners): tracked {fov_h:.1f}°×{fov_v:.1f}°. Conventional display: "
             f"{conv_cfg.get('views', 5)}×{conv_cfg.get('vviews', 5)} views over {conv_cfg.get('fov_deg', 10.0):g}°×"
             f"{conv_cfg.get('vfov_deg', 10.0):g}° optimised once (instantaneous cone, measured "
             f"{conv_fov[0]:.1f}°×{conv_fov[1]:.1f}° incl. the display's own extent), seen from the same positions.")
    return write_outputs(exp, ctx, fig, rows, caption=_caption(exp, extra),
                         extra={"perceived_fov_deg": [fov_h, fov_v], "conventional_fov_deg": list(conv_fov),
                                "h_angles_deg": cols.tolist(), "v_angles_deg": rows_deg.tolist()})


# ----------------------------------------------------------------------------- speed vs. accuracy
def build_speed(exp: Experiment, ctx: RunContext) -> dict:
    """PSNR vs. wall time and vs. iteration for every method × rank × resolution; Pareto front;
    the cost of each stack model rung."""
    from ..factorization import METHODS
    from ..plotting.speed import plot_speed_accuracy

    sw = exp.section("sweep")
    methods = sw.get("methods") or sorted(METHODS)
    ranks = sw.get("ranks", [2, 4, 8])
    crops = sw.get("crops") or [{"label": "", "crop": exp.section("display").get("crop", [240, 135])}]
    base = base_case(exp.config)
    cases, index = [], []
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"{exp.path or exp.name}: [sweep] methods: {m!r} is not registered "
                             f"(known: {', '.join(sorted(METHODS))})")
        for r in ranks:
            for cr in crops:
                cases.append(_with(base, factorize={"method": m, "rank": int(r)}, display={"crop": list(cr["crop"])},
                                   warmup=True))
                index.append((m, r, tuple(cr["crop"])))
    models = sw.get("models", [])
    if models:
        cases.append(_with(base, kind="rung_cost", models=list(models)))
    res = ctx.sweep(exp, cases)
    runs, rows, finals = [], [], []
    for (m, r, cr), x in zip(index, res):
        h = x["history"]
        secs = np.cumsum(h["seconds"]).tolist()
        label = f"{m}, T = {r}, {cr[0]}×{cr[1]}"
        runs.append({"label": label, "seconds": secs, "iteration": h["iteration"], "psnr_db": h["psnr_db"]})
        finals.append((secs[-1] if secs else np.nan, h["psnr_db"][-1] if h["psnr_db"] else np.nan))
        for it, sec, p, e in zip(h["iteration"], secs, h["psnr_db"], h["energy"]):
            rows.append({"method": m, "rank": r, "width": cr[0], "height": cr[1], "iteration": it,
                         "seconds_cumulative": sec, "psnr_db": p, "energy": e,
                         "compile_seconds": x["seconds"].get("warmup")})
    front = pareto_front(finals)
    pareto = [finals[i] for i in front]
    for i in front:
        m, r, cr = index[i]
        rows.append({"method": m, "rank": r, "width": cr[0], "height": cr[1], "pareto": True,
                     "seconds_cumulative": finals[i][0], "psnr_db": finals[i][1]})
    rungs = res[-1]["rungs"] if models else None
    for rg in rungs or []:
        rows.append({"model": rg["model"], "simulate_seconds": rg["seconds"], "psnr_db": rg["psnr_db"]})
    fig, axes = plot_speed_accuracy(runs, pareto=pareto, rungs=rungs,
                                    title=exp.config.get("title", "Speed vs. accuracy"))
    extra = ("Wall time on this machine's CPU (Dr.Jit LLVM backend), cumulative per iteration, after a 2-iteration "
             "warm-up run that compiles the kernels (compile time: CSV column compile_seconds). Stars: Pareto-optimal "
             f"final states (no other run is both faster and better). {_brightness_note(res[:len(index)])}")
    return write_outputs(exp, ctx, fig, rows, caption=_caption(exp, extra, crops=sorted({c for _, _, c in index}),
                                                                 methods=methods),
                         extra={"pareto": [{"method": index[i][0], "rank": index[i][1], "crop": list(index[i][2]),
                                            "seconds": finals[i][0], "psnr_db": finals[i][1]} for i in front]})


# ----------------------------------------------------------------------------- tracking sequence
def build_tracking(exp: Experiment, ctx: RunContext) -> dict:
    """Warm-started tracking: PSNR per frame for k iterations per frame along a moving-head path."""
    from ..plotting.tracking import plot_tracking_sequence

    sw = exp.section("sweep")
    ks = sw.get("k_iterations", [1, 2, 5, 10])
    seq = {"path_cm": list(sw.get("path_cm", [-15.0, 15.0])), "frames": int(sw.get("frames", 12)),
           "cold_iterations": int(sw.get("cold_iterations", 100))}
    base = base_case(exp.config, kind="sequence")
    kmax = int(max(ks))
    cases = [_with(base, sequence={**seq, "k": int(k)}) for k in ks]
    # references: a converged cold start at every frame, and a cold start with the same budget as the largest k
    cases.append(_with(base, sequence={**seq, "k": seq["cold_iterations"], "cold": True}))
    cases.append(_with(base, sequence={**seq, "k": kmax, "cold": True, "cold_iterations": kmax}))
    res = ctx.sweep(exp, cases)
    xs = res[0]["head_x_cm"]
    series = {f"k = {k} warm iterations/frame": r["psnr_frames_db"] for k, r in zip(ks, res)}
    series[f"cold start, {kmax} iterations/frame (same budget)"] = res[-1]["psnr_frames_db"]
    flicker = {f"k = {k}": r["flicker"] for k, r in zip(ks, res)}
    flicker[f"cold, {kmax} it."] = res[-1]["flicker"]
    ref = res[-2]["psnr_frames_db"]
    rows = []
    for k, r in zip(ks + ["cold", f"cold-{kmax}"], res):
        for f, (x, p) in enumerate(zip(xs, r["psnr_frames_db"])):
            rows.append({"k": k, "frame": f, "head_x_cm": x, "psnr_db": p,
                         "flicker": r["flicker"][f - 1] if f > 0 else None, "frame_seconds": r["frame_seconds"][f]})
    fig, axes = plot_tracking_sequence(xs, series, flicker=flicker, reference=ref,
                                       title=exp.config.get("title", "Warm-started tracking"))
    step = abs(xs[1] - xs[0]) if len(xs) > 1 else 0.0
    extra = (f"Head moves {xs[0]:g} → {xs[-1]:g} cm in x ({step:.2g} cm/frame) at "
             f"{base.get('viewer', {}).get('distance_cm', 75.0):g} cm; frame 0 cold-started with "
             f"{seq['cold_iterations']} iterations, then k warm-started iterations per frame from the previous masks "
             f"(paper §4.2.1). Dashed: {seq['cold_iterations']} iterations from a random init at every frame. "
             f"{_brightness_note(res)}")
    return write_outputs(exp, ctx, fig, rows, caption=_caption(exp, extra))


# ----------------------------------------------------------------------------- Fig. 5
def build_panel(exp: Experiment, ctx: RunContext) -> dict:
    """One simulated TN panel seen on-axis, off-axis, and off-axis after the paper's per-pixel
    angle-dependent correction (Fig. 5), with the luminance and colour error of each view."""
    from ..geometry import Display
    from ..plotting.panel import plot_fig5
    from ..stack import LCDStack
    from ..stack.characterize import fit_panel_falloff, panel_view, make_test_card

    sw = exp.section("sweep")
    w, h = sw.get("resolution", [192, 108])
    viewer = exp.section("viewer")
    eye_cm = viewer.get("head_cm", [35.0, 15.0, 60.0])
    quick = exp.quick
    stack = LCDStack(levels=24, grid=21) if quick else LCDStack()
    # a single panel shows no parallax, so the whole 59.7 × 33.6 cm panel is sampled coarsely
    pitch = 0.0311e-2 * 1920 / int(w)
    disp = Display(width=int(w), height=int(h), pitch_m=pitch, spacing_m=3.3e-2, name=f"prototype/{1920 // int(w)}")
    img = make_test_card(*disp.shape)
    a, b = fit_panel_falloff(stack)
    eye = np.asarray(eye_cm, float) / 100.0
    on = panel_view(img, disp, [[0.0, 0.0, 0.75]], stack)
    off = panel_view(img, disp, eye[None], stack)
    cor = panel_view(img, disp, eye[None], stack, correction=(a, b))
    rows = []
    for name, v in (("on-axis", on), ("off-axis", off), ("off-axis corrected", cor)):
        # relative luminance (Rec. 709) vs. the on-axis view, and the error of the normalised image
        Y = v @ np.array([0.2126, 0.7152, 0.0722])
        Y0 = on @ np.array([0.2126, 0.7152, 0.0722])
        norm = v / max(float(np.mean(v)), 1e-12) * float(np.mean(on))
        rows.append({"view": name, "eye_cm": ",".join(f"{x:g}" for x in ([0, 0, 75] if name == "on-axis" else eye_cm)),
                     "mean_luminance_rel": float(np.mean(Y) / np.mean(Y0)),
                     "luminance_nonuniformity": float(np.std(Y / np.maximum(Y0, 1e-9)) / max(np.mean(Y / np.maximum(Y0, 1e-9)), 1e-12)),
                     "rms_error_vs_on_axis_after_brightness_match": float(np.sqrt(np.mean((norm - on) ** 2))),
                     "correction_a_deg": a, "correction_b_deg": b})
    fig, axes = plot_fig5(on, off, cor)
    extra = (f"One simulated TN panel (lfsim.stack), the whole 59.7 × 33.6 cm panel sampled at {w}×{h} (a single panel "
             f"has no inter-layer parallax, so coarse sampling is harmless here, unlike the dual-layer figures), seen "
             f"on-axis from 75 cm and from ({eye_cm[0]:g}, {eye_cm[1]:g}, {eye_cm[2]:g}) cm, before/after the paper's "
             f"per-pixel correction β ∝ exp(θ²/a² + φ²/b²), a = {a:.0f}°, b = {b:.0f}° (fitted to the simulated panel).")
    return write_outputs(exp, ctx, fig, rows, caption=(exp.config.get("caption", "") + " " + extra).strip())


# ----------------------------------------------------------------------------- stability
def _indicators(x: dict) -> dict:
    """Failure indicators of one factorize result (see :data:`lfsim.plotting.stability.INDICATORS`)."""
    h = x.get("history", {})
    e = np.asarray([h.get("initial_energy", np.nan)] + list(h.get("energy", [])), float)
    p = np.asarray(h.get("psnr_db", []), float)
    finite_e = e[np.isfinite(e)]
    rise = float(np.max(np.diff(finite_e) / np.maximum(finite_e[:-1], 1e-30))) if finite_e.size > 1 else 0.0
    half = len(p) // 2
    gain = float(p[-1] - p[half]) if len(p) > 1 and np.isfinite(p[[half, -1]]).all() else np.nan
    nonfinite = (not x.get("masks_finite", True)) or (not x.get("perceived_finite", True)) or \
        (e.size > 0 and not np.all(np.isfinite(e)))
    psnr = x["psnr_db"]
    return {"nonfinite": bool(nonfinite), "energy_increase": max(0.0, rise),
            "stall": bool((np.isnan(psnr) or psnr < 30.0) and (np.isnan(gain) or gain < 0.05)),
            "psnr_db": psnr, "psnr_gain_last_half_db": gain}


def build_stability(exp: Experiment, ctx: RunContext) -> dict:
    """Failure map over stress cases: NaN/Inf, energy rises, stalls, low PSNR, seed spread, flicker."""
    from ..plotting.stability import plot_failure_map

    sw = exp.section("sweep")
    seeds = sw.get("seeds", [0, 1, 2])
    base = base_case(exp.config)
    stress = sw.get("cases") or [{"label": "baseline"}]
    cases, index = [], []
    for i, sc in enumerate(stress):
        over = {k: v for k, v in sc.items() if k != "label"}
        c = deep_merge(base, over)
        if "scene" in c:
            c["scene"] = clean_scene(c["scene"])
        if c.get("mode") == "sequence":
            c["kind"] = "sequence"
            cases.append(c)
            index.append((i, None))
            continue
        for sd in seeds:
            cases.append(_with(c, factorize={"seed": int(sd)}))
            index.append((i, sd))
    res = ctx.sweep(exp, cases)
    rows = []
    for i, sc in enumerate(stress):
        rs = [x for (j, _), x in zip(index, res) if j == i]
        label = sc.get("label", f"case {i}")
        if "flicker" in rs[0]:
            r = rs[0]
            fl = np.asarray(r["flicker"], float)
            ps = np.asarray(r["psnr_frames_db"], float)
            rows.append({"case": label, "nonfinite": bool(not np.all(np.isfinite(ps))), "energy_increase": None,
                         "stall": None, "psnr_db": float(np.mean(ps[1:])) if ps.size > 1 else float(ps[0]),
                         "seed_spread_db": None, "flicker": float(np.max(fl)) if fl.size else None,
                         "flicker_mean": float(np.mean(fl)) if fl.size else None})
            continue
        inds = [_indicators(x) for x in rs]
        ps = np.asarray([d["psnr_db"] for d in inds], float)
        fin = ps[~np.isnan(ps)]
        spread = (np.nan if fin.size < len(ps) or fin.size == 0 else
                  0.0 if np.all(fin == fin[0]) else float(fin.max() - fin.min()))
        rows.append({"case": label, "nonfinite": any(d["nonfinite"] for d in inds),
                     "energy_increase": max(d["energy_increase"] for d in inds),
                     "stall": any(d["stall"] for d in inds), "psnr_db": float(np.mean(fin)) if fin.size else np.nan,
                     "seed_spread_db": spread, "flicker": None,
                     "psnr_gain_last_half_db": float(np.nanmean([d["psnr_gain_last_half_db"] for d in inds])),
                     "beta": rs[0]["beta"], "beta_paper": rs[0]["beta_paper"], "seeds": len(rs)})
    fig, ax = plot_failure_map(rows, title=exp.config.get("title", "Stability: where methods fail"))
    extra = (f"Red: failing (NaN/Inf; relative energy rise > 1e-4 between iterations; PSNR gain < 0.05 dB over the "
             f"last half of the iterations while below 30 dB; PSNR < 30 dB; seed-to-seed spread > 0.5 dB over seeds "
             f"{seeds}; max flicker at a mask swap > 0.02 of β). Grey '–': not applicable.")
    out = write_outputs(exp, ctx, fig, rows, caption=_caption(exp, extra))
    md = _markdown_table(rows, ["case", "nonfinite", "energy_increase", "stall", "psnr_db", "seed_spread_db", "flicker"])
    atomic_write_text(ctx.out / f"{exp.name}.md", md)
    out["md"] = str(ctx.out / f"{exp.name}.md")
    return out


def _markdown_table(rows, cols) -> str:
    def fmt(v):
        if v is None:
            return "–"
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return "nan" if math.isnan(v) else f"{v:.3g}"
        return str(v)

    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


#: Registered figure families (``figure = "<name>"`` in an experiment file).
FAMILIES = {"rank": build_rank, "fov": build_fov, "depth": build_depth, "weights": build_weights,
            "patterns": build_patterns, "wide_fov": build_wide_fov, "speed": build_speed,
            "tracking": build_tracking, "stability": build_stability, "panel": build_panel}


def run_experiment(exp: Experiment, ctx: RunContext) -> dict:
    """Run one experiment's family; returns the output paths."""
    fam = exp.figure
    if fam not in FAMILIES:
        raise ValueError(f"{exp.path or exp.name}: figure {fam!r} unknown (known: {', '.join(sorted(FAMILIES))})")
    ctx.out.mkdir(parents=True, exist_ok=True)
    return FAMILIES[fam](exp, ctx)
