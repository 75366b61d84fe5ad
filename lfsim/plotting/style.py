"""Shared figure helpers: figure creation, captions, sRGB display of linear images, saving.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state), so plotting
works headless, in threads, and never changes the process's matplotlib backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._files import atomic_path

__all__ = ["new_figure", "add_caption", "save_figure", "to_srgb", "NATIVE_PITCH_NOTE", "series_colors",
           "family_colors", "MARKERS", "LINESTYLES"]

#: Marker and line-style cycles for series that may overlap (each series gets its own pair).
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
LINESTYLES = ("-", "--", "-.", ":")

#: Sentence every caption carries (DESIGN.md §2: crops keep the physics, downsampling does not).
NATIVE_PITCH_NOTE = "native-pitch crop of the 1920×1080 prototype panel (pp = 0.311 mm, d = 3.3 cm), not downsampled"


def new_figure(nrows: int = 1, ncols: int = 1, *, size=(6.4, 4.2), **subplot_kw):
    """A ``Figure`` with a grid of axes; returns ``(fig, axes)`` (axes squeezed like pyplot)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=True, **subplot_kw)
    return fig, axes


def add_caption(fig, text: str, *, width: int = 110) -> None:
    """Put a wrapped caption (the setup) under the axes."""
    import textwrap

    # placed just below the figure; save_figure uses bbox_inches="tight", so it is kept
    fig.text(0.5, -0.005, "\n".join(textwrap.wrap(text, width)), fontsize=7, ha="center", va="top")


def to_srgb(linear) -> np.ndarray:
    """Linear RGB → sRGB-encoded, clipped to [0, 1] (for showing views and masks)."""
    x = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64)), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def series_colors(n: int):
    """``n`` distinguishable colours (viridis-like for ordered series)."""
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(0.9 * i / max(1, n - 1)) for i in range(n)]


def family_colors(n: int, family: str):
    """``n`` colours of one hue family (a matplotlib sequential map, e.g. ``"Blues"``), light to
    dark: rank a series by lightness inside a family (tracked vs. conventional by family)."""
    from matplotlib import colormaps

    cmap = colormaps[family]
    return [cmap(0.45 + 0.5 * i / max(1, n - 1)) if n > 1 else cmap(0.75) for i in range(n)]


def save_figure(fig, stem, *, formats=("png", "svg"), dpi: int = 150) -> list[Path]:
    """Write ``fig`` as ``<stem>.png`` and ``<stem>.svg`` atomically; return the paths."""
    stem = Path(stem)
    paths = []
    for fmt in formats:
        p = stem.with_suffix(f".{fmt}")
        with atomic_path(p) as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches="tight")
        paths.append(p)
    return paths
