"""SSIM of perceived views against targets (scikit-image), per view and pooled over constrained rays.

SSIM is a windowed metric: every pixel's value comes from the local means, variances and
covariance in a window around it. lfsim uses the convention of Wang et al. (2004): a Gaussian
window with σ = 1.5 pixels (11 × 11 taps), population covariances, ``K1 = 0.01``, ``K2 = 0.03``,
``data_range = 1``, computed per RGB channel (``channel_axis``) and averaged over the channels,
by :func:`skimage.metrics.structural_similarity` with ``full=True``.

Which values: ``perceived/β`` and ``target`` clipped to [0, 1] (display white = 1), then
sRGB-encoded (``space="srgb"``, the convention of image-quality work) or left linear
(``space="linear"``).

Which rays: the SSIM map is averaged over the scored pixels. scikit-image drops a border of
half a window (5 pixels) where the window leaves the image; so do these functions, which makes
``rays="window"`` equal to scikit-image's mean SSIM. With ``rays="constrained"`` the map is
averaged over the constrained pixels away from the border, and before filtering the
unconstrained pixels of the perceived view are set to the target's values, so a score depends on
the constrained rays only (windows straddling the edge of the constrained region see perfect
agreement outside it).

References
----------
Z. Wang, A. C. Bovik, H. R. Sheikh, E. P. Simoncelli, "Image quality assessment: from error
visibility to structural similarity", IEEE Trans. Image Process. 13(4), 600–612, 2004.
"""

from __future__ import annotations

import numpy as np

from ._common import check_count, display_referred, per_view_mean, prepare
from .psnr import srgb_encode

__all__ = ["ssim", "ssim_per_view", "ssim_map"]

#: Gaussian window σ in pixels (Wang et al. 2004) and the border scikit-image drops.
SIGMA_PX = 1.5
WIN_SIZE = 2 * int(3.5 * SIGMA_PX + 0.5) + 1
_PAD = (WIN_SIZE - 1) // 2
SPACES = ("srgb", "linear")


def ssim_map(perceived, target, *, beta=1.0, weights=None, rays: str = "constrained",
             space: str = "srgb"):
    """Per-pixel SSIM ``(N, H, W)`` (mean over RGB) and the mask of the pixels it is scored on.

    Parameters
    ----------
    perceived, target : (N, H, W, 3) or (H, W, 3) float
        Linear views (target white = 1); non-finite values anywhere are refused (windows
        reach beyond the scored rays).
    beta : float or array broadcastable to (N, H, W)
    weights : Weights or (N, H, W) bool, optional
        Constrained rays (default: all rays).
    rays : {"constrained", "window"}
    space : {"srgb", "linear"}
        Values compared: sRGB-encoded (default) or linear, both after clipping to [0, 1].

    Returns
    -------
    smap : (N, H, W) float
        SSIM in [−1, 1] (1: identical).
    scored : (N, H, W) bool
        Scored rays away from the ``(WIN_SIZE−1)/2``-pixel border.
    """
    from skimage.metrics import structural_similarity

    if space not in SPACES:
        raise ValueError(f"space must be one of {', '.join(SPACES)}, got {space!r}")
    Rb, L, w = prepare(perceived, target, beta, weights, rays, finite="all")
    N, H, W, _ = Rb.shape
    if min(H, W) < WIN_SIZE:
        raise ValueError(f"SSIM needs views of at least {WIN_SIZE}×{WIN_SIZE} pixels "
                         f"(Gaussian window σ = {SIGMA_PX} px), got {W}×{H}")
    Rb = np.where(w[..., None], Rb, L)
    enc = srgb_encode if space == "srgb" else display_referred
    Rb, L = enc(Rb), enc(L)
    smap = np.empty((N, H, W))
    for i in range(N):
        _, s = structural_similarity(Rb[i], L[i], channel_axis=-1, data_range=1.0, full=True,
                                     gaussian_weights=True, sigma=SIGMA_PX,
                                     use_sample_covariance=False)
        smap[i] = s.mean(axis=-1)
    border = np.zeros((H, W), dtype=bool)
    border[_PAD:H - _PAD, _PAD:W - _PAD] = True
    return smap, w & border[None]


def ssim_per_view(perceived, target, *, beta=1.0, weights=None, rays: str = "constrained",
                  space: str = "srgb") -> np.ndarray:
    """Per-view SSIM ``(N,)``: the mean of the SSIM map over each view's scored pixels.

    See :func:`ssim_map` for the parameters and conventions. NaN for a view with no scored
    pixel. With ``rays="window"`` each value equals
    ``skimage.metrics.structural_similarity(..., gaussian_weights=True, sigma=1.5,
    use_sample_covariance=False, data_range=1, channel_axis=-1)`` of that view.
    """
    smap, m = ssim_map(perceived, target, beta=beta, weights=weights, rays=rays, space=space)
    return per_view_mean(smap, m)[0]


def ssim(perceived, target, *, beta=1.0, weights=None, rays: str = "constrained",
         space: str = "srgb") -> float:
    """Pooled SSIM: the mean of the SSIM map over the scored pixels of all views.

    See :func:`ssim_map` for the parameters and conventions (each pixel counts once, so views
    with more constrained rays weigh more).
    """
    smap, m = ssim_map(perceived, target, beta=beta, weights=weights, rays=rays, space=space)
    n = int(m.sum())
    check_count(n)
    return float(smap[m].sum() / n)
