"""Per-axis sampling tables of the view → layer operator (numpy, float64).

The ray map from a view pixel to a layer is affine and separable (``docs/geometry.md``):
``u_L = a_L·u + b_L`` per axis with ``u = c + 0.5`` the view pixel centre. Bilinear sampling at
``u_L`` uses the taps ``j = floor(u_L − 0.5)`` and ``j + 1`` with weights ``1 − f`` and ``f``,
``f = u_L − 0.5 − j``. Everything therefore factors into 1D tables per view and axis:

* forward tables ``j[i, c]``, ``f[i, c]`` (tap and fraction of view column/row ``c``) and the
  per-axis "inside" masks; the constrained mask of view ``i`` is the outer product
  ``W_i(r, c) = my[i, r] & mx[i, c]`` of the per-axis masks of both layers;
* inverse (adjoint) tables: for layer texel ``k`` the view pixels ``c`` whose taps include ``k``
  and their weights (``1 − f`` where ``j(c) = k``, ``f`` where ``j(c) + 1 = k``; 0 for
  unconstrained ``c``). Because ``a_L > 0`` the contributing ``c`` form a short contiguous run:
  2–3 per axis for the front layer (``a_F < 1``) and 1–2 for the rear (``a_G > 1``).

Both the Dr.Jit core and the scipy reference build their operators from these tables, so tap
indices agree exactly and only the floating-point precision of the arithmetic differs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Display, check_eyes

__all__ = ["AxisTaps", "Tables", "axis_taps", "inverse_taps", "build_tables", "shader_inverse", "taps_from_x0"]


@dataclass(frozen=True)
class AxisTaps:
    """Bilinear taps of one layer along one axis for every view.

    Attributes
    ----------
    j : (N, n) int64
        First tap of each view pixel (clipped into ``[0, n_layer − 2]`` where outside).
    f : (N, n) float64
        Weight of the second tap ``j + 1`` (the first has ``1 − f``).
    inside : (N, n) bool
        Both taps lie inside the layer window.
    """

    j: np.ndarray
    f: np.ndarray
    inside: np.ndarray


def axis_taps(a, b, n_view: int, n_layer: int, *, offset: float = 0.5) -> AxisTaps:
    """Taps of the affine map ``x = a·(c + offset) + b`` for view pixel indices ``c``.

    Parameters
    ----------
    a, b : (N,) float
        Scale and shift per view (pixel units).
    n_view, n_layer : int
        Pixels along this axis of the view image and of the layer.
    offset : float
        0.5 for lfsim's pixel-centre convention; the paper's shader evaluates its map at the
        integer index and is handled by passing a shifted ``b`` (see :mod:`.paper_shader`).
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 1)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 1)
    u = np.arange(n_view, dtype=np.float64)[None, :] + offset
    x0 = a * u + b - 0.5                                   # (N, n) tap-space coordinate
    return taps_from_x0(x0, n_layer)


def inverse_taps(taps: AxisTaps, mask: np.ndarray, n_layer: int):
    """Adjoint (gather) tables: for each layer texel, the view pixels that sample it.

    Parameters
    ----------
    taps : AxisTaps
        Forward taps ``(N, n)`` of one layer along one axis.
    mask : (N, n) bool
        Per-axis constrained mask (both layers inside); masked-out pixels get weight 0.
    n_layer : int
        Texels of the layer along this axis.

    Returns
    -------
    index : (N, n_layer, K) int64
        View pixel indices contributing to each texel (padding: 0 with weight 0).
    weight : (N, n_layer, K) float64
        Their bilinear weights.
    """
    N, n = taps.j.shape
    # every (view pixel, tap) pair: texel k, weight; ordered by view pixel within a view
    k = np.stack([taps.j, taps.j + 1], axis=-1).reshape(N, 2 * n)              # (N, 2n)
    w = np.stack([1.0 - taps.f, taps.f], axis=-1).reshape(N, 2 * n)
    c = np.repeat(np.arange(n), 2)[None, :].repeat(N, axis=0)                  # (N, 2n)
    keep = np.repeat(mask, 2, axis=1) & (w != 0.0)
    counts = np.zeros((N, n_layer), dtype=np.int64)
    vi = np.repeat(np.arange(N)[:, None], 2 * n, axis=1)
    np.add.at(counts, (vi[keep], k[keep]), 1)
    K = max(int(counts.max()) if counts.size else 1, 1)
    index = np.zeros((N, n_layer, K), dtype=np.int64)
    weight = np.zeros((N, n_layer, K), dtype=np.float64)
    # rank of each kept entry among the entries of the same (view, texel): j is monotone in c,
    # so sorting by (view, texel, c) groups them
    kv, kk, kc, kw = vi[keep], k[keep], c[keep], w[keep]
    order = np.lexsort((kc, kk, kv))
    kv, kk, kc, kw = kv[order], kk[order], kc[order], kw[order]
    group = kv * n_layer + kk
    first = np.r_[0, np.nonzero(np.diff(group))[0] + 1]
    start = np.repeat(first, np.diff(np.r_[first, group.size]))
    rank = np.arange(group.size) - start
    index[kv, kk, rank] = kc
    weight[kv, kk, rank] = kw
    return index, weight


@dataclass(frozen=True)
class Tables:
    """All per-axis tables of the exact operator for a set of eyes on a display.

    ``x*`` tables are per view column ``(N, W)``, ``y*`` per view row ``(N, H)``; ``F`` is the
    front layer, ``G`` the rear. ``mx``/``my`` are the per-axis constrained masks (both layers'
    taps inside), so the geometric constrained mask of view ``i`` is ``my[i, :, None] &
    mx[i, None, :]``. ``inv`` holds the adjoint tables ``(index, weight)`` keyed by
    ``"xF", "yF", "xG", "yG"``.
    """

    H: int
    W: int
    xF: AxisTaps
    yF: AxisTaps
    xG: AxisTaps
    yG: AxisTaps
    mx: np.ndarray
    my: np.ndarray
    inv: dict

    @property
    def N(self) -> int:
        return int(self.mx.shape[0])

    def mask(self) -> np.ndarray:
        """Geometric constrained mask ``(N, H, W)`` bool."""
        return self.my[:, :, None] & self.mx[:, None, :]


def build_tables(eyes, display: Display, *, inverse: bool = True) -> Tables:
    """Tables of the exact operator (lfsim convention) for ``eyes`` on ``display``."""
    eyes = check_eyes(eyes)
    H, W = display.shape
    aff = display.layer_affine(eyes)
    xF = axis_taps(aff["front_a"], aff["front_bu"], W, W)
    yF = axis_taps(aff["front_a"], aff["front_bv"], H, H)
    xG = axis_taps(aff["rear_a"], aff["rear_bu"], W, W)
    yG = axis_taps(aff["rear_a"], aff["rear_bv"], H, H)
    mx = xF.inside & xG.inside
    my = yF.inside & yG.inside
    inv = {}
    if inverse:
        inv = {"xF": inverse_taps(xF, mx, W), "yF": inverse_taps(yF, my, H),
               "xG": inverse_taps(xG, mx, W), "yG": inverse_taps(yG, my, H)}
    return Tables(H=H, W=W, xF=xF, yF=yF, xG=xG, yG=yG, mx=mx, my=my, inv=inv)


def shader_inverse(a_src, b_src, a_dst, b_dst, n: int):
    """The paper shader's gather maps for one axis, in its integer-index convention.

    The shader maps view index ``p`` to layer index position ``a·p + b`` and samples the texture
    at ``+0.5`` (``mapView2Layer*``). For layer texel ``k`` of the *source* layer the exact
    inverse is the view index position ``pv = (k − b_src)/a_src``; the view images are sampled
    at ``pv + 0.5`` and the other layer at ``a_dst·pv + b_dst + 0.5``.

    Returns
    -------
    view : AxisTaps
        Bilinear taps into the view images ``(N, n)``.
    other : AxisTaps
        Bilinear taps into the other layer ``(N, n)``.
    """
    a_src = np.asarray(a_src, dtype=np.float64).reshape(-1, 1)
    b_src = np.asarray(b_src, dtype=np.float64).reshape(-1, 1)
    k = np.arange(n, dtype=np.float64)[None, :]
    pv = (k - b_src) / a_src                                          # (N, n) view index
    view = taps_from_x0(pv, n)                                      # texture coord pv + 0.5
    other = taps_from_x0(np.asarray(a_dst, dtype=np.float64).reshape(-1, 1) * pv
                          + np.asarray(b_dst, dtype=np.float64).reshape(-1, 1), n)
    return view, other


def taps_from_x0(x0: np.ndarray, n: int) -> AxisTaps:
    """Taps ``floor(x0)``, ``+1`` of tap-space coordinates ``x0 = u − 0.5``."""
    inside = (x0 >= 0.0) & (x0 <= n - 1)
    j = np.floor(x0)
    f = x0 - j
    # x0 == n − 1 exactly: use taps (n−2, n−1) with f = 1 (same value, taps in range)
    edge = inside & (j >= n - 1)
    j = np.where(edge, j - 1, j)
    f = np.where(edge, 1.0, f)
    j = np.clip(j, 0, max(n - 2, 0)).astype(np.int64)
    f = np.where(inside, f, 0.0)
    return AxisTaps(j=j, f=f, inside=inside)
