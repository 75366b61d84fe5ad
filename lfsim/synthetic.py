"""Analytic light fields: textured planes at known depths, ray-cast exactly.

Used where a physically rendered scene is not needed: tests of the factorization core (the
analytic cases of DESIGN.md §3), quick experiment runs, and as an independent reference for the
Mitsuba renderer. Each view pixel is the ray from the eye through the pixel centre on the
reference plane (``docs/geometry.md``); it meets plane ``z`` at ``p − (p − e)·z/e_z``. The
nearest opaque plane (largest z) that covers the hit point is seen.

Textures are smooth random images (bilinear interpolation of a coarse random grid), so the
light field is band-limited; ``edges=True`` adds a hard checker pattern for high-contrast cases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Display, check_eyes

__all__ = ["TexturedPlane", "raycast_planes", "planes_views", "default_planes"]


@dataclass(frozen=True)
class TexturedPlane:
    """An opaque rectangle parallel to the display at depth ``z_m`` with an RGB texture.

    Parameters
    ----------
    z_m : float
        Depth of the plane in the display frame, metres (+ toward the viewer).
    center_m : (2,) float
        Centre of the rectangle (x, y), metres.
    size_m : (2,) float
        Width and height of the rectangle, metres (``inf`` for an unbounded background).
    texture : (h, w, 3) float
        Linear RGB texture in [0, 1]; texel (0, 0) is the top-left corner of the rectangle.
    texel_m : float
        Size of one texel, metres (the texture tiles periodically beyond its extent).
    """

    z_m: float
    center_m: tuple[float, float]
    size_m: tuple[float, float]
    texture: np.ndarray
    texel_m: float

    def sample(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear, periodic texture lookup at plane points (x, y) metres → ``(..., 3)``."""
        th, tw, _ = self.texture.shape
        # continuous texel coordinates, texel centres at integer + 0.5
        u = (x - (self.center_m[0] - 0.5 * tw * self.texel_m)) / self.texel_m - 0.5
        v = ((self.center_m[1] + 0.5 * th * self.texel_m) - y) / self.texel_m - 0.5
        u0, v0 = np.floor(u), np.floor(v)
        fu, fv = (u - u0)[..., None], (v - v0)[..., None]
        i0, j0 = v0.astype(np.int64) % th, u0.astype(np.int64) % tw
        i1, j1 = (i0 + 1) % th, (j0 + 1) % tw
        t = self.texture
        return ((1 - fv) * ((1 - fu) * t[i0, j0] + fu * t[i0, j1])
                + fv * ((1 - fu) * t[i1, j0] + fu * t[i1, j1]))

    def covers(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return ((np.abs(x - self.center_m[0]) <= 0.5 * self.size_m[0])
                & (np.abs(y - self.center_m[1]) <= 0.5 * self.size_m[1]))


def raycast_planes(planes, eyes, display: Display) -> np.ndarray:
    """Exact views of opaque textured planes, ``(N, H, W, 3)`` float32 linear.

    Parameters
    ----------
    planes : sequence of TexturedPlane
        Any order; occlusion is resolved per ray (largest z in front). Rays that hit no plane
        are black.
    eyes : (N, 3) float
        Eye points, metres, z above every plane.
    display : Display
    """
    eyes = check_eyes(eyes)
    zs = [p.z_m for p in planes]
    if zs and max(zs) >= eyes[:, 2].min():
        raise ValueError(f"plane at z = {max(zs)} m is not in front of every eye (eye z >= {eyes[:, 2].min()} m)")
    p = display.pixel_centers()                                  # (H, W, 3)
    out = np.zeros((eyes.shape[0],) + display.shape + (3,), dtype=np.float64)
    for i, e in enumerate(eyes):
        seen = np.zeros(display.shape, dtype=bool)
        for plane in sorted(planes, key=lambda q: -q.z_m):      # nearest first
            t = plane.z_m / e[2]
            x = p[..., 0] - (p[..., 0] - e[0]) * t
            y = p[..., 1] - (p[..., 1] - e[1]) * t
            hit = plane.covers(x, y) & ~seen
            if hit.any():
                out[i][hit] = plane.sample(x[hit], y[hit])
            seen |= hit
    return out.astype(np.float32)


def _texture(rng: np.random.Generator, shape, *, edges: bool, lo=0.05, hi=0.95) -> np.ndarray:
    coarse = rng.uniform(lo, hi, size=(shape[0] // 4 + 2, shape[1] // 4 + 2, 3))
    # upsample the coarse grid bilinearly 4× → smooth, band-limited colour texture
    yi = np.linspace(0, coarse.shape[0] - 1.001, shape[0])
    xi = np.linspace(0, coarse.shape[1] - 1.001, shape[1])
    y0, x0 = np.floor(yi).astype(int), np.floor(xi).astype(int)
    fy, fx = (yi - y0)[:, None, None], (xi - x0)[None, :, None]
    c = coarse
    tex = ((1 - fy) * ((1 - fx) * c[y0][:, x0] + fx * c[y0][:, x0 + 1])
           + fy * ((1 - fx) * c[y0 + 1][:, x0] + fx * c[y0 + 1][:, x0 + 1]))
    if edges:
        ii, jj = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
        checker = (((ii // 8) + (jj // 8)) % 2).astype(float)[..., None]
        tex = np.where(checker > 0, np.minimum(hi, tex + 0.5), np.maximum(lo, tex - 0.5))
    return tex


def default_planes(display: Display, depths_m=(-0.03, 0.0, 0.02), *, seed: int = 0,
                   edges: bool = False) -> list[TexturedPlane]:
    """Planes at the given depths: the deepest unbounded, nearer ones smaller, staggered.

    Plane k (sorted far to near) covers a rectangle that shrinks to 70 %, 45 %, ... of the
    window and is offset alternately left/right, so every depth is visible from near-frontal
    eyes. Texel size is 8 display pixels (the content stays resolvable at every depth).
    """
    rng = np.random.default_rng(seed)
    w, h = display.size_m
    cx, cy = display.center_m
    planes = []
    for k, z in enumerate(sorted(depths_m)):
        if k == 0:
            size, centre = (np.inf, np.inf), (cx, cy)
        else:
            f = 0.7 ** k
            sx = (1 if k % 2 else -1) * 0.15 * w
            size, centre = (f * w, f * h), (cx + sx, cy + 0.1 * h * (1 if k % 2 else -1))
        planes.append(TexturedPlane(float(z), centre, size, _texture(rng, (64, 64), edges=edges),
                                    texel_m=8 * display.pitch_m))
    return planes


def planes_views(eyes, display: Display, depths_m=(-0.03, 0.0, 0.02), *, seed: int = 0,
                 edges: bool = False) -> np.ndarray:
    """Views ``(N, H, W, 3)`` float32 of :func:`default_planes` from the given eyes."""
    return raycast_planes(default_planes(display, depths_m, seed=seed, edges=edges), eyes, display)
