"""Layer patterns and perceived views: the paper's Fig. 1 and image grids (Fig. 3, Fig. 7(c, d))."""

from __future__ import annotations

import numpy as np

from .style import new_figure, to_srgb

__all__ = ["plot_patterns", "plot_view_grid"]


def plot_patterns(front, rear, perceived, targets=None, *, labels=None, psnr_db=None, title: str = ""):
    """Fig. 1: the T front and T rear masks of one perspective and the perceived views.

    Parameters
    ----------
    front, rear : (T, H, W, 3) float in [0, 1]
        Transmittance of each sub-frame (shown sRGB-encoded, as a photo of the panel would be).
    perceived : (N, H, W, 3) float, linear
        Perceived views, already divided by β (so they compare with the targets).
    targets : (N, H, W, 3) float, linear, optional
        Shown above the perceived views.
    labels : list of str, optional
        One per view.
    psnr_db : list of float, optional
        PSNR of each perceived view, dB (in the panel title).
    """
    T = front.shape[0]
    N = perceived.shape[0]
    ncols = max(T, N)
    rows = 2 + (2 if targets is not None else 1)
    fig, axes = new_figure(rows, ncols, size=(2.1 * ncols, 1.45 * rows + 0.6))
    axes = np.asarray(axes).reshape(rows, ncols)
    for a in axes.ravel():
        a.set_xticks([])
        a.set_yticks([])
        a.set_axis_off()
    for t in range(T):
        for r, (name, m) in enumerate((("front", front), ("rear", rear))):
            a = axes[r, t]
            a.set_axis_on()
            a.imshow(to_srgb(m[t]), interpolation="nearest")
            a.set_title(f"{name} layer, sub-frame {t + 1}", fontsize=7)
    row = 2
    if targets is not None:
        for i in range(N):
            a = axes[row, i]
            a.set_axis_on()
            a.imshow(to_srgb(targets[i]), interpolation="nearest")
            a.set_title(f"target {labels[i] if labels else i}", fontsize=7)
        row += 1
    for i in range(N):
        a = axes[row, i]
        a.set_axis_on()
        a.imshow(to_srgb(perceived[i]), interpolation="nearest")
        extra = f", {psnr_db[i]:.1f} dB" if psnr_db is not None else ""
        a.set_title(f"perceived {labels[i] if labels else i}{extra}", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, axes


def plot_view_grid(images, *, row_labels, col_labels, notes=None, title: str = ""):
    """A grid of perceived views: ``images[r][c]`` (H, W, 3) linear (or None for an empty cell).

    ``notes[r][c]`` (str) is printed under each image (e.g. PSNR).
    """
    nr, nc = len(images), len(images[0])
    fig, axes = new_figure(nr, nc, size=(1.9 * nc + 0.6, 1.5 * nr + 0.8))
    axes = np.asarray(axes).reshape(nr, nc)
    for r in range(nr):
        for c in range(nc):
            a = axes[r, c]
            a.set_xticks([])
            a.set_yticks([])
            if images[r][c] is not None:
                a.imshow(to_srgb(images[r][c]), interpolation="nearest")
            else:
                a.set_facecolor("0.85")
            if r == 0:
                a.set_title(col_labels[c], fontsize=7)
            if c == 0:
                a.set_ylabel(row_labels[r], fontsize=7)
            if notes is not None and notes[r][c]:
                a.set_xlabel(notes[r][c], fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, axes
