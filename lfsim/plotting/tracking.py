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
    axes[0].legend(fontsize=7, loc="lower right")
    if flicker:
        for (label, y), c in zip(flicker.items(), colors):
            axes[1].plot(frames[1:], y, "o-", ms=3, color=c, label=label)
        axes[1].set_ylabel("flicker at mask swap\n(mean |ΔR|/β)")
        axes[1].grid(alpha=0.3)
    axes[-1].set_xlabel("frame")
    top = axes[0].secondary_xaxis("top", functions=(
        lambda f: np.interp(f, frames, head_x_cm), lambda x: np.interp(x, head_x_cm, frames)))
    top.set_xlabel("head x (cm)", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, axes
