"""Angle-dependent brightness of the stack: the paper's Gaussian model (§4.2.3) and its fit.

The stack is dimmer off-axis; the paper models the white as ``exp(−θ²/a² − φ²/b²)`` with θ/φ
the horizontal/vertical viewing angles. :func:`fit_angular_falloff` fits a, b to the simulated
stack's white (:func:`stack_white`, both layers at full transmittance) by linear least squares
on ``−ln W``; :func:`angular_gain` is the model the ``gamma`` rung applies, :func:`beta_map` the
paper's compensation ``β = β0 · exp(θ²/a² + φ²/b²)``. Below the model ladder (the ``gamma`` rung
uses it); the factorization-side studies are in :mod:`lfsim.stack.compensation`.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..geometry import Display
from .panel import LCDStack, dot4, stack_tables
from .sampling import view_angles

__all__ = ["stack_white", "fit_angular_falloff", "angular_gain", "beta_map"]


def stack_white(stack: LCDStack | None, theta_deg, phi_deg, *, channel: int = 1,
                falloff_exponent: float = 0.0) -> np.ndarray:
    """Relative white-white transmission of the stack toward horizontal/vertical angles (degrees).

    The direction is ``(tan θ, tan φ, 1)`` normalised; 1 at normal incidence. Shapes broadcast.
    ``falloff_exponent``: the backlight's cos^m radiance falloff (:class:`Backlight`), included.
    """
    tab = stack_tables(stack)
    th, ph = np.broadcast_arrays(np.radians(theta_deg), np.radians(phi_deg))
    d = np.stack([np.tan(th), np.tan(ph), np.ones_like(th)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    taps = tab.direction_taps(d[..., 0], d[..., 1])
    one = np.ones(th.shape)
    w = dot4(tab.lookup("front", channel, one, taps), tab.lookup("rear", channel, one, taps)).astype(np.float64)
    r0, f0 = tab.on_axis()
    return w * d[..., 2] ** falloff_exponent / dot4(f0[channel, -1], r0[channel, -1])


@lru_cache(maxsize=16)
def _fit(stack: LCDStack, channel: int, h_max: float, v_max: float, m: float):
    th, ph = np.meshgrid(np.linspace(-h_max, h_max, 17), np.linspace(-v_max, v_max, 13))
    w = stack_white(stack, th, ph, channel=channel, falloff_exponent=m)
    y = -np.log(np.maximum(w, 1e-6)).ravel()
    A = np.stack([th.ravel() ** 2, ph.ravel() ** 2], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    ia, ib = (max(float(c), 1e-12) for c in coef)
    return math.sqrt(1.0 / ia), math.sqrt(1.0 / ib)


def fit_angular_falloff(stack: LCDStack | None = None, *, channel: int = 1, h_max_deg: float = 40.0,
                        v_max_deg: float = 30.0, falloff_exponent: float = 1.0) -> tuple[float, float]:
    """Fit the paper's a, b (degrees) to the simulated stack's white over ±h_max × ±v_max degrees.

    ``falloff_exponent`` is the backlight's cos^m falloff (``Backlight.falloff_exponent``), part
    of what a camera calibrating the real screen sees.
    """
    if not (0 < h_max_deg < 80 and 0 < v_max_deg < 80):
        raise ValueError(f"fit range must be within (0, 80) degrees, got {h_max_deg}, {v_max_deg}")
    return _fit(LCDStack() if stack is None else stack, int(channel), float(h_max_deg), float(v_max_deg),
                float(falloff_exponent))


def angular_gain(display: Display, eyes, a_deg: float, b_deg: float, *, per_pixel: bool = True) -> np.ndarray:
    """The paper's brightness model ``exp(−θ²/a² − φ²/b²)`` (θ, φ in degrees), ``(N, H, W)`` float32."""
    th, ph = view_angles(display, eyes, per_pixel=per_pixel)
    g = np.exp(-(np.degrees(th) / a_deg) ** 2 - (np.degrees(ph) / b_deg) ** 2)
    return np.broadcast_to(g, (g.shape[0],) + display.shape).astype(np.float32)


def beta_map(display: Display, eyes, beta0: float, a_deg: float, b_deg: float, *,
             per_pixel: bool = True) -> np.ndarray:
    """Paper §4.2.3: ``β = β0 · exp(θ²/a² + φ²/b²)``, ``(N, H, W)`` float32 (per screen: constant per view)."""
    if not beta0 > 0:
        raise ValueError(f"beta0 must be positive, got {beta0!r}")
    return (beta0 / angular_gain(display, eyes, a_deg, b_deg, per_pixel=per_pixel)).astype(np.float32)
