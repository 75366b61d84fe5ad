"""Warm-started tracking sequences: PSNR per frame for k iterations per frame."""

from __future__ import annotations

import numpy as np

from .style import new_figure, series_colors

__all__ = ["plot_tracking_sequence"]


def plot_tracking_sequence(head_x_cm, series: dict, *, flicker: dict | None = None, reference=None,
                           title: str = ""):
    """PSNR per frame along a head path, one line per k (iterations per frame); flicker below.

    Parameters
    ----------
    head_x_cm : (F,) float
        Head x position at each frame, cm.
    series : dict label -> (F,) float
        PSNR per frame, dB.
    flicker : dict label -> (F-1,) float, optional
        Mean |change of the perceived view at the mask swap| / β per frame transition.
    reference : (F,) float, optional
        Cold-start PSNR per frame (many iterations from a random init).
    """
    n = 2 if flicker else 1
    fig, axes = new_figure(n, 1, size=(6.4, 3.0 * n + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    frames = np.arange(len(head_x_cm))
    colors = series_colors(len(series))
    for (label, y), c in zip(series.items(), colors):
        axes[0].plot(frames, y, "o-", ms=3, color=c, label=label)
    if reference is not None:
        axes[0].plot(frames, reference, "k--", lw=1, label="cold start per frame (reference)")
    axes[0].set_ylabel("PSNR (dB)")
    axes[0].grid(alpha=0.3)
    # the reference runs along the top; warm starts fall from frame 0's cold start: legend between
    axes[0].legend(fontsize=7, loc="upper right", bbox_to_anchor=(1.0, 0.9))
    if flicker:
        for (label, y), c in zip(flicker.items(), colors):
            axes[1].plot(frames[1:], y, "o-", ms=3, color=c, label=label)
        axes[1].set_ylabel("flicker at mask swap\n(mean |ΔR|/β)")
        axes[1].grid(alpha=0.3)
    axes[-1].set_xlabel("frame")
    x = np.asarray(head_x_cm, dtype=np.float64)
    if len(x) > 1 and x[-1] != x[0]:
        slope = (x[-1] - x[0]) / (len(x) - 1)
        if np.allclose(x, x[0] + slope * frames, atol=1e-6 * max(1.0, np.abs(x).max())):
            # a linear path: an exact (extrapolating) second axis; np.interp would clamp at the ends
            top = axes[0].secondary_xaxis("top", functions=(lambda f: x[0] + slope * np.asarray(f),
                                                            lambda v: (np.asarray(v) - x[0]) / slope))
            top.set_xlabel("head x (cm)", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, axes
