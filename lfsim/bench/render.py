"""Benchmark section ``render``: time per view and achieved noise for each scene.

For each scene (glasses, fairy, forest) it renders the two eyes of a viewer at 75 cm on a
960×540 window of the prototype panel (``--quick``: 240×135) with the settings the renderer
chooses (integrator from the scene content, adaptive sampling to the default noise target), no
cache (the ceiling is 256 spp instead of the default 1024 to bound the time; the achieved noise
is reported either way). Side by side, in the same run, it renders the same views with the "model everything"
alternative (path tracing, max_depth 12) at the same sample count, and prints the time and noise
ratios: what choosing the integrator from the scene content saves.
"""

from __future__ import annotations

import time

__all__ = ["run", "SCENES"]

SCENES = ("glasses", "fairy", "forest")


def _render(name, eyes, display, **kw):
    from ..render import render_views

    t0 = time.perf_counter()
    _, info = render_views(name, eyes, display, cache=False, return_info=True, **kw)
    dt = time.perf_counter() - t0
    return info, dt


def run(quick: bool) -> dict:
    from ..geometry import Display, eyes_from_head
    from ..render import DEFAULT_NOISE_TARGET_DB, select_variant

    variant = select_variant("llvm_ad_rgb")
    w, h = (240, 135) if quick else (960, 540)
    max_spp = 64 if quick else 256          # 256: glass at 960x540 is minutes per view on a CPU
    display = Display.prototype().crop(w, h)
    eyes = eyes_from_head([0.0, 0.0, 0.75])
    # warm-up (kernel compilation) so the first scene is not charged for it
    _render("plane", eyes[:1], display.crop(32, 24), spp=2)
    rows = []
    print(f"render: {w}x{h}, 2 eyes at 75 cm, noise target {DEFAULT_NOISE_TARGET_DB} dB, "
          f"max spp {max_spp}, variant {variant}")
    print(f"{'scene':8s} {'integrator':18s} {'spp':>5s} {'noise dB':>8s} {'s/view':>7s} | "
          f"{'path12 s/view':>13s} {'noise dB':>8s} {'time ratio':>10s}")
    for name in SCENES:
        info, dt = _render(name, eyes, display, max_spp=max_spp)
        spp = max(info.spp)
        per_view = dt / len(eyes)
        row = {"scene": name, "width": w, "height": h, "views": len(eyes),
               "integrator": info.settings.integrator, "max_depth": info.settings.max_depth,
               "reason": info.settings.reason, "spp": info.spp,
               "noise_psnr_db": [v["noise_psnr_db"] for v in info.views],
               "time_per_view_s": round(per_view, 3)}
        if info.settings.integrator == "direct":
            alt, dt_alt = _render(name, eyes, display, spp=spp, integrator="path", max_depth=12)
            row["path12"] = {"spp": spp, "time_per_view_s": round(dt_alt / len(eyes), 3),
                             "noise_psnr_db": [v["noise_psnr_db"] for v in alt.views]}
            row["path12_time_ratio"] = round(dt_alt / dt, 2)
            alt_txt = (f"{dt_alt / len(eyes):13.2f} {alt.noise_psnr_db:8.1f} "
                       f"{dt_alt / dt:9.2f}x")
        else:
            alt_txt = f"{'(chosen)':>13s} {'':8s} {'':>10s}"
        rows.append(row)
        label = info.settings.integrator + ("" if info.settings.max_depth is None else f" d{info.settings.max_depth}")
        print(f"{name:8s} {label:18s} {spp:5d} {info.noise_psnr_db:8.1f} {per_view:7.2f} | {alt_txt}", flush=True)
    return {"section": "render", "variant": variant, "noise_target_db": DEFAULT_NOISE_TARGET_DB,
            "max_spp": max_spp, "scenes": rows}
