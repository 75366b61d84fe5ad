"""Colour difference CIEDE2000 (ΔE 2000) between perceived views and targets (colour-science).

Conventions: the views are linear sRGB (Rec. 709 primaries, D65 white) relative to the display
white; ``perceived/β`` and ``target`` are clipped to [0, 1], converted to CIE XYZ with
colour-science's sRGB colourspace (matrices derived from its primaries and D65 white, so RGB
(1, 1, 1) is neutral; no chromatic adaptation: both sides are D65) and to CIE L*a*b*
relative to the D65 white point with the display white at Y = 1 (so white is L* = 100, the
CIE convention of white at Y = 100). ΔE is therefore relative to the display's own white, not
to an absolute luminance in cd/m². The per-ray differences are
``colour.delta_E(Lab_1, Lab_2, method="CIE 2000")`` (k_L = k_C = k_H = 1); summaries are their
mean and 95th percentile (linear interpolation, ``numpy.percentile``) over the scored rays.
A ΔE 2000 of about 1 is a just-noticeable difference for side-by-side patches.

References
----------
G. Sharma, W. Wu, E. N. Dalal, "The CIEDE2000 color-difference formula: implementation notes,
supplementary test data, and mathematical observations", Color Res. Appl. 30(1), 21–30, 2005.
CIE 142-2001, Improvement to industrial colour-difference evaluation.
"""

from __future__ import annotations

import numpy as np

from ._common import check_count, display_referred, prepare

__all__ = ["lab_from_linear_srgb", "delta_e2000_map", "delta_e2000", "delta_e2000_per_view"]

#: Percentile reported next to the mean.
PERCENTILE = 95.0


def _srgb():
    """colour-science's sRGB colourspace with the matrices derived from its primaries and D65
    white, so that RGB (1, 1, 1) is exactly the white point (a* = b* = 0)."""
    import colour

    cs = colour.RGB_COLOURSPACES["sRGB"].copy()
    cs.use_derived_transformation_matrices(True)
    return cs


def lab_from_linear_srgb(rgb) -> np.ndarray:
    """CIE L*a*b* (D65, display white Y = 1 → L* = 100) of linear sRGB values ``(..., 3)``.

    No clipping here (the metrics clip before calling it); values must be finite.
    """
    import colour

    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.shape[-1:] != (3,):
        raise ValueError(f"lab_from_linear_srgb: last axis must hold RGB (3), got shape {rgb.shape}")
    if not np.all(np.isfinite(rgb)):
        raise ValueError("lab_from_linear_srgb: input contains non-finite values")
    cs = _srgb()
    xyz = colour.RGB_to_XYZ(rgb, cs, illuminant=cs.whitepoint, chromatic_adaptation_transform=None,
                            apply_cctf_decoding=False)
    with colour.utilities.domain_range_scale("reference"):
        return np.asarray(colour.XYZ_to_Lab(xyz, cs.whitepoint), dtype=np.float64)


def delta_e2000_map(perceived, target, *, beta=1.0, weights=None, rays: str = "constrained",
                    clip: bool = True):
    """Per-ray ΔE 2000 ``(N, H, W)`` and the mask of the scored rays.

    Parameters
    ----------
    perceived, target : (N, H, W, 3) or (H, W, 3) float
        Linear sRGB views, display white = 1.
    beta : float or array broadcastable to (N, H, W)
    weights : Weights or (N, H, W) bool, optional
        Constrained rays (default: all rays).
    rays : {"constrained", "window"}
    clip : bool
        Clip ``perceived/β`` and ``target`` to [0, 1] first (default; False keeps out-of-gamut
        values, e.g. to check the formula on given Lab pairs).

    Returns
    -------
    de : (N, H, W) float
        ΔE 2000 (0 on unscored rays).
    scored : (N, H, W) bool
    """
    import colour

    Rb, L, w = prepare(perceived, target, beta, weights, rays)
    Rb, L = Rb[w], L[w]
    if clip:
        Rb, L = display_referred(Rb), display_referred(L)
    de = np.zeros(w.shape)
    if Rb.size:
        de[w] = colour.delta_E(lab_from_linear_srgb(Rb), lab_from_linear_srgb(L), method="CIE 2000")
    return de, w


def delta_e2000_per_view(perceived, target, *, beta=1.0, weights=None,
                         rays: str = "constrained") -> tuple[np.ndarray, np.ndarray]:
    """Per-view mean and 95th percentile of ΔE 2000 over the scored rays.

    Returns
    -------
    mean, p95 : (N,) float
        NaN for a view with no scored ray. See the module for the conventions.
    """
    de, w = delta_e2000_map(perceived, target, beta=beta, weights=weights, rays=rays)
    mean = np.full(w.shape[0], np.nan)
    p95 = np.full(w.shape[0], np.nan)
    for i in range(w.shape[0]):
        if w[i].any():
            mean[i] = de[i][w[i]].mean()
            p95[i] = np.percentile(de[i][w[i]], PERCENTILE)
    return mean, p95


def delta_e2000(perceived, target, *, beta=1.0, weights=None,
                rays: str = "constrained") -> tuple[float, float]:
    """Mean and 95th percentile of ΔE 2000 pooled over the scored rays of all views.

    Returns
    -------
    mean, p95 : float
        See the module for the conventions.
    """
    de, w = delta_e2000_map(perceived, target, beta=beta, weights=weights, rays=rays)
    check_count(int(w.sum()))
    v = de[w]
    return float(v.mean()), float(np.percentile(v, PERCENTILE))
