"""Motion estimation from a tracker stream and view cones scaled to its error and latency.

Paper §3.3: the discrete pixels give every constrained eye point a "free" view cone of width
``pp·z/d`` (0.7 cm at 75 cm for the prototype); wider cones are made by constraining more
points around each eye, at the price of a denser weight matrix. lfsim sizes the cone to what
the tracker can guarantee: the eye is expected within

    r = k·σ + f·|v|·L + v_hold·max(0, age − stale_after)

of the (predicted) eye point, with σ the measured position noise, v the measured head
velocity, L the end-to-end latency (tracker capture → first photon), f = 1 without prediction
and ``prediction_residual`` (default 0.5) with constant-velocity prediction, and the last term
widening the cone while the tracker holds a stale pose. Each constrained point covers
±w/2 (w = pp·z/d), so points are placed on a circle of radius ``r − w/2`` around the eye, spaced
at most w apart, up to ``max_points`` per eye (:func:`lfsim.geometry.cone_points`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..geometry import Display, check_eyes, cone_points, free_cone_width

__all__ = ["MotionEstimator", "ViewConePolicy", "ConeSpec"]


class MotionEstimator:
    """Constant-velocity fit to the last ``window`` new samples of a tracker.

    Attributes after :meth:`update`: ``velocity_m_s`` (3,), ``noise_m`` (per-axis RMS residual
    of the fit, an estimate of the tracker's position noise σ), ``samples``.
    """

    def __init__(self, window: int = 12):
        if window < 3:
            raise ValueError(f"MotionEstimator: window must be >= 3 samples, got {window}")
        self.window = int(window)
        self._t: deque = deque(maxlen=window)
        self._p: deque = deque(maxlen=window)
        self.velocity_m_s = np.zeros(3)
        self.noise_m = 0.0
        self._coef = None

    @property
    def samples(self) -> int:
        return len(self._t)

    def update(self, time_s: float, position_m) -> None:
        """Add one new sample (capture time, head position)."""
        self._t.append(float(time_s))
        self._p.append(np.asarray(position_m, dtype=np.float64).reshape(3))
        n = len(self._t)
        if n < 2:
            return
        t = np.array(self._t)
        t0 = t[-1]
        P = np.stack(self._p)                               # (n, 3)
        A = np.stack([np.ones(n), t - t0], axis=1)          # (n, 2)
        coef, *_ = np.linalg.lstsq(A, P, rcond=None)        # (2, 3): position at t0, velocity
        self._coef = (t0, coef)
        self.velocity_m_s = coef[1]
        if n >= 3:
            res = P - A @ coef
            self.noise_m = float(math.sqrt(np.sum(res ** 2) / (3 * (n - 2))))

    def predict(self, time_s: float) -> np.ndarray | None:
        """Fitted head position at ``time_s`` (None before two samples)."""
        if self._coef is None:
            return None
        t0, coef = self._coef
        return coef[0] + coef[1] * (float(time_s) - t0)

    def reset(self) -> None:
        self._t.clear()
        self._p.clear()
        self.velocity_m_s = np.zeros(3)
        self.noise_m = 0.0
        self._coef = None


@dataclass(frozen=True)
class ConeSpec:
    """A view cone decision.

    Attributes
    ----------
    required_m : float
        Radius within which the eye is expected, metres.
    free_width_m : float
        Free cone width pp·z/d at the eye's distance, metres.
    ring_radius_m : float
        Radius of the ring of extra constrained points (0: the eye point alone suffices).
    points_per_eye : int
        Constrained points per eye (1 + ring points).
    complete : bool
        Whether the points cover the required radius (False when capped by ``max_points``).
    """

    required_m: float
    free_width_m: float
    ring_radius_m: float
    points_per_eye: int
    complete: bool

    def to_dict(self) -> dict:
        return {"required_m": self.required_m, "free_width_m": self.free_width_m, "ring_radius_m": self.ring_radius_m,
                "points_per_eye": self.points_per_eye, "complete": self.complete}


@dataclass(frozen=True)
class ViewConePolicy:
    """How wide a view cone to constrain for a given tracker error, speed and latency.

    Parameters
    ----------
    k_sigma : float
        Multiple of the measured noise σ to cover.
    prediction_residual : float
        Fraction of the motion during the latency left uncovered by prediction (1: no prediction).
    hold_speed_m_s : float
        Assumed head speed while the tracker is stale (cone widens at this rate).
    max_points : int
        Cap on constrained points per eye (1 = never widen).
    max_radius_m : float
        Cap on the ring radius, metres.
    enabled : bool
        False: always the eye point alone.
    """

    k_sigma: float = 2.0
    prediction_residual: float = 0.5
    hold_speed_m_s: float = 0.2
    max_points: int = 9
    max_radius_m: float = 0.03
    enabled: bool = True

    def __post_init__(self):
        if self.max_points < 1:
            raise ValueError(f"ViewConePolicy.max_points must be >= 1, got {self.max_points}")

    def required_radius(self, noise_m: float, speed_m_s: float, latency_s: float, stale_age_s: float = 0.0, *,
                        predicted: bool = True) -> float:
        """Radius (metres) within which the eye is expected at first photon.

        ``predicted``: the cone is centred on the constant-velocity prediction (only
        ``prediction_residual`` of the motion during the latency is left to cover).
        """
        f = self.prediction_residual if predicted else 1.0
        return (self.k_sigma * max(0.0, noise_m) + f * max(0.0, speed_m_s) * max(0.0, latency_s)
                + self.hold_speed_m_s * max(0.0, stale_age_s))

    def spec(self, required_m: float, distance_m: float, display: Display) -> ConeSpec:
        """Points needed to cover ``required_m`` at viewing distance ``distance_m``."""
        w = free_cone_width(display.pitch_m, distance_m, display.spacing_m)
        ring = min(self.max_radius_m, max(0.0, required_m - 0.5 * w))
        if not self.enabled or ring <= 0.0 or self.max_points == 1:
            return ConeSpec(float(required_m), w, 0.0, 1, required_m <= 0.5 * w)
        need = max(3, math.ceil(2 * math.pi * ring / w))
        n = min(need, self.max_points - 1)
        complete = n == need and ring == required_m - 0.5 * w
        return ConeSpec(float(required_m), w, float(ring), 1 + n, bool(complete))

    def points_per_eye_options(self) -> tuple[int, ...]:
        """Every ``points_per_eye`` that :meth:`spec` can return, ascending.

        From :meth:`spec`: 1 (the eye alone: disabled, ``max_points == 1`` or no ring needed),
        or ``1 + min(need, max_points - 1)`` with ``need = max(3, ⌈2π·ring/w⌉) ≥ 3`` any integer
        from 3 up (``w`` and ``ring`` vary with distance, noise, speed and latency), i.e. every
        value in ``4 … max_points``; for ``max_points`` 2 or 3 only ``max_points`` itself.
        The live loop compiles one kernel set per view count at start-up from this
        (:meth:`lfsim.driver.live.LiveLoop.warm_up`).
        """
        if not self.enabled or self.max_points == 1:
            return (1,)
        ring = range(min(4, self.max_points), self.max_points + 1)
        return (1,) + tuple(ring)

    def view_counts(self, n_eyes: int = 2) -> tuple[int, ...]:
        """Every view count N (constrained points) the policy can give ``n_eyes`` tracked eyes.

        ``n_eyes · p`` for each ``p`` of :meth:`points_per_eye_options`; for the defaults
        (``max_points = 9``) and two eyes: 2, 8, 10, 12, 14, 16, 18.
        """
        if isinstance(n_eyes, bool) or int(n_eyes) != n_eyes or n_eyes < 1:
            raise ValueError(f"ViewConePolicy.view_counts: n_eyes must be an integer >= 1, got {n_eyes!r}")
        return tuple(int(n_eyes) * p for p in self.points_per_eye_options())

    def eyes(self, eyes, spec: ConeSpec) -> np.ndarray:
        """Constrained points ``(N·points_per_eye, 3)``: each eye followed by its ring."""
        e = check_eyes(eyes)
        if spec.points_per_eye == 1:
            return e
        return np.concatenate([cone_points(x, spec.ring_radius_m, spec.points_per_eye) for x in e])
