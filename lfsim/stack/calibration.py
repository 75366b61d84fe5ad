"""Drive calibration from the simulated panel: invert the response so a mask value produces the
intended transmittance, and measure what remains wrong off-axis.

A TN panel's response (transmittance vs drive code) depends on the viewing direction; a
calibration can only be exact for one direction (or a compromise over several). On-axis it is
monotone; off-axis vertically it inverts (grey-level inversion), which no per-panel look-up
table can undo: :class:`lfsim.drive_levels.DriveCalibration` rejects non-monotone responses, so a
direction-averaged response is replaced by its monotone envelope (and named so).
"""

from __future__ import annotations

import numpy as np

from ..drive_levels import DriveCalibration
from ..geometry import check_eyes
from .panel import LCDStack, dot4, stack_tables

__all__ = ["drive_calibration", "layer_response", "eye_directions", "calibration_residual"]

_LAYERS = ("rear", "front")


def eye_directions(eyes, point=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Air direction cosines ``(M, 2)`` of the rays from display ``point`` (metres) to ``eyes``."""
    e = check_eyes(eyes)
    d = e - np.asarray(point, dtype=np.float64)[None, :]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d[:, :2]


def layer_response(stack: LCDStack | None, codes, directions=None, *, layer: str = "rear", channel: int = 1):
    """Absolute transmittance of one layer vs drive code, ``(D, K)`` float64.

    ``rear``: the rear LCD between the rear and middle polarizers (unpolarized input).
    ``front``: the whole stack with the rear layer at white (the front layer's modulation).

    Parameters
    ----------
    codes : (K,) float
        Drive codes in [0, 1].
    directions : (D, 2) float, optional
        Air direction cosines; default: normal incidence only.
    """
    if layer not in _LAYERS:
        raise ValueError(f"layer must be 'rear' or 'front', got {layer!r}")
    if channel not in (0, 1, 2):
        raise ValueError(f"channel must be 0, 1 or 2 (R, G, B), got {channel!r}")
    tab = stack_tables(stack)
    d = np.zeros((1, 2)) if directions is None else np.atleast_2d(np.asarray(directions, dtype=np.float64))
    if d.ndim != 2 or d.shape[1] != 2 or np.any(np.sum(d * d, axis=1) >= 1):
        raise ValueError(f"directions must be (D, 2) direction cosines with kx² + ky² < 1, got shape {d.shape}")
    codes = np.asarray(codes, dtype=np.float64)
    D, K = d.shape[0], codes.size
    cc = np.broadcast_to(codes[None, :], (D, K))
    taps = tab.direction_taps(np.repeat(d[:, :1], K, 1), np.repeat(d[:, 1:], K, 1))
    rear = tab.lookup("rear", channel, cc, taps).astype(np.float64)
    if layer == "rear":
        return rear[..., 0] + rear[..., 1]
    white = tab.lookup("rear", channel, np.ones((D, K)), taps).astype(np.float64)
    return dot4(tab.lookup("front", channel, cc, taps).astype(np.float64), white)


def drive_calibration(stack: LCDStack | None = None, *, layer: str = "rear", directions=None, channel: int = 1,
                      bit_depth: int = 8) -> DriveCalibration:
    """A :class:`DriveCalibration` that inverts the simulated panel's response.

    Parameters
    ----------
    stack : LCDStack, optional
        The simulated stack (default: the prototype).
    layer : {"rear", "front"}
    directions : (D, 2) float, optional
        Air direction cosines to calibrate for (e.g. :func:`eye_directions` of the tracked eyes);
        the response is averaged over them. Default: on-axis.
    channel : int
        Colour channel (0, 1, 2 = R, G, B).
    bit_depth : int
        Bits of the panel input (2^bit_depth levels).
    """
    if int(bit_depth) != bit_depth or not (1 <= bit_depth <= 16):
        raise ValueError(f"bit_depth must be an integer in [1, 16], got {bit_depth!r}")
    codes = np.linspace(0.0, 1.0, 2 ** int(bit_depth))
    r = layer_response(stack, codes, directions, layer=layer, channel=channel).mean(axis=0)
    env = np.maximum.accumulate(r)
    where = "on-axis" if directions is None else f"{np.atleast_2d(directions).shape[0]} direction(s)"
    name = f"tn {layer} {'RGB'[channel]} {where}"
    if np.any(env > r * (1 + 1e-9) + 1e-12):
        name += " (monotone envelope: grey-level inversion)"
    return DriveCalibration(env, int(bit_depth), name)


def calibration_residual(stack: LCDStack | None, directions, *, layer: str = "rear", channel: int = 1,
                         levels: int = 9) -> dict:
    """What an on-axis calibration leaves wrong off-axis.

    The intended transmittances ``m = 0, 1/(levels−1), …, 1`` are driven with the on-axis
    calibration; the result is the transmittance seen from each direction, normalised by that
    direction's white.

    Returns
    -------
    dict with ``intended`` (levels,), ``seen`` (D, levels), ``max_abs_error`` (D,),
    ``inverted`` (D,) bool (the seen grey scale is not monotone).
    """
    cal = drive_calibration(stack, layer=layer, channel=channel, bit_depth=10)
    m = np.linspace(0.0, 1.0, levels)
    lv = cal.drive_levels(m).astype(np.float64) / cal.max_level
    seen = layer_response(stack, lv, directions, layer=layer, channel=channel)
    seen = seen / seen[:, -1:]
    return {"intended": m, "seen": seen, "max_abs_error": np.abs(seen - m[None, :]).max(axis=1),
            "inverted": np.any(np.diff(seen, axis=1) < -1e-6, axis=1)}
