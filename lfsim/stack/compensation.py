"""Viewing-angle compensation in the factorization (paper §4.2.3) and a model-based variant.

Paper form: the stack is dimmer off-axis, so the factorization asks for more,
``β = β0 · exp(θ²/a² + φ²/b²)`` per screen (θ, φ toward the screen centre) or per pixel, with
θ/φ the horizontal/vertical viewing angles and a, b calibrated on the panel. lfsim fits a, b to
the simulated stack's white (both layers at full transmittance): ``W(θ, φ)/W(0) ≈
exp(−θ²/a² − φ²/b²)`` by linear least squares on ``−ln W``.

Model-based forms (beyond the paper): the factorization models ``R' = gain · R`` with the
per-ray, per-channel white transmission of the simulated stack as ``gain``
(:func:`model_ray_gain`, passed as ``ray_gain=`` to :func:`lfsim.factorize`), so it needs no
fitted constants and captures the vertical asymmetry the Gaussian cannot. A white gain cannot
undo the TN's change of *grey-scale shape* off-axis (greys wash out below, invert above), so the
second model-based form also drives the panel with a calibration aimed at the tracked head
(``StackParams(calibration="tracked")``: each screen tile inverts its response toward the head),
which leaves only the white falloff, which ``ray_gain`` then compensates.

:func:`compensation_study` measures both against no compensation.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..geometry import Display, check_eyes
from .panel import LCDStack, dot4, stack_tables
from .sampling import constrained, view_angles

__all__ = ["fit_angular_falloff", "angular_gain", "beta_map", "model_ray_gain", "compensation_study",
           "stack_white"]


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


def model_ray_gain(display: Display, eyes, *, params=None, model: str = "tn") -> np.ndarray:
    """Per-ray white transmission of the simulated stack, ``(N, H, W, 3)`` float32 (1 on-axis).

    Pass it as ``ray_gain=`` to :func:`lfsim.factorize` so the factorization fits
    ``gain · R`` to ``β L``.
    """
    from .ladder import simulate

    ones = np.ones((1,) + display.shape + (3,), dtype=np.float32)
    return simulate((ones, ones), eyes, display, model=model, params=params)


def compensation_study(targets, eyes, display: Display, *, beta0: float = 0.125, rank: int = 4,
                       iterations: int = 30, params=None, model: str = "tn", seed: int = 0,
                       method=None) -> dict:
    """Factorize with no, per-screen, per-pixel (paper) and model-based compensation; score each.

    Returns, per variant: ``fit_psnr_db`` (the factorization's own ideal-model fit to its β
    target: the paper's "cost" of the correction) and ``perceived_psnr_db`` (the masks seen
    through the ``model`` rung, divided by β0, against the targets: the benefit), per view, and
    their means.
    """
    from .. import factorize
    from .ladder import psnr_views, simulate

    eyes = check_eyes(eyes)
    a, b = (fit_angular_falloff() if params is None else
            fit_angular_falloff(params.stack, falloff_exponent=params.backlight.falloff_exponent))
    w = constrained(display, eyes)
    variants = {
        "none": {"beta": beta0},
        "paper-per-screen": {"beta": beta_map(display, eyes, beta0, a, b, per_pixel=False)},
        "paper-per-pixel": {"beta": beta_map(display, eyes, beta0, a, b, per_pixel=True)},
        "model-ray-gain": {"beta": beta0, "ray_gain": model_ray_gain(display, eyes, params=params, model=model)},
    }
    from dataclasses import replace

    from .ladder import StackParams

    base = StackParams() if params is None else params
    tracked = replace(base, calibration="tracked")
    variants["model-tracked-calibration"] = {"beta": beta0, "ray_gain": variants["model-ray-gain"]["ray_gain"],
                                             "_params": tracked}
    out = {"a_deg": a, "b_deg": b, "beta0": beta0, "rank": rank, "iterations": iterations, "variants": {}}
    for name, kw in variants.items():
        kw = dict(kw)
        sim_params = kw.pop("_params", base)
        extra = {} if method is None else {"method": method}
        res = factorize(targets, eyes, display, rank=rank, iterations=iterations, seed=seed, **kw, **extra)
        masks = getattr(res, "masks", res)
        ideal = simulate(masks, eyes, display, model="ideal")
        gain = kw.get("ray_gain")
        fit_r = ideal * gain if gain is not None else ideal
        fit = psnr_views(fit_r, targets, kw["beta"], w)
        seen = psnr_views(simulate(masks, eyes, display, model=model, params=sim_params), targets, beta0, w)
        out["variants"][name] = {"fit_psnr_db": fit.tolist(), "perceived_psnr_db": seen.tolist(),
                                 "fit_psnr_mean_db": float(np.mean(fit)),
                                 "perceived_psnr_mean_db": float(np.mean(seen))}
    return out
