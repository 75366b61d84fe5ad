"""The weight matrix W as a sparse (front pixel × rear pixel) matrix: the paper's Fig. 2."""

from __future__ import annotations

import numpy as np

from .style import new_figure

__all__ = ["plot_weight_matrices", "bin_pairs"]


def bin_pairs(front, rear, n_pixels: int, bins: int = 400) -> np.ndarray:
    """Count constrained (front, rear) pixel pairs in a ``bins × bins`` grid, ``(bins, bins)`` int.

    Row = rear-pixel bin, column = front-pixel bin (the plot's y and x axes).
    """
    front = np.asarray(front, dtype=np.int64)
    rear = np.asarray(rear, dtype=np.int64)
    if front.shape != rear.shape:
        raise ValueError(f"front {front.shape} and rear {rear.shape} index arrays differ in shape")
    scale = bins / float(n_pixels)
    fi = np.minimum((front * scale).astype(np.int64), bins - 1)
    ri = np.minimum((rear * scale).astype(np.int64), bins - 1)
    out = np.zeros((bins, bins), dtype=np.int64)
    np.add.at(out, (ri, fi), 1)
    return out


def plot_weight_matrices(panels, n_pixels: int, *, bins: int = 400, title: str = ""):
    """One panel per weight set: constrained (front, rear) pixel pairs and the non-zero count.

    Parameters
    ----------
    panels : list of dict
        Each ``{"label": str, "front": (nz,) int, "rear": (nz,) int, "nz": int}``: flat pixel
        indices (row·W + col) of every constrained ray (:meth:`lfsim.weights.Weights.pairs`).
    n_pixels : int
        Pixels per layer (H·W).
    """
    from matplotlib.colors import LogNorm

    fig, axes = new_figure(1, len(panels), size=(3.4 * len(panels), 3.8))
    axes = np.atleast_1d(axes)
    im = None
    for ax, p in zip(axes, panels):
        counts = bin_pairs(p["front"], p["rear"], n_pixels, bins).astype(float)
        counts[counts == 0] = np.nan
        im = ax.imshow(counts, origin="upper", extent=(0, n_pixels, n_pixels, 0), cmap="Blues",
                       norm=LogNorm(vmin=1, vmax=max(2.0, np.nanmax(counts) if np.isfinite(counts).any() else 2.0)),
                       interpolation="nearest")
        ax.set_facecolor("white")
        ax.set_title(f"{p['label']}\nnz = {p['nz']:,}", fontsize=8)
        ax.set_xlabel("front-layer pixel index")
        ax.set_ylabel("rear-layer pixel index")
        ax.set_aspect("equal")
    if im is not None:
        cb = fig.colorbar(im, ax=list(axes), shrink=0.7)
        cb.set_label(f"constrained rays per {n_pixels // bins}×{n_pixels // bins}-pixel bin", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, axes
