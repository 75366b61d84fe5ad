"""Speed against accuracy: PSNR vs. wall time and vs. iterations, Pareto front, model-rung cost."""

from __future__ import annotations

import numpy as np

from .style import new_figure, series_colors

__all__ = ["plot_speed_accuracy"]


def plot_speed_accuracy(runs, *, pareto=None, rungs=None, title: str = ""):
    """Three panels: PSNR vs. wall time, PSNR vs. iteration, and the cost of each stack model rung.

    Parameters
    ----------
    runs : list of dict
        ``{"label", "seconds": (K,) cumulative s, "iteration": (K,), "psnr_db": (K,)}`` per
        (method, rank, resolution).
    pareto : (P, 2) float, optional
        (seconds, PSNR) points of the Pareto front over all runs' final states (drawn as a step line).
    rungs : list of dict, optional
        ``{"model", "seconds", "psnr_db"}`` per stack model rung.
    """
    n = 3 if rungs else 2
    fig, axes = new_figure(1, n, size=(4.2 * n, 4.2))
    colors = series_colors(len(runs))
    ls = ["-", "--", ":", "-."]
    for i, (run, c) in enumerate(zip(runs, colors)):
        style = ls[i % len(ls)]
        axes[0].plot(run["seconds"], run["psnr_db"], style, color=c, lw=1.3, label=run["label"])
        axes[1].plot(run["iteration"], run["psnr_db"], style, color=c, lw=1.3, label=run["label"])
    if pareto is not None and len(pareto):
        p = np.asarray(pareto, float)
        axes[0].step(p[:, 0], p[:, 1], where="post", color="k", lw=1.0, alpha=0.7)
        axes[0].plot(p[:, 0], p[:, 1], "k*", ms=8, label="Pareto front (final states)")
    from matplotlib.ticker import NullFormatter

    axes[0].set_xscale("log")
    axes[0].xaxis.set_minor_formatter(NullFormatter())
    axes[0].set_xlabel("wall time (s, cumulative; kernels compiled beforehand)")
    axes[1].set_xlabel("iteration")
    for a in axes[:2]:
        a.set_ylabel("PSNR (dB)")
        a.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=6, loc="lower right")
    if len(runs) > 6:
        axes[0].get_legend().remove()
        axes[1].legend(*axes[0].get_legend_handles_labels(), fontsize=5.5, loc="lower right", ncol=2)
    if rungs:
        a = axes[2]
        names = [r["model"] for r in rungs]
        secs = [r["seconds"] for r in rungs]
        bars = a.bar(names, secs, color="tab:gray")
        a.set_yscale("log")
        a.set_ylabel("time to simulate the perceived views (s)")
        a.set_xlabel("stack model rung")
        for b, r in zip(bars, rungs):
            a.annotate(f"{r['psnr_db']:.1f} dB", (b.get_x() + b.get_width() / 2, b.get_height()),
                       textcoords="offset points", xytext=(0, 3), ha="center", fontsize=7)
        a.set_title("model-rung cost (label: PSNR through that rung)", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, axes
