"""Paper Fig. 5: one simulated TN panel seen on-axis, off-axis, and off-axis after the paper's
per-pixel angle-dependent correction, with the luminance and colour error of each view
(``figure = "panel"``). No sweep: the three views are computed directly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Experiment, Section
from ._common import sweep_of

#: The off-axis eye (cm) when ``[viewer] head_cm`` is not set.
DEFAULT_EYE_CM = (35.0, 15.0, 60.0)
#: The on-axis eye (cm).
ON_AXIS_CM = (0.0, 0.0, 75.0)
#: Rec. 709 luminance weights.
_Y = np.array([0.2126, 0.7152, 0.0722])
VIEWS = ("on-axis", "off-axis", "off-axis corrected")


@dataclass(frozen=True)
class Sweep(Section):
    """``[sweep]``: the sampling (W, H) of the whole 59.7 × 33.6 cm panel."""

    resolution: tuple = (192, 108)


def _eye_cm(exp: Experiment) -> tuple:
    h = exp.viewer.head_cm
    return tuple(h) if h is not None else DEFAULT_EYE_CM


def cases(exp: Experiment) -> list[dict]:
    """None: the panel views are computed in :func:`compute`."""
    return []


def compute(exp: Experiment) -> list[dict]:
    """The three views ``{"view", "image", "a_deg", "b_deg"}`` (images ``(H, W, 3)`` linear)."""
    from ...geometry import Display
    from ...stack import LCDStack
    from ...stack.characterize import fit_panel_falloff, make_test_card, panel_view

    w, h = sweep_of(Sweep, exp).resolution
    stack = LCDStack(levels=24, grid=21) if exp.quick else LCDStack()
    # a single panel shows no parallax, so the whole 59.7 × 33.6 cm panel is sampled coarsely
    pitch = 0.0311e-2 * 1920 / int(w)
    disp = Display(width=int(w), height=int(h), pitch_m=pitch, spacing_m=3.3e-2, name=f"prototype/{1920 // int(w)}")
    img = make_test_card(*disp.shape)
    a, b = fit_panel_falloff(stack)
    eye = np.asarray(_eye_cm(exp), float) / 100.0
    on = panel_view(img, disp, [[0.0, 0.0, 0.75]], stack)
    off = panel_view(img, disp, eye[None], stack)
    cor = panel_view(img, disp, eye[None], stack, correction=(a, b))
    return [{"view": n, "image": v, "a_deg": a, "b_deg": b} for n, v in zip(VIEWS, (on, off, cor))]


def rows(exp: Experiment, results: list[dict]) -> list[dict]:
    on = results[0]["image"]
    out = []
    for x in results:
        v = x["image"]
        # relative luminance (Rec. 709) vs. the on-axis view, and the error of the normalised image
        Y, Y0 = v @ _Y, on @ _Y
        norm = v / max(float(np.mean(v)), 1e-12) * float(np.mean(on))
        eye = ON_AXIS_CM if x["view"] == "on-axis" else _eye_cm(exp)
        out.append({"view": x["view"], "eye_cm": ",".join(f"{c:g}" for c in eye),
                    "mean_luminance_rel": float(np.mean(Y) / np.mean(Y0)),
                    "luminance_nonuniformity": float(np.std(Y / np.maximum(Y0, 1e-9)) / max(np.mean(Y / np.maximum(Y0, 1e-9)), 1e-12)),
                    "rms_error_vs_on_axis_after_brightness_match": float(np.sqrt(np.mean((norm - on) ** 2))),
                    "correction_a_deg": x["a_deg"], "correction_b_deg": x["b_deg"]})
    return out


def plot(exp: Experiment, rows: list[dict], results: list[dict]):
    from ...plotting.panel import plot_fig5

    fig, _ = plot_fig5(*(x["image"] for x in results))
    return fig


def caption(exp: Experiment, rows: list[dict], results: list[dict]) -> str:
    w, h = sweep_of(Sweep, exp).resolution
    e = _eye_cm(exp)
    a, b = results[0]["a_deg"], results[0]["b_deg"]
    extra = (f"One simulated TN panel (lfsim.stack), the whole 59.7 × 33.6 cm panel sampled at {w}×{h} (a single panel "
             f"has no inter-layer parallax, so coarse sampling is harmless here, unlike the dual-layer figures), seen "
             f"on-axis from 75 cm and from ({e[0]:g}, {e[1]:g}, {e[2]:g}) cm, before/after the paper's "
             f"per-pixel correction β ∝ exp(θ²/a² + φ²/b²), a = {a:.0f}°, b = {b:.0f}° (fitted to the simulated panel). "
             f"{correction_effect(rows)}")
    return (exp.caption + " " + extra).strip()


def correction_effect(rows: list[dict]) -> str:
    """What the CSV shows the correction does (off-axis before vs. after), in words and numbers.

    Non-uniformity = std/mean of the luminance ratio to the on-axis view (Rec. 709 Y); rms error
    = of the brightness-matched image against the on-axis view (linear RGB).
    """
    by = {r["view"]: r for r in rows}
    off, cor = by.get("off-axis"), by.get("off-axis corrected")
    if off is None or cor is None:
        return ""

    def change(key):
        a, b = off[key], cor[key]
        return f"{'falls' if b < a else 'rises' if b > a else 'stays'} from {a:.3g} to {b:.3g}"

    verdict = ("so the correction evens out the off-axis brightness" if
               cor["luminance_nonuniformity"] < off["luminance_nonuniformity"] and
               cor["rms_error_vs_on_axis_after_brightness_match"] < off["rms_error_vs_on_axis_after_brightness_match"]
               else "so on this simulated panel the correction does not even out the off-axis brightness")
    return (f"Measured (CSV): with the correction the mean luminance relative to on-axis {change('mean_luminance_rel')}, "
            f"the luminance non-uniformity (std/mean of the ratio to on-axis) {change('luminance_nonuniformity')} and the "
            f"rms error against the on-axis view after brightness matching "
            f"{change('rms_error_vs_on_axis_after_brightness_match')}, {verdict}.")
