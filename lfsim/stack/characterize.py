"""Panel characterization data, as display engineers read it (figures: ``lfsim.plotting.panel``).

* :func:`conoscope`: white, black and contrast of one LCD over the viewing hemisphere
  (polar angle θ from the normal, azimuth ψ from +x toward +y).
* :func:`grey_levels_vs_angle`: luminance of a gamma-2.2 grey scale (calibrated on-axis) vs
  horizontal and vertical viewing angle, normalised to the on-axis white; crossings are
  grey-level inversion.
* :func:`effective_gamma`: the exponent of a power law fitted to that grey scale at each angle.
* :func:`panel_view`: one panel showing an image, seen from an eye point, with or without the
  paper's angle-dependent brightness correction (paper Fig. 5).

"One LCD" is the rear panel between its polarizers (rear | cell | middle), the complete
monitor panel. Pure numpy; no matplotlib.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import Display, check_eyes
from .panel import LCDStack, stack_tables

__all__ = ["conoscope", "grey_levels_vs_angle", "effective_gamma", "panel_view", "fit_panel_falloff",
           "gamma_drive_codes", "make_test_card"]


def _single(tab, codes, kx, ky, channel):
    """Single-panel transmittance for codes (...) toward (kx, ky) (...): same shape."""
    taps = tab.direction_taps(kx, ky)
    r = tab.lookup("rear", channel, codes, taps)
    return (r[..., 0] + r[..., 1]).astype(np.float64)


def gamma_drive_codes(stack: LCDStack | None = None, levels: int = 9, gamma: float = 2.2, *, channel: int = 1):
    """Drive codes of ``levels`` grey levels ``g`` with on-axis transmittance ``g^gamma`` (relative)."""
    tab = stack_tables(stack)
    codes = np.linspace(0.0, 1.0, 1025)
    t = _single(tab, codes, np.zeros_like(codes), np.zeros_like(codes), channel)
    env = np.maximum.accumulate(t / t.max())
    g = np.linspace(0.0, 1.0, levels)
    return g, np.interp(g ** gamma, env, codes)


def conoscope(stack: LCDStack | None = None, *, theta_max_deg: float = 80.0, n_theta: int = 33, n_azimuth: int = 73,
              channel: int = 1) -> dict:
    """White, black and contrast of one LCD over (azimuth, polar angle).

    Returns
    -------
    dict: ``theta_deg (nθ,)``, ``azimuth_deg (nψ,)``, ``white``, ``black``, ``contrast`` (nψ, nθ)
    (white/black relative to the unpolarized backlight).
    """
    if not (0 < theta_max_deg <= 80):
        raise ValueError(f"theta_max_deg must be in (0, 80], got {theta_max_deg}")
    tab = stack_tables(stack)
    th = np.radians(np.linspace(0.0, theta_max_deg, n_theta))
    ps = np.radians(np.linspace(0.0, 360.0, n_azimuth))
    P, TH = np.meshgrid(ps, th, indexing="ij")
    kx, ky = np.sin(TH) * np.cos(P), np.sin(TH) * np.sin(P)
    c_white = tab.codes[np.argmax(_single(tab, tab.codes, 0 * tab.codes, 0 * tab.codes, channel))]
    white = _single(tab, np.full(kx.shape, c_white), kx, ky, channel)
    black = _single(tab, np.zeros(kx.shape), kx, ky, channel)
    return {"theta_deg": np.degrees(th), "azimuth_deg": np.degrees(ps), "white": white, "black": black,
            "contrast": white / np.maximum(black, 1e-12), "channel": "RGB"[channel]}


def grey_levels_vs_angle(stack: LCDStack | None = None, *, levels: int = 9, gamma: float = 2.2,
                         angles_deg=None, channel: int = 1) -> dict:
    """Luminance of a gamma-calibrated grey scale vs horizontal and vertical angle.

    Returns
    -------
    dict: ``grey (levels,)``, ``angles_deg (A,)``, ``horizontal``, ``vertical`` (levels, A): relative
    to the on-axis white; ``horizontal`` is the xz plane (+ toward +x), ``vertical`` the yz plane
    (+ = viewer above the panel).
    """
    tab = stack_tables(stack)
    a = np.linspace(-80.0, 80.0, 65) if angles_deg is None else np.asarray(angles_deg, dtype=np.float64)
    if np.any(np.abs(a) > 80):
        raise ValueError("angles_deg must lie within ±80°")
    g, codes = gamma_drive_codes(stack, levels, gamma, channel=channel)
    s = np.sin(np.radians(a))
    C, S = np.meshgrid(codes, s, indexing="ij")
    hor = _single(tab, C, S, 0 * S, channel)
    ver = _single(tab, C, 0 * S, S, channel)
    white0 = _single(tab, codes[-1:], np.zeros(1), np.zeros(1), channel)[0]
    return {"grey": g, "codes": codes, "angles_deg": a, "horizontal": hor / white0, "vertical": ver / white0,
            "gamma": gamma, "channel": "RGB"[channel]}


def effective_gamma(data: dict) -> dict:
    """Power-law exponent of the grey scale at each angle (from :func:`grey_levels_vs_angle`).

    Least-squares slope of ``log(L_g / L_white)`` vs ``log g`` over the grey levels strictly between
    black and white at which the normalised luminance is positive; NaN where it is not defined.
    """
    g = data["grey"]
    sel = (g > 0) & (g < 1)
    out = {"angles_deg": data["angles_deg"]}
    for key in ("horizontal", "vertical"):
        L = data[key] / data[key][-1:]
        y = np.log(np.maximum(L[sel], 1e-9))
        x = np.log(g[sel])[:, None]
        out[key] = np.sum(x * y, axis=0) / np.sum(x * x)
    return out


def fit_panel_falloff(stack: LCDStack | None = None, *, h_max_deg: float = 40.0, v_max_deg: float = 30.0,
                      falloff_exponent: float = 1.0, channel: int = 1) -> tuple[float, float]:
    """Paper §4.2.3 constants a, b (degrees) fitted to one panel's white (with backlight cos^m)."""
    tab = stack_tables(stack)
    th, ph = np.meshgrid(np.linspace(-h_max_deg, h_max_deg, 17), np.linspace(-v_max_deg, v_max_deg, 13))
    d = np.stack([np.tan(np.radians(th)), np.tan(np.radians(ph)), np.ones_like(th)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    c_white = tab.codes[-1]
    w = _single(tab, np.full(th.shape, c_white), d[..., 0], d[..., 1], channel) * d[..., 2] ** falloff_exponent
    w0 = _single(tab, np.array([c_white]), np.zeros(1), np.zeros(1), channel)[0]
    y = -np.log(np.maximum(w / w0, 1e-6)).ravel()
    A = np.stack([th.ravel() ** 2, ph.ravel() ** 2], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return tuple(math.sqrt(1.0 / max(float(c), 1e-12)) for c in coef)


def make_test_card(height: int, width: int) -> np.ndarray:
    """A synthetic linear-RGB test card ``(H, W, 3)`` float32: colour field, grey ramp, discs."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    u, v = x / max(width - 1, 1), y / max(height - 1, 1)
    img = np.stack([0.15 + 0.7 * u, 0.2 + 0.6 * (1 - v), 0.25 + 0.5 * np.abs(np.sin(3 * u + 2 * v))], -1)
    band = (v > 0.72) & (v < 0.9)
    img[band] = np.floor(u[band] * 9)[..., None] / 8.0                   # 9-step grey ramp
    for cx, cy, col in ((0.25, 0.35, (0.9, 0.1, 0.1)), (0.5, 0.35, (0.1, 0.8, 0.2)), (0.75, 0.35, (0.1, 0.2, 0.9))):
        d = (u - cx) ** 2 * (width / height) ** 2 + (v - cy) ** 2
        img[d < 0.012] = col
    return np.clip(img, 0, 1).astype(np.float32) ** 2.2


def panel_view(image, display: Display, eye, stack: LCDStack | None = None, *, correction=None,
               falloff_exponent: float = 1.0) -> np.ndarray:
    """One panel showing ``image`` (linear transmittances), seen from ``eye``: ``(H, W, 3)``.

    Drive codes come from the on-axis calibration of each channel. ``correction = (a_deg, b_deg)``
    applies the paper's per-pixel brightness correction ``m' = β0 · exp(θ²/a² + φ²/b²) · m`` with
    β0 chosen so that ``m' ≤ 1`` over the image. The result is relative to the on-axis white.
    """
    e = check_eyes(eye)[0]
    img = np.asarray(image, dtype=np.float64)
    if img.shape != display.shape + (3,):
        raise ValueError(f"image is {img.shape}, expected {display.shape + (3,)} for the display")
    tab = stack_tables(stack)
    c = display.pixel_centers()
    d = e[None, None, :] - c
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    if correction is not None:
        a, b = correction
        th = np.degrees(np.arctan2(e[0] - c[..., 0], e[2]))
        ph = np.degrees(np.arctan2(e[1] - c[..., 1], e[2]))
        boost = np.exp((th / a) ** 2 + (ph / b) ** 2)
        img = img * (boost / boost.max())[..., None]
    out = np.empty(img.shape, dtype=np.float32)
    codes = np.linspace(0.0, 1.0, 1025)
    for ch in range(3):
        t0 = _single(tab, codes, 0 * codes, 0 * codes, ch)
        env = np.maximum.accumulate(t0 / t0.max())
        code = np.interp(img[..., ch], env, codes)
        out[..., ch] = _single(tab, code, d[..., 0], d[..., 1], ch) * d[..., 2] ** falloff_exponent / t0.max()
    return out
