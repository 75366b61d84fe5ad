"""PSNR charts of the paper's Fig. 6 and Fig. 7: PSNR vs. rank, vs. field of view, vs. depth.

Each function takes the plotted numbers (the same ones the figure's CSV holds) and returns
``(fig, ax)``; the caller adds the caption and saves (:mod:`lfsim.plotting.style`).
"""

from __future__ import annotations

import numpy as np

from .style import new_figure, series_colors, to_srgb

__all__ = ["plot_psnr_vs_rank", "plot_psnr_vs_fov", "plot_psnr_vs_depth"]


def _finite(y):
    return np.asarray([np.nan if v is None else v for v in y], dtype=float)


def plot_psnr_vs_rank(ranks, series: dict, *, title: str = "", threshold_db: float | None = 36.0):
    """Fig. 6(a): PSNR (dB) vs. rank T, one line per configuration.

    Parameters
    ----------
    ranks : (R,) int
    series : dict label -> (R,) float
        Mean PSNR over the evaluation views, dB.
    threshold_db : float, optional
        Draw the paper's reference level (36 dB for two views at rank > 3).
    """
    fig, ax = new_figure(size=(6.4, 4.4))
    for (label, y), c in zip(series.items(), series_colors(len(series))):
        ax.plot(ranks, _finite(y), "o-", color=c, label=label, lw=1.6, ms=4)
    if threshold_db is not None:
        ax.axhline(threshold_db, color="0.5", ls=":", lw=1, label=f"{threshold_db:g} dB (paper: 2 views, T > 3)")
    ax.set_xlabel("rank T (time-multiplexed sub-frames)")
    ax.set_ylabel("PSNR (dB)")
    ax.set_xticks(list(ranks))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    if title:
        ax.set_title(title, fontsize=10)
    return fig, ax


def plot_psnr_vs_fov(fovs_deg, conventional, tracked, *, views=None, title: str = ""):
    """Fig. 6(b): PSNR (dB) vs. horizontal field of view, conventional vs. tracked.

    Parameters
    ----------
    fovs_deg : (F,) float
    conventional, tracked : (F,) float
        PSNR, dB.
    views : (F,) int, optional
        Number of views of the conventional display at each FOV (annotated).
    """
    fig, ax = new_figure(size=(6.4, 4.4))
    fovs = np.asarray(fovs_deg, float)
    ax.plot(fovs, _finite(conventional), "s-", color="tab:red", label="conventional (view grid over the FOV)")
    ax.plot(fovs, _finite(tracked), "o-", color="tab:blue", label="tracked (2 eyes, viewer at FOV/2)")
    if views is not None:
        for f, c, n in zip(fovs, _finite(conventional), views):
            if np.isfinite(c):
                ax.annotate(f"{int(n)}", (f, c), textcoords="offset points", xytext=(0, -11), fontsize=6,
                            ha="center", color="tab:red")
    ax.set_xlabel("horizontal field of view (°)")
    ax.set_ylabel("PSNR (dB)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best", title="numbers: conventional views", title_fontsize=6)
    if title:
        ax.set_title(title, fontsize=10)
    return fig, ax


def plot_psnr_vs_depth(offsets_cm, series: dict, *, images: dict | None = None, title: str = "",
                       threshold_db: float | None = 30.0):
    """Fig. 7: PSNR (dB) vs. scene depth offset, per mode and rank, with perceived views.

    Parameters
    ----------
    offsets_cm : (D,) float
        Scene centre relative to the display centre, cm (+ toward the viewer).
    series : dict (mode, rank) -> (D,) float
        ``mode`` is ``"tracked"`` or ``"conventional"``.
    images : dict (mode, offset_cm) -> (H, W, 3) float linear, optional
        Perceived views (brightness-normalised) shown in a strip under the chart: Fig. 7(c), (d).
    """
    modes = sorted({m for m, _ in series}, key=lambda m: m != "conventional")
    depths_img = sorted({d for _, d in images}) if images else []
    nrow_img = len({m for m, _ in images}) if images else 0
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.2, 4.2 + 1.5 * nrow_img), layout="constrained")
    gs = fig.add_gridspec(1 + nrow_img, max(1, len(depths_img)), height_ratios=[3.0] + [1.2] * nrow_img)
    ax = fig.add_subplot(gs[0, :])
    styles = {"tracked": "-", "conventional": "--"}
    markers = {"tracked": "o", "conventional": "s"}
    ranks = sorted({r for _, r in series})
    colors = dict(zip(ranks, series_colors(len(ranks))))
    for m in modes:
        for r in ranks:
            if (m, r) in series:
                ax.plot(offsets_cm, _finite(series[(m, r)]), styles.get(m, "-"), marker=markers.get(m, "o"),
                        color=colors[r], ms=3.5, lw=1.4, label=f"{m}, T = {r}")
    if threshold_db is not None:
        ax.axhline(threshold_db, color="0.5", ls=":", lw=1, label=f"{threshold_db:g} dB")
    ax.set_xlabel("scene centre relative to the display centre (cm, + toward the viewer)")
    ax.set_ylabel("PSNR (dB)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))      # outside: 13 curves
    if title:
        ax.set_title(title, fontsize=10)
    if images:
        for i, m in enumerate(sorted({m for m, _ in images}, key=lambda m: m != "conventional")):
            for j, d in enumerate(depths_img):
                a = fig.add_subplot(gs[1 + i, j])
                if (m, d) in images:
                    a.imshow(to_srgb(images[(m, d)]), interpolation="nearest")
                a.set_xticks([])
                a.set_yticks([])
                a.set_title(f"{m}, scene centre {d:+g} cm", fontsize=7)
    return fig, ax
