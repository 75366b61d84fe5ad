"""Image quality over constrained rays: MSE and PSNR with the β convention.

The perceived views ``R`` of a display with brightness β approximate ``β·L``; quality is judged
on ``R/β`` against the target ``L`` (``docs/geometry.md``), over the constrained rays only
(unconstrained rays leave the display window and are never seen through both layers).

* :func:`mse` / :func:`psnr`: pooled over all constrained rays of all views and the three
  channels: ``MSE = Σ_i Σ_p W (R/β − L)² / (3·nz)``, ``PSNR = 10·log10(peak² / MSE)``.
* :func:`mse_per_view` / :func:`psnr_per_view`: the same per view ``(N,)``.

β may be a scalar or per ray (broadcastable to ``(N, H, W)``, paper §4.2.3). Inputs may be
``(N, H, W, 3)`` stacks or a single ``(H, W, 3)`` view.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mse", "psnr", "mse_per_view", "psnr_per_view"]


def _prepare(perceived, target, beta, weights):
    R = np.asarray(perceived, dtype=np.float64)
    L = np.asarray(target, dtype=np.float64)
    if R.shape != L.shape:
        raise ValueError(f"perceived {R.shape} and target {L.shape} differ in shape")
    if R.ndim == 3:
        R, L = R[None], L[None]
    if R.ndim != 4 or R.shape[-1] != 3:
        raise ValueError(f"views must be (N, H, W, 3) or (H, W, 3), got {np.shape(perceived)}")
    N, H, W, _ = R.shape
    try:
        b = np.broadcast_to(np.asarray(beta, dtype=np.float64), (N, H, W))
    except ValueError:
        raise ValueError(f"beta must be a scalar or broadcastable to {(N, H, W)}, got {np.shape(beta)}") from None
    if not np.all(np.isfinite(b)) or b.min() <= 0:
        raise ValueError("beta must be positive and finite")
    if weights is None:
        w = np.ones((N, H, W), dtype=bool)
    else:
        w = getattr(weights, "masks", weights)
        w = np.asarray(w, dtype=bool)
        if w.ndim == 2:
            w = w[None]
        if w.shape != (N, H, W):
            raise ValueError(f"weights must be (N, H, W) = {(N, H, W)} booleans, got {w.shape}")
    if not (np.all(np.isfinite(R[w])) and np.all(np.isfinite(L[w]))):
        raise ValueError("perceived or target views contain non-finite values on constrained rays")
    sq = np.where(w[..., None], (R / b[..., None] - L) ** 2, 0.0)        # (N, H, W, 3)
    return sq, w


def _to_db(m, peak):
    m = np.asarray(m, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(peak * peak / m)


def mse(perceived, target, *, beta=1.0, weights=None) -> float:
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
    """
    sq, w = _prepare(perceived, target, beta, weights)
    n = 3 * int(w.sum())
    if n == 0:
        raise ValueError("no constrained rays")
    return float(sq.sum() / n)


def psnr(perceived, target, *, beta=1.0, weights=None, peak: float = 1.0) -> float:
    """PSNR in dB of ``perceived/β`` vs ``target`` over all constrained rays (pooled MSE).

    ``+inf`` for a perfect match. See :func:`mse` for the parameters; ``peak`` is the signal
    peak of the target (1 for linear views in [0, 1]).
    """
    return float(_to_db(mse(perceived, target, beta=beta, weights=weights), peak))


def mse_per_view(perceived, target, *, beta=1.0, weights=None) -> np.ndarray:
    """Per-view MSE ``(N,)`` over each view's constrained rays (NaN for a view with none)."""
    sq, w = _prepare(perceived, target, beta, weights)
    n = 3 * w.reshape(w.shape[0], -1).sum(axis=1)
    s = sq.reshape(sq.shape[0], -1).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, s / np.maximum(n, 1), np.nan)


def psnr_per_view(perceived, target, *, beta=1.0, weights=None, peak: float = 1.0) -> np.ndarray:
    """Per-view PSNR ``(N,)`` dB."""
    return _to_db(mse_per_view(perceived, target, beta=beta, weights=weights), peak)
