"""``lfsim panel --out DIR``: characterization figures of the simulated TN panel, with their numbers.

Writes ``conoscope``, ``grey_levels``, ``effective_gamma`` and ``fig5`` (PNG + SVG) and
``panel.json``: contrast, white and black on a θ/azimuth grid, grey-level luminance vs
horizontal/vertical angle, effective gamma, the fitted a, b of the paper's correction, and what
an on-axis drive calibration leaves wrong off-axis.
"""

from __future__ import annotations

from ._args import parse_point_cm

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("panel", help="panel characterization figures (conoscope, grey levels, gamma, Fig. 5)",
                              description="Characterize the simulated TN panel the way display engineers do.")
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    p.add_argument("--efficiency", type=float, default=None, metavar="P",
                   help="polarization efficiency of all three polarizers (default: the model's 0.9995)")
    p.add_argument("--channel", choices=("R", "G", "B"), default="G", help="colour channel (default G)")
    p.add_argument("--eye-cm", type=parse_point_cm, default="35,15,60", metavar="X,Y,Z",
                   help="off-axis camera for Fig. 5, cm (default 35,15,60)")
    p.add_argument("--metrics", metavar="JSON", default=None,
                   help="where to write the numbers as JSON (default: DIR/panel.json; ±inf/NaN as \"inf\"/\"-inf\"/\"nan\")")
    p.add_argument("--quick", action="store_true", help="coarse grids (for tests)")
    return p


def run(args) -> int:
    from dataclasses import replace
    from pathlib import Path

    import numpy as np

    from ._args import check_outputs, write_metrics
    from ..geometry import Display
    from ..plotting.panel import plot_conoscope, plot_effective_gamma, plot_fig5, plot_grey_levels
    from ..plotting.style import save_figure
    from ..stack import LCDStack, calibration_residual
    from ..stack.panel import stack_tables
    from ..stack.characterize import (conoscope, effective_gamma, fit_panel_falloff, grey_levels_vs_angle,
                                      panel_view, make_test_card)

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file; panel writes a folder of figures")
    metrics = Path(args.metrics) if args.metrics else out / "panel.json"
    check_outputs({}, {"--metrics": metrics})
    ch = "RGB".index(args.channel)
    stack = LCDStack(levels=24, grid=21) if args.quick else LCDStack()
    if args.efficiency is not None:
        if not 0 < args.efficiency <= 1:
            raise ValueError(f"--efficiency must be in (0, 1], got {args.efficiency}")
        stack = replace(stack, rear_polarizer=replace(stack.rear_polarizer, efficiency=args.efficiency),
                        middle_polarizer=replace(stack.middle_polarizer, efficiency=args.efficiency),
                        front_polarizer=replace(stack.front_polarizer, efficiency=args.efficiency))
    eye = np.asarray(args.eye_cm)
    stack_tables(stack, progress=True)            # the TN response tables: a bar on the first run, then cached
    n_t, n_a = (9, 25) if args.quick else (33, 73)
    cono = conoscope(stack, n_theta=n_t, n_azimuth=n_a, channel=ch)
    angles = np.linspace(-80, 80, 17 if args.quick else 65)
    grey = grey_levels_vs_angle(stack, levels=9, angles_deg=angles, channel=ch)
    gam = effective_gamma(grey)
    a, b = fit_panel_falloff(stack, channel=ch)
    files = []
    fig, _ = plot_conoscope(cono)
    files += save_figure(fig, out / "conoscope")
    fig, _ = plot_grey_levels(grey)
    files += save_figure(fig, out / "grey_levels")
    fig, _ = plot_effective_gamma(gam)
    files += save_figure(fig, out / "effective_gamma")
    # Fig. 5: the whole panel at a tenth of its resolution (one panel: no parallax to preserve)
    disp = Display(width=96 if args.quick else 192, height=54 if args.quick else 108,
                   pitch_m=0.0311e-2 * (20 if args.quick else 10), spacing_m=3.3e-2, name="prototype/10")
    img = make_test_card(*disp.shape)
    on = panel_view(img, disp, [[0.0, 0.0, 0.75]], stack)
    off = panel_view(img, disp, eye[None], stack)
    cor = panel_view(img, disp, eye[None], stack, correction=(a, b))
    fig, _ = plot_fig5(on, off, cor, caption=(
        f"One simulated TN panel (59.7 × 33.6 cm, shown at {disp.width}×{disp.height}) seen on-axis from 75 cm and "
        f"from ({eye[0] * 100:g}, {eye[1] * 100:g}, {eye[2] * 100:g}) cm, before/after the paper's per-pixel "
        f"correction β ∝ exp(θ²/a² + φ²/b²), a = {a:.0f}°, b = {b:.0f}° (fitted). Brightness is restored; "
        "contrast loss and grey-level inversion are not."))
    files += save_figure(fig, out / "fig5")
    res = calibration_residual(stack, np.array([[0.0, np.sin(np.radians(x))] for x in (-30, 30)] +
                                               [[np.sin(np.radians(30)), 0.0]]), channel=ch)
    sel = slice(None, None, max(1, len(cono["theta_deg"]) // 9))
    record = {
        "model": "simulated TN LCD (rear polarizer | TN cell | middle polarizer), lfsim.stack",
        "channel": args.channel,
        "on_axis_contrast": float(cono["contrast"][0, 0]),
        "conoscope": {"theta_deg": cono["theta_deg"][sel].tolist(), "azimuth_deg": cono["azimuth_deg"][::3].tolist(),
                      "contrast": cono["contrast"][::3, sel].tolist(), "white": cono["white"][::3, sel].tolist(),
                      "black": cono["black"][::3, sel].tolist()},
        "grey_levels": {"grey": grey["grey"].tolist(), "gamma": grey["gamma"], "angles_deg": angles.tolist(),
                        "horizontal": grey["horizontal"].tolist(), "vertical": grey["vertical"].tolist()},
        "effective_gamma": {"angles_deg": angles.tolist(), "horizontal": np.nan_to_num(gam["horizontal"]).tolist(),
                            "vertical": np.nan_to_num(gam["vertical"]).tolist()},
        "paper_correction_ab_deg": [a, b],
        "on_axis_calibration_residual": {"directions": ["30° down", "30° up", "30° right"],
                                         "intended": res["intended"].tolist(), "seen": res["seen"].tolist(),
                                         "max_abs_error": res["max_abs_error"].tolist(),
                                         "inverted": res["inverted"].tolist()},
        "contrast_at_30deg": {"up": float(np.interp(90, cono["azimuth_deg"], np.array([np.interp(30, cono["theta_deg"], r) for r in cono["contrast"]]))),
                              "down": float(np.interp(270, cono["azimuth_deg"], np.array([np.interp(30, cono["theta_deg"], r) for r in cono["contrast"]]))),
                              "right": float(np.interp(30, cono["theta_deg"], cono["contrast"][0]))},
    }
    write_metrics(metrics, record)
    for f in files + [metrics]:
        print(f)
    return 0
