"""Constrained-ray sets W: tracked eye points or a conventional field-of-view grid.

A view pixel (ray) is constrained (W = 1) iff all its bilinear taps on both layers lie inside the
display window (``docs/geometry.md``). Tracked mode constrains the rays through the given eye
points (optionally several per eye: :func:`lfsim.cone_points`); conventional mode a grid of
views covering a field of view at the viewing distance (paper Fig. 6(b)).

References
----------
Chen et al., J. SID 22 (2014), §3.2 (objective with W), Fig. 2 (W as a sparse matrix, "nz").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import DEFAULT_VIEW_DISTANCE_M, Display, check_eyes, conventional_eyes

__all__ = ["Weights", "tracked_weights", "conventional_weights"]


@dataclass(frozen=True)
class Weights:
    """Binary weights W: which view pixels (rays) the factorization constrains.

    Attributes
    ----------
    masks : (N, H, W) bool
        ``masks[i, r, c]``: the ray from eye ``i`` through view pixel ``(r, c)`` is constrained.
    eyes : (N, 3) float64
        Eye / view points, metres, display frame.
    display : Display
    """

    masks: np.ndarray
    eyes: np.ndarray
    display: Display

    @property
    def nz(self) -> int:
        """Number of constrained rays (non-zeros of W; the paper's Fig. 2 'nz')."""
        return int(np.count_nonzero(self.masks))

    @property
    def fraction(self) -> float:
        """Constrained rays over all rays ``N·H·W``."""
        return self.nz / max(self.masks.size, 1)

    @property
    def per_view(self) -> np.ndarray:
        """Constrained rays per view ``(N,)`` int."""
        return self.masks.reshape(self.masks.shape[0], -1).sum(axis=1)

    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """(front pixel, rear pixel) flat indices ``row·W + col`` of every constrained ray.

        Each ray is assigned the pixel of each layer that contains its hit point (nearest pixel,
        ``floor(u_L)``), as in the paper's Fig. 2 where W is a sparse matrix over (front, rear)
        pixel pairs. Returns two ``(nz,)`` int64 arrays, ordered by view, row, column.
        """
        H, W = self.display.shape
        aff = self.display.layer_affine(self.eyes)
        u = np.arange(W) + 0.5
        v = np.arange(H) + 0.5

        def nearest(a, bu, bv):
            cu = np.clip(np.floor(a[:, None] * u[None, :] + bu[:, None]), 0, W - 1).astype(np.int64)
            cv = np.clip(np.floor(a[:, None] * v[None, :] + bv[:, None]), 0, H - 1).astype(np.int64)
            return cv[:, :, None] * W + cu[:, None, :]                   # (N, H, W)

        front = nearest(aff["front_a"], aff["front_bu"], aff["front_bv"])
        rear = nearest(aff["rear_a"], aff["rear_bu"], aff["rear_bv"])
        return front[self.masks], rear[self.masks]


def _geometric_masks(eyes: np.ndarray, display: Display) -> np.ndarray:
    from .raymap import build_tables

    return build_tables(eyes, display, inverse=False).mask()


def tracked_weights(eyes, display: Display) -> Weights:
    """W for tracked eye points: every in-window ray through each eye point.

    Parameters
    ----------
    eyes : (N, 3) float
        Eye points (metres, display frame, z > 0), e.g. two eyes, or several points per eye
        for a view cone.
    display : Display
    """
    eyes = check_eyes(eyes)
    return Weights(masks=_geometric_masks(eyes, display), eyes=eyes, display=display)


def conventional_weights(fov_deg, views, distance_m: float = DEFAULT_VIEW_DISTANCE_M,
                         display: Display | None = None) -> Weights:
    """W of a conventional (untracked) display: a grid of views over a field of view.

    Parameters
    ----------
    fov_deg : float or (h, v)
        Full field of view, degrees.
    views : int or (nh, nv)
        Views per axis (:func:`lfsim.conventional_eyes`).
    distance_m : float
        Viewing distance, metres.
    display : Display
        Required.
    """
    if display is None:
        raise ValueError("conventional_weights: a display is required")
    eyes = conventional_eyes(fov_deg, views, distance_m)
    return Weights(masks=_geometric_masks(eyes, display), eyes=eyes, display=display)
