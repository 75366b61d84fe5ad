"""Speed against accuracy: PSNR vs. wall time and vs. iterations, Pareto front, model-rung cost."""

from __future__ import annotations

import numpy as np

from .style import new_figure, series_colors

__all__ = ["plot_speed_accuracy", "rung_axis_limits"]


def rung_axis_limits(seconds) -> tuple[float, float]:
    """Log-axis limits (s) on whole decades that contain every finite positive time in ``seconds``
    (from the decade below the smallest to the decade above the largest, so that no value or its
    label sits on the axis edge)."""
    s = np.asarray(seconds, float)
    s = s[np.isfinite(s) & (s > 0)]
    if not s.size:
        return 1e-3, 1.0
    return 10.0 ** (np.floor(np.log10(s.min())) - 1), 10.0 ** (np.floor(np.log10(s.max())) + 1)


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
    # one legend for the whole figure, right of the panels (the caption goes below), readable size
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", ncol=1 if len(labels) <= 14 else 2, fontsize=8,
               frameon=False)
    if rungs:
        a = axes[2]
        names = [r["model"] for r in rungs]
        secs = np.asarray([r["seconds"] for r in rungs], float)
        lo, hi = rung_axis_limits(secs)
        # points on whole decades (bars on a log axis would start at an arbitrary bottom)
        a.vlines(range(len(names)), lo, secs, color="tab:gray", lw=6, alpha=0.6)
        a.plot(range(len(names)), secs, "o", color="k", ms=4)
        a.set_xticks(range(len(names)), names)
        a.set_yscale("log")
        a.set_ylim(lo, hi)
        a.set_xlim(-0.6, len(names) - 0.4)
        a.set_ylabel("time to simulate the perceived views (s)")
        a.set_xlabel("stack model rung")
        a.grid(alpha=0.3, which="major", axis="y")
        for i, r in enumerate(rungs):
            a.annotate(f"{r['psnr_db']:.1f} dB", (i, r["seconds"]), textcoords="offset points", xytext=(0, 5),
                       ha="center", fontsize=7)
        a.set_title("model-rung cost (label: PSNR through that rung)", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, axes
