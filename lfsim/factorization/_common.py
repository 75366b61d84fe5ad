"""Input validation, initialisation and the result type shared by all factorization methods."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import Display, check_eyes
from ..masks import Masks

__all__ = ["Problem", "FactorizeResult", "prepare", "random_init", "INIT_RANGE"]

#: Seeded random initialisation: F and G i.i.d. uniform on this interval (float32).
INIT_RANGE = (0.1, 1.0)


@dataclass
class FactorizeResult:
    """Output of :func:`lfsim.factorize`.

    Attributes
    ----------
    masks : Masks
        ``masks.front`` / ``masks.rear`` ``(T, H, W, 3)`` float32 in [0, 1] with metadata.
    history : list of dict
        One entry per iteration ``k = 1..K`` with ``iteration``, ``energy`` (½ Σ W‖βL − R‖²
        after iteration k, lfsim's exact operator), ``psnr_db`` (R/β vs L over constrained
        rays, or None with ``history_psnr=False``) and ``seconds`` (wall time of the step that
        computed iteration k; for ``"exact"`` the entries sum to the wall time of the call, for
        ``"paper-shader"`` they time the shader's passes only, not the exact-energy evaluation
        done for the history).
    initial_energy : float
        Energy of the initial masks.
    method : str
    backend : str
    unclamped : (front, rear) or None
        With ``clamp=False``: the final layers before clipping to [0, 1] for ``masks``.
    """

    masks: Masks
    history: list = field(default_factory=list)
    initial_energy: float = float("nan")
    method: str = ""
    backend: str = ""
    unclamped: tuple | None = None


    @property
    def energy(self) -> float:
        """Final energy (initial energy if no iteration ran)."""
        return self.history[-1]["energy"] if self.history else self.initial_energy


@dataclass
class Problem:
    """Validated inputs of one factorization (float32 arrays, shapes checked)."""

    views: np.ndarray          # (N, H, W, 3) float32
    eyes: np.ndarray           # (N, 3) float64
    display: Display
    rank: int
    beta: np.ndarray           # (N, H, W) float32 (broadcast), > 0
    beta_scalar: float | None  # the scalar β if it was one
    gain: np.ndarray | None    # (N, H, W, 3) float32 or None
    mask: np.ndarray           # (N, H, W) bool: geometric & user weights
    user_mask: np.ndarray | None  # (N, H, W) bool as given, or None
    iterations: int
    front0: np.ndarray         # (T, H, W, 3) float32
    rear0: np.ndarray
    eps: float
    clamp: bool

    @property
    def N(self) -> int:
        return int(self.views.shape[0])


def random_init(rank: int, shape, seed: int):
    """Seeded initial masks: front then rear drawn i.i.d. uniform on :data:`INIT_RANGE`.

    Uses ``numpy.random.default_rng(seed)``; returns two ``(T, H, W, 3)`` float32 arrays.
    """
    H, W = shape
    rng = np.random.default_rng(seed)
    lo, hi = INIT_RANGE
    front = rng.uniform(lo, hi, size=(rank, H, W, 3)).astype(np.float32)
    rear = rng.uniform(lo, hi, size=(rank, H, W, 3)).astype(np.float32)
    return front, rear


def _check_layer(a, name, rank, H, W):
    a = np.asarray(a)
    if a.ndim != 4 or a.shape != (rank, H, W, 3):
        raise ValueError(f"init {name} masks must have shape (rank={rank}, {H}, {W}, 3), got {a.shape}")
    a = a.astype(np.float32)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"init {name} masks contain non-finite values")
    if a.min() < 0.0 or a.max() > 1.0:
        raise ValueError(f"init {name} masks must lie in [0, 1], got [{a.min():g}, {a.max():g}]")
    return np.ascontiguousarray(a)


def prepare(views, eyes, display, *, rank, beta, iterations, init=None, seed=0, weights=None,
            ray_gain=None, eps=1e-9, clamp=True, draw_init=True) -> Problem:
    """Validate and normalise the arguments of :func:`lfsim.factorize` (ValueError on bad input).

    ``draw_init=False`` with ``init=None`` skips the random initialisation (``front0`` and
    ``rear0`` are None): for a caller that continues from layers it already holds.
    """
    from ..weights import Weights, tracked_weights

    if not isinstance(display, Display):
        raise ValueError(f"display must be an lfsim.Display, got {type(display).__name__}")
    eyes = check_eyes(eyes, display=display)
    H, W = display.shape
    if H < 2 or W < 2:
        raise ValueError(f"the display window must be at least 2x2 pixels, got {W}x{H}")
    v = np.asarray(views)
    if v.ndim != 4 or v.shape[-1] != 3:
        raise ValueError(f"views must have shape (N, H, W, 3), got {v.shape}")
    if v.shape[1:3] != (H, W):
        raise ValueError(f"views are {v.shape[2]}x{v.shape[1]} but the display window is {W}x{H}")
    if v.shape[0] != eyes.shape[0]:
        raise ValueError(f"{v.shape[0]} views but {eyes.shape[0]} eye points: one eye per view is needed")
    v = np.ascontiguousarray(v, dtype=np.float32)
    if not np.all(np.isfinite(v)):
        bad = np.argwhere(~np.isfinite(v))[0].tolist()
        raise ValueError(f"views contain non-finite values (first at index {bad})")
    if v.size and v.min() < 0:
        bad = np.argwhere(v < 0)[0].tolist()
        raise ValueError(f"views must be non-negative (linear radiance), got {v.min():g} at index {bad}")
    if isinstance(rank, bool) or int(rank) != rank or rank < 1:
        raise ValueError(f"rank must be an integer >= 1, got {rank!r}")
    rank = int(rank)
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 0:
        raise ValueError(f"iterations must be an integer >= 0, got {iterations!r}")
    N = v.shape[0]
    b = np.asarray(beta, dtype=np.float64)
    try:
        bb = np.broadcast_to(b, (N, H, W)).astype(np.float32)
    except ValueError:
        raise ValueError(f"beta must be a scalar or broadcastable to (N, H, W) = {(N, H, W)}, "
                         f"got shape {b.shape}") from None
    if not np.all(np.isfinite(bb)) or bb.min() <= 0:
        raise ValueError(f"beta must be positive and finite, got range [{bb.min():g}, {bb.max():g}]")
    beta_scalar = float(b) if b.ndim == 0 else None
    gain = None
    if ray_gain is not None:
        g = np.asarray(ray_gain, dtype=np.float64)
        try:
            gain = np.ascontiguousarray(np.broadcast_to(g, (N, H, W, 3)), dtype=np.float32)
        except ValueError:
            raise ValueError(f"ray_gain must be broadcastable to (N, H, W, 3) = {(N, H, W, 3)}, "
                             f"got shape {g.shape}") from None
        if not np.all(np.isfinite(gain)) or gain.min() < 0:
            raise ValueError("ray_gain must be finite and >= 0")
    geo = tracked_weights(eyes, display).masks
    user_mask = None
    if weights is None:
        mask = geo
    else:
        wm = weights.masks if isinstance(weights, Weights) else np.asarray(weights)
        if wm.shape != (N, H, W):
            raise ValueError(f"weights must be (N, H, W) = {(N, H, W)} booleans, got {wm.shape}")
        user_mask = wm.astype(bool)
        mask = geo & user_mask
    if not (np.isfinite(eps) and eps >= 0):
        raise ValueError(f"eps must be finite and >= 0, got {eps!r}")
    if init is None:
        front0, rear0 = random_init(rank, (H, W), seed) if draw_init else (None, None)
    else:
        if isinstance(init, Masks):
            f0, r0 = init.front, init.rear
        else:
            try:
                f0, r0 = init
            except (TypeError, ValueError):
                raise ValueError("init must be a Masks object or a (front, rear) pair") from None
        front0 = _check_layer(f0, "front", rank, H, W)
        rear0 = _check_layer(r0, "rear", rank, H, W)
    return Problem(views=v, eyes=eyes, display=display, rank=rank, beta=bb, beta_scalar=beta_scalar,
                   gain=gain, mask=mask, user_mask=user_mask, iterations=int(iterations), front0=front0, rear0=rear0,
                   eps=float(eps), clamp=bool(clamp))
