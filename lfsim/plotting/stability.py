"""Where methods fail: a failure map (stress case × indicator) drawn as a coloured table."""

from __future__ import annotations

import numpy as np

from .style import new_figure

__all__ = ["plot_failure_map", "INDICATORS", "LOSS_DB", "status_of"]

#: A PSNR more than this many dB below the stress map's baseline case fails, whatever its absolute
#: value (a 26 dB loss from 58 dB is a failure although 32 dB is above the 30 dB floor). Assumption:
#: 10 dB = ten times the baseline's error power.
LOSS_DB = 10.0

#: Indicator name -> (column title, "bad" threshold, higher-is-worse).
INDICATORS = {
    "nonfinite": ("NaN/Inf", 0.5, True),
    "energy_increase": ("max energy rise\n(rel.)", 1e-4, True),
    "stall": ("stalled\n(< 0.05 dB last ½)", 0.5, True),
    "psnr_db": ("PSNR (dB)", 30.0, False),
    "psnr_loss_db": ("PSNR loss vs.\nbaseline (dB)", LOSS_DB, True),
    "seed_spread_db": ("seed spread\n(dB, max−min)", 0.5, True),
    "flicker": ("flicker, max\nover swaps\n(mean |ΔR|/β)", 0.02, True),
}


def status_of(key: str, value, row: dict | None = None) -> float:
    """Colour class of one cell: 1.0 failing, 0.0 fine, NaN not measured.

    PSNR fails below 30 dB absolute *or* more than :data:`LOSS_DB` below the baseline case
    (``row["psnr_loss_db"]``); NaN PSNR fails; a NaN elsewhere is not measured.
    """
    if value is None or (isinstance(value, float) and np.isnan(value) and key != "psnr_db"):
        return float("nan")
    _, thr, worse_high = INDICATORS[key]
    if isinstance(value, float) and np.isnan(value):
        return 1.0
    bad = (value > thr) if worse_high else (value < thr)
    if key == "psnr_db" and row is not None:
        loss = row.get("psnr_loss_db")
        bad = bad or (loss is not None and np.isfinite(loss) and loss > LOSS_DB)
    return 1.0 if bad else 0.0


def plot_failure_map(rows, indicators=None, *, title: str = ""):
    """Rows = stress cases, columns = indicators; red = failing, green = fine, grey = not measured.

    Parameters
    ----------
    rows : list of dict
        ``{"case": label, <indicator>: float or None, ...}``.
    indicators : list of str, optional
        Keys of :data:`INDICATORS` to show (default: all).
    """
    inds = list(indicators or INDICATORS)
    nr, nc = len(rows), len(inds)
    fig, ax = new_figure(size=(1.25 * nc + 3.2, 0.36 * nr + 1.6))
    status = np.full((nr, nc), np.nan)
    for i, r in enumerate(rows):
        for j, k in enumerate(inds):
            status[i, j] = status_of(k, r.get(k), r)
    from matplotlib.colors import ListedColormap

    ax.imshow(np.ma.masked_invalid(status), cmap=ListedColormap(["#b7e1b0", "#f2a09a"]), vmin=0, vmax=1,
              aspect="auto")
    ax.set_facecolor("0.9")
    for i, r in enumerate(rows):
        for j, k in enumerate(inds):
            v = r.get(k)
            if v is None:
                txt = "–"
            elif isinstance(v, bool):
                txt = "yes" if v else "no"
            elif isinstance(v, (int, float)):
                txt = "nan" if np.isnan(v) else (f"{v:.2g}" if abs(v) < 100 else f"{v:.0f}")
            else:
                txt = str(v)
            ax.text(j, i, txt, ha="center", va="center", fontsize=6.5)
    ax.set_xticks(range(nc), [INDICATORS[k][0] for k in inds], fontsize=7)
    ax.set_yticks(range(nr), [r["case"] for r in rows], fontsize=7)
    ax.xaxis.tick_top()
    if title:
        ax.set_title(title, fontsize=10, pad=28)
    return fig, ax
