"""Paper Fig. 2: the weight matrix W of a small display, conventional view grid vs. tracked views
at a few position sets (``figure = "weights"``). No sweep: W is computed directly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Conventional, Experiment, Section
from ._common import sweep_of

#: The conventional view grid when ``[conventional]`` leaves a key out.
DEFAULT_CONVENTIONAL = {"fov_deg": 30.0, "vfov_deg": 30.0, "views": 40, "vviews": 40}


@dataclass(frozen=True)
class Sweep(Section):
    """``[sweep]``: display ``resolution`` (W, H) px and the tracked ``view_sets_cm`` (tables
    ``{label = ..., heads_cm = [[x, y, z], ...]}``, head centres in cm)."""

    resolution: tuple = (100, 100)
    view_sets_cm: tuple = ({"label": "tracked set A", "heads_cm": [[-10.0, 0.0, 75.0], [10.0, 0.0, 75.0]]},)


def _conventional(exp: Experiment) -> Conventional:
    return Conventional.of({**DEFAULT_CONVENTIONAL, **exp.section("conventional")})


def cases(exp: Experiment) -> list[dict]:
    """None: W is cheap and computed in :func:`compute`."""
    return []


def compute(exp: Experiment) -> list[dict]:
    """One panel per matrix: label, (front, rear) index pairs, nonzeros, views, fraction."""
    from ...geometry import Display, eyes_from_head
    from ...weights import conventional_weights, tracked_weights

    sw = sweep_of(Sweep, exp)
    w, h = sw.resolution
    display = Display.prototype().crop(int(w), int(h))
    conv = _conventional(exp)
    viewer = exp.viewer
    dist, ipd = viewer.distance_cm / 100.0, viewer.ipd_cm / 100.0
    wc = conventional_weights((conv.fov_deg, conv.vfov_deg), (conv.views, conv.vviews), dist, display)
    f, r = wc.pairs()
    label = f"conventional: {conv.views}×{conv.vviews} views over {conv.fov_deg:g}°×{conv.vfov_deg:g}°"
    out = [{"label": label, "front": f, "rear": r, "nz": wc.nz, "views": int(wc.eyes.shape[0]), "fraction": wc.fraction}]
    for vs in sw.view_sets_cm:
        eyes = np.concatenate([eyes_from_head(np.asarray(hd) / 100.0, ipd) for hd in vs["heads_cm"]])
        wt = tracked_weights(eyes, display)
        f, r = wt.pairs()
        out.append({"label": f"tracked: {len(eyes)} views, {vs.get('label', '')}", "front": f, "rear": r,
                    "nz": wt.nz, "views": int(len(eyes)), "fraction": wt.fraction,
                    "heads_cm": ";".join(",".join(f"{x:g}" for x in hd) for hd in vs["heads_cm"])})
    return out


def rows(exp: Experiment, results: list[dict]) -> list[dict]:
    keys = ("views", "nz", "fraction", "heads_cm")
    return [{"panel": p["label"], **{k: p[k] for k in keys if k in p}} for p in results]


def plot(exp: Experiment, rows: list[dict], results: list[dict]):
    from ...plotting.weights import plot_weight_matrices

    w, h = sweep_of(Sweep, exp).resolution
    panels = [{k: p[k] for k in ("label", "front", "rear", "nz")} for p in results]
    fig, _ = plot_weight_matrices(panels, w * h, bins=int(min(400, w * h)), title=exp.title or "Weight matrix W")
    return fig


def caption(exp: Experiment, rows: list[dict], results: list[dict]) -> str:
    w, h = sweep_of(Sweep, exp).resolution
    conv = _conventional(exp)
    # the counts come from the drawn matrices (not from the experiment file's prose)
    tracked = results[1:]
    views = " and ".join(str(p["views"]) for p in tracked)
    nzs = ", ".join(f"{p['nz']:,}" for p in tracked)
    drawn = (f"Conventional: {conv.views}×{conv.vviews} = {results[0]['views']} views over {conv.fov_deg:g}°×"
             f"{conv.vfov_deg:g}° (nz = {results[0]['nz']:,}); tracked: {views} views (nz = {nzs}). ")
    extra = (f"{drawn}Display {w}×{h} px, a native-pitch crop of the prototype panel; rows of W = rear pixels, columns = front "
             f"pixels; a ray constrains the pair of pixels it crosses (nearest pixel per layer). Viewer distance "
             f"{exp.viewer.distance_cm / 100.0 * 100:g} cm.")
    return (exp.caption + " " + extra).strip()
