"""Non-polarizing elements of the stack: backlight, diffuser, misalignment, LC temporal response.

Each is a frozen dataclass with physical parameters (SI units, or a unit suffix) and an
``enabled`` switch; the model ladder (:mod:`lfsim.stack.ladder`) composes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Backlight", "Diffuser", "Misalignment", "LCResponse"]


def _finite(obj, name, *, lo=None, hi=None, lo_open=False):
    v = getattr(obj, name)
    ok = isinstance(v, (int, float)) and math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v <= hi
    if not ok:
        rng = f"{'(' if lo_open else '['}{lo}, {hi}]"
        raise ValueError(f"{type(obj).__name__}.{name} must be a finite number in {rng}, got {v!r}")


@dataclass(frozen=True)
class Backlight:
    """Edge/direct-lit LCD backlight.

    Parameters
    ----------
    luminance_cd_m2 : float
        On-axis luminance of the backlight at the panel centre, cd/m²: the absolute scale of
        :func:`lfsim.stack.perceived_luminance` (the views of :func:`lfsim.stack.simulate` are
        relative).
    nonuniformity : float
        Fractional luminance drop at the panel corners, quadratic in the distance from the
        centre (0.1: corners 10 % darker). [0, 1).
    falloff_exponent : float
        m in the ``cos^m ϑ`` angular falloff of the radiance (ϑ = emission angle in air; 0 is a
        Lambertian emitter, whose radiance is direction independent).
    """

    luminance_cd_m2: float = 300.0
    nonuniformity: float = 0.1
    falloff_exponent: float = 1.0
    enabled: bool = True

    def __post_init__(self):
        _finite(self, "luminance_cd_m2", lo=0.0, lo_open=True, hi=1e6)
        _finite(self, "nonuniformity", lo=0.0, hi=0.999)
        _finite(self, "falloff_exponent", lo=0.0, hi=50.0)

    def factor(self, x_m, y_m, kx, ky, half_size_m) -> np.ndarray:
        """Relative radiance ``(1 − u r²/r_c²)·cos^m ϑ`` at rear-layer points toward directions.

        Parameters
        ----------
        x_m, y_m : (...) float
            Position on the rear layer, metres (panel centre at 0).
        kx, ky : (...) float
            Air direction cosines of the ray.
        half_size_m : (2,) float
            Half width and half height of the physical panel, metres (``r_c`` = half diagonal).
        """
        if not self.enabled:
            return np.ones(np.broadcast(x_m, kx).shape, dtype=np.float32)
        rc2 = half_size_m[0] ** 2 + half_size_m[1] ** 2
        spatial = 1.0 - self.nonuniformity * (np.square(x_m) + np.square(y_m)) / rc2
        cos_t = np.sqrt(np.maximum(1.0 - np.square(kx) - np.square(ky), 0.0))
        return (spatial * cos_t ** self.falloff_exponent).astype(np.float32)


@dataclass(frozen=True)
class Diffuser:
    """Mild diffusing film in front of the rear panel (paper §4.1), against moiré.

    Seen through the film, the rear layer is blurred by a Gaussian of standard deviation
    ``σ = gap · tan(scatter)`` (the film sits ``gap`` in front of the rear LC layer: glass and
    polarizer), and a fraction ``depolarization`` of the light leaves it unpolarized, which the
    front cell cannot modulate (a floor on the front panel's contrast of about
    ``2 / depolarization``).

    Parameters
    ----------
    gap_m : float
        Distance from the rear LC layer to the scattering surface, metres.
    scatter_deg : float
        Standard deviation of the scattering angle, degrees.
    depolarization : float
        Fraction of the polarized light that leaves the film depolarized, [0, 1].
    """

    gap_m: float = 1.1e-3
    scatter_deg: float = 10.0
    depolarization: float = 0.005
    enabled: bool = True

    def __post_init__(self):
        _finite(self, "gap_m", lo=0.0, hi=0.1)
        _finite(self, "scatter_deg", lo=0.0, hi=80.0)
        _finite(self, "depolarization", lo=0.0, hi=1.0)

    @property
    def sigma_m(self) -> float:
        """Blur standard deviation on the rear layer, metres."""
        return self.gap_m * math.tan(math.radians(self.scatter_deg))


@dataclass(frozen=True)
class Misalignment:
    """Front panel placed off its nominal position.

    Parameters
    ----------
    shift_m : (dx, dy)
        Front-layer translation in the display plane, metres.
    rotation_deg : float
        Front-layer rotation about the panel centre (counter-clockwise seen by the viewer).
    gap_error_m : float
        Actual layer spacing minus the nominal ``Display.spacing_m``, metres (split evenly
        between the layers about z = 0).
    """

    shift_m: tuple[float, float] = (0.0, 0.0)
    rotation_deg: float = 0.0
    gap_error_m: float = 0.0
    enabled: bool = True

    def __post_init__(self):
        if len(self.shift_m) != 2 or not all(math.isfinite(s) and abs(s) < 0.1 for s in self.shift_m):
            raise ValueError(f"Misalignment.shift_m must be two finite offsets below 10 cm, got {self.shift_m!r}")
        _finite(self, "rotation_deg", lo=-10.0, hi=10.0)
        _finite(self, "gap_error_m", lo=-0.05, hi=0.05)

    @property
    def is_identity(self) -> bool:
        return (not self.enabled) or (tuple(self.shift_m) == (0.0, 0.0) and self.rotation_deg == 0.0
                                      and self.gap_error_m == 0.0)


@dataclass(frozen=True)
class LCResponse:
    """First-order liquid-crystal response across the T sub-frames.

    Within sub-frame t (duration Δ = 1/refresh) each pixel's optical response relaxes from its
    previous value toward the new target as ``R_t + (S_t − R_t) e^{−s/τ}``; the sequence of
    sub-frames repeats, so the start values ``S_t`` are the periodic steady state. The eye
    averages the product of the two layers' responses over the sub-frame exactly
    (:func:`relaxation_coefficients`).

    Parameters
    ----------
    tau_ms : float
        Response time constant, milliseconds (TN gaming panels: 2–5 ms grey-to-grey with
        overdrive; sub-frames at 144 Hz last 6.94 ms).
    """

    tau_ms: float = 3.0
    enabled: bool = True

    def __post_init__(self):
        _finite(self, "tau_ms", lo=0.0, lo_open=True, hi=1000.0)

    def relaxation_coefficients(self, subframe_s: float) -> tuple[float, float, float]:
        """``(a, c1, c2)``: ``a = e^{−Δ/τ}``, ``c1 = ⟨e^{−s/τ}⟩``, ``c2 = ⟨e^{−2s/τ}⟩`` over a sub-frame."""
        r = subframe_s / (self.tau_ms * 1e-3)
        a = math.exp(-r)
        return a, (1.0 - a) / r, (1.0 - a * a) / (2.0 * r)

    def start_values(self, targets, subframe_s: float) -> np.ndarray:
        """Periodic steady-state start values ``S_t`` (same shape as ``targets``, T first)."""
        a, _, _ = self.relaxation_coefficients(subframe_s)
        T = targets.shape[0]
        s = np.zeros_like(targets[0])
        for k in range(T):
            s = s + (a ** (T - 1 - k)) * (1.0 - a) * targets[k]
        s = s / (1.0 - a ** T)
        out = np.empty_like(targets)
        for t in range(T):
            out[t] = s
            s = a * s + (1.0 - a) * targets[t]
        return out
