"""PSNR in linear light and on sRGB-encoded values, over constrained rays, with the β convention.

The perceived views ``R`` of a display with brightness β approximate ``β·L``; quality is judged
on ``R/β`` against the target ``L`` (``docs/geometry.md``), over the constrained rays only
(unconstrained rays leave the display window and are never seen through both layers).

* :func:`mse` / :func:`psnr`: pooled over all constrained rays of all views and the three
  channels: ``MSE = Σ_i Σ_p W (R/β − L)² / (3·nz)``, ``PSNR = 10·log10(peak² / MSE)``.
* :func:`mse_per_view` / :func:`psnr_per_view`: the same per view ``(N,)``.
* :func:`psnr_srgb` / :func:`psnr_srgb_per_view`: the same on sRGB-encoded values (after
  dividing by β and clipping to [0, 1]), peak 1.

β may be a scalar or per ray (broadcastable to ``(N, H, W)``, paper §4.2.3). Inputs may be
``(N, H, W, 3)`` stacks or a single ``(H, W, 3)`` view. ``rays="window"`` scores every ray of
the window instead of the constrained ones (``docs/metrics.md``).
"""

from __future__ import annotations

import numpy as np

from ._common import check_count, display_referred, prepare

__all__ = ["mse", "psnr", "mse_per_view", "psnr_per_view", "psnr_srgb", "psnr_srgb_per_view",
           "srgb_encode"]


def srgb_encode(linear) -> np.ndarray:
    """sRGB-encoded values (IEC 61966-2-1) of linear values, clipped to [0, 1] first.

    Parameters
    ----------
    linear : array_like
        Linear light relative to the display white (1 = white), any shape.

    Returns
    -------
    ndarray, same shape, float64 in [0, 1]
        ``colour.cctf_encoding(clip(x, 0, 1), function="sRGB")``, colour-science's piecewise
        sRGB inverse EOTF (e.g. 0.5 → 0.7354).
    """
    import colour

    x = np.asarray(linear, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise ValueError("srgb_encode: input contains non-finite values")
    return np.asarray(colour.cctf_encoding(display_referred(x), function="sRGB"), dtype=np.float64)


def _squared_error(perceived, target, beta, weights, rays, encode):
    Rb, L, w = prepare(perceived, target, beta, weights, rays)
    if encode:
        Rb = srgb_encode(np.where(w[..., None], Rb, 0.0))
        L = srgb_encode(np.where(w[..., None], L, 0.0))
    with np.errstate(invalid="ignore", over="ignore"):
        sq = np.where(w[..., None], (Rb - L) ** 2, 0.0)                # (N, H, W, 3)
    return sq, w


def _per_view(sq, w):
    n = 3 * w.reshape(w.shape[0], -1).sum(axis=1)
    s = sq.reshape(sq.shape[0], -1).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, s / np.maximum(n, 1), np.nan)


def _to_db(m, peak):
    m = np.asarray(m, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(peak * peak / m)


def mse(perceived, target, *, beta=1.0, weights=None, rays: str = "constrained") -> float:
    """Mean squared error of ``perceived/β`` vs ``target`` over constrained rays and channels.

    Parameters
    ----------
    perceived : (N, H, W, 3) float
        Perceived (time-averaged) views, e.g. :func:`lfsim.reconstruct`.
    target : (N, H, W, 3) float
        Target views L.
    beta : float or array broadcastable to (N, H, W)
    weights : Weights or (N, H, W) bool, optional
        Constrained rays (default: all rays).
    rays : {"constrained", "window"}
        Score the rays of ``weights`` (default) or every ray of the window.

    Returns
    -------
    float
        Mean over the scored rays and the three channels, linear units squared.
    """
    sq, w = _squared_error(perceived, target, beta, weights, rays, False)
    n = 3 * int(w.sum())
    check_count(n)
    return float(sq.sum() / n)


def psnr(perceived, target, *, beta=1.0, weights=None, peak: float = 1.0,
         rays: str = "constrained") -> float:
    """PSNR in dB of ``perceived/β`` vs ``target`` over all constrained rays (pooled MSE).

    ``+inf`` for a perfect match. See :func:`mse` for the parameters; ``peak`` is the signal
    peak of the target (1 for linear views in [0, 1]).
    """
    return float(_to_db(mse(perceived, target, beta=beta, weights=weights, rays=rays), peak))


def mse_per_view(perceived, target, *, beta=1.0, weights=None, rays: str = "constrained") -> np.ndarray:
    """Per-view MSE ``(N,)`` over each view's constrained rays (NaN for a view with none)."""
    sq, w = _squared_error(perceived, target, beta, weights, rays, False)
    return _per_view(sq, w)


def psnr_per_view(perceived, target, *, beta=1.0, weights=None, peak: float = 1.0,
                  rays: str = "constrained") -> np.ndarray:
    """Per-view PSNR ``(N,)`` dB."""
    return _to_db(mse_per_view(perceived, target, beta=beta, weights=weights, rays=rays), peak)


def psnr_srgb(perceived, target, *, beta=1.0, weights=None, rays: str = "constrained") -> float:
    """PSNR in dB on sRGB-encoded values, pooled over the scored rays of all views.

    ``perceived/β`` and ``target`` are clipped to [0, 1] (display white = 1), encoded with
    :func:`srgb_encode` (colour-science's sRGB transfer function) and compared with peak 1:
    ``10·log10(1 / mean((sRGB(R/β) − sRGB(L))²))`` over the scored rays and three channels.
    Dark regions weigh more than in linear light (the encoding's slope is 12.92 near black),
    closer to how visible the errors are.

    Parameters
    ----------
    perceived, target : (N, H, W, 3) or (H, W, 3) float
        Linear views (target white = 1).
    beta : float or array broadcastable to (N, H, W)
    weights : Weights or (N, H, W) bool, optional
        Constrained rays (default: all rays).
    rays : {"constrained", "window"}

    Returns
    -------
    float
        dB; ``+inf`` for a perfect match.

    References
    ----------
    IEC 61966-2-1:1999, Multimedia systems and equipment — Colour measurement and management —
    Part 2-1: Default RGB colour space — sRGB.
    """
    sq, w = _squared_error(perceived, target, beta, weights, rays, True)
    n = 3 * int(w.sum())
    check_count(n)
    return float(_to_db(sq.sum() / n, 1.0))


def psnr_srgb_per_view(perceived, target, *, beta=1.0, weights=None,
                       rays: str = "constrained") -> np.ndarray:
    """Per-view PSNR ``(N,)`` dB on sRGB-encoded values (:func:`psnr_srgb`); NaN for a view
    with no scored ray."""
    sq, w = _squared_error(perceived, target, beta, weights, rays, True)
    return _to_db(_per_view(sq, w), 1.0)
