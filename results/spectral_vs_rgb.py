"""The spectral rung against the 3-wavelength one, per viewing angle (issue 11, item 6).

``PYTHONPATH=. python results/spectral_vs_rgb.py`` writes results/spectral_vs_rgb.{csv,json,png}.

Uniform patches (greys and colours, target linear sRGB v, masks front = rear = √v, on-axis drive
calibration of the prototype stack) seen along directions 0–60° horizontally (+ right) and
vertically (+ above, − below the panel). The stack is evaluated directly
(:meth:`lfsim.stack.LCDStack.evaluate`, no table interpolation) at the drive codes, both rungs
with the backlight's cos θ falloff. Per patch and angle:

* ``spectral``: :func:`lfsim.stack.spectral.patch_rgb` (default :class:`SpectralModel`: LED-B5,
  Gaussian filters, 400–700 nm / 10 nm), linear sRGB, on-axis white = 1;
* ``rgb3``: the 3-wavelength rung (610/550/465 nm), each channel's transmittance over its
  on-axis white;
* ``rgb3_primaries``: rgb3 taken through the display's on-axis primaries (spectral, XYZ) to sRGB
  (what the cheap rung gives once the panel's primaries are known).

Each rung uses its own on-axis calibration (the spectral rung: each channel's integrated
luminance, ``SpectralModel.calibration="spectral"``; rgb3: its one wavelength); the
``same_levels`` column drives the spectral rung with rgb3's levels (optics only).

ΔE 2000 (:func:`lfsim.metrics.delta_e2000_map`, display white L* = 100) and PSNR
(:func:`lfsim.metrics.psnr`) of rgb3 and rgb3_primaries against spectral; plus the E7
dispersion's effect (spectral E7 vs spectral default), the 5 nm grid's effect, and the white
point xy per angle (:func:`lfsim.stack.spectral.white_point_xy`).
"""

from __future__ import annotations

import csv
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import lfsim  # noqa: F401  (before numpy/drjit users)
import numpy as np

from lfsim.metrics import psnr
from lfsim.metrics.color_difference import delta_e2000_map
from lfsim.stack import LCDStack, stack_tables
from lfsim.stack.panel import dot4
from lfsim.stack.panel_calibration import drive_levels, on_axis_responses
from lfsim.stack.spectral import (SpectralModel, calibrated_levels, display_primaries, patch_rgb, white_point_xy,
                                  xyz_to_rgb)

OUT = Path(__file__).resolve().parent
ANGLES = (0.0, 15.0, 30.0, 45.0, 60.0)
DIRECTIONS = (("horizontal", 1.0), ("vertical-above", 1.0), ("vertical-below", -1.0))
PATCHES = {
    "grey 0.05": (0.05, 0.05, 0.05), "grey 0.2": (0.2, 0.2, 0.2), "grey 0.5": (0.5, 0.5, 0.5),
    "white": (1.0, 1.0, 1.0), "red": (1.0, 0.0, 0.0), "green": (0.0, 1.0, 0.0), "blue": (0.0, 0.0, 1.0),
    "cyan": (0.0, 1.0, 1.0), "magenta": (1.0, 0.0, 1.0), "yellow": (1.0, 1.0, 0.0),
    "skin": (0.6, 0.4, 0.3), "sky": (0.3, 0.5, 0.8),
}


def rgb3(stack, fcodes, rcodes, wf, wr, kx, ky):
    """3-wavelength rung: per channel T(λ_c; codes)/T(λ_c; white codes on-axis), ``(P, D, 3)``."""
    codes, inv = np.unique(np.concatenate([fcodes.ravel(), rcodes.ravel(), wf, wr]), return_inverse=True)
    n = fcodes.size
    fi, ri = inv[:n].reshape(fcodes.shape), inv[n:2 * n].reshape(rcodes.shape)
    wfi, wri = inv[2 * n:2 * n + 3], inv[2 * n + 3:]
    rear, front = stack.evaluate(codes, np.concatenate([[0.0], kx]), np.concatenate([[0.0], ky]))  # (3, L, D, 4)
    out = np.empty(fcodes.shape[:1] + (kx.size, 3))
    for c in range(3):
        white = dot4(front[c, wfi[c], 0], rear[c, wri[c], 0])
        out[..., c] = dot4(front[c, fi[:, c], 1:], rear[c, ri[:, c], 1:]) / white
    return out


def main() -> int:
    t0 = time.perf_counter()
    stack = LCDStack()
    K = 256
    c0 = on_axis_responses(stack_tables(stack), 8)
    target = np.array(list(PATCHES.values()))
    m = np.sqrt(target).astype(np.float32)
    lf = drive_levels(m[None], c0["front"])[0]
    lr = drive_levels(m[None], c0["rear"])[0]
    one = np.ones((1, 3), dtype=np.float32)
    wf, wr = drive_levels(one, c0["front"])[0], drive_levels(one, c0["rear"])[0]
    fcodes, rcodes = lf / (K - 1), lr / (K - 1)
    wcodes = (wf / (K - 1), wr / (K - 1))
    model = SpectralModel()                                    # calibration="spectral": its own photometer LUT
    same = replace(model, calibration="3-wavelength")
    e7 = replace(model, dispersion="E7")
    sf, sr = calibrated_levels(stack, model, m[None], m[None])
    sf, sr = sf[0] / (K - 1), sr[0] / (K - 1)
    swf, swr = calibrated_levels(stack, model, one, one)
    swcodes = (swf[0] / (K - 1), swr[0] / (K - 1))
    ef, er = calibrated_levels(stack, e7, m[None], m[None])
    ewf, ewr = calibrated_levels(stack, e7, one, one)
    white, prim = display_primaries(stack, model, swcodes)
    rows, per_dir = [], {}
    for dname, sign in DIRECTIONS:
        s = sign * np.sin(np.radians(ANGLES))
        kx, ky = (s, np.zeros_like(s)) if dname == "horizontal" else (np.zeros_like(s), s)
        fall = np.cos(np.radians(ANGLES))[None, :, None]                    # backlight cos^1 falloff
        spec = patch_rgb(stack, model, sf, sr, kx, ky, white_codes=swcodes) * fall
        spec_same = patch_rgb(stack, same, fcodes, rcodes, kx, ky, white_codes=wcodes) * fall
        spec_e7 = patch_rgb(stack, e7, ef[0] / (K - 1), er[0] / (K - 1), kx, ky,
                            white_codes=(ewf[0] / (K - 1), ewr[0] / (K - 1))) * fall
        cheap = rgb3(stack, fcodes, rcodes, *wcodes, kx, ky) * fall
        xyz_cheap = np.einsum("ck,pdc->pdk", prim, cheap)                  # through the display primaries
        cheap_p = xyz_to_rgb(xyz_cheap, white, prim, "srgb")
        xy = white_point_xy(sign * np.asarray(ANGLES), direction="horizontal" if dname == "horizontal"
                            else "vertical", stack=stack, model=model)
        de = {k: delta_e2000_map(v[None], ref[None])[0][0] for k, v, ref in
              (("as_srgb", cheap, spec), ("primaries", cheap_p, spec), ("same_levels", cheap_p, spec_same),
               ("e7", spec_e7, spec))}                                                      # (P, D)
        de_t = delta_e2000_map(spec[None], np.broadcast_to(target[:, None], spec.shape)[None])[0][0]
        per_dir[dname] = {"spectral": spec, "rgb3": cheap}
        for j, a in enumerate(ANGLES):
            rec = {"direction": dname, "angle_deg": a, "white_x": float(xy[j, 0]), "white_y": float(xy[j, 1])}
            for k in ("as_srgb", "primaries", "same_levels", "e7"):
                rec[f"de2000_{k}_mean"] = float(de[k][:, j].mean())
                rec[f"de2000_{k}_max"] = float(de[k][:, j].max())
                rec[f"de2000_{k}_worst"] = list(PATCHES)[int(np.argmax(de[k][:, j]))]
            rec["de2000_spectral_vs_target_mean"] = float(de_t[:, j].mean())
            rec["psnr_as_srgb_db"] = psnr(cheap[None, :, j:j + 1], spec[None, :, j:j + 1])
            rec["psnr_primaries_db"] = psnr(cheap_p[None, :, j:j + 1], spec[None, :, j:j + 1])
            rows.append(rec)
    # the integration grid: white xy on 5 nm vs 10 nm
    fine = replace(model, wavelengths_nm=tuple(float(w) for w in range(400, 701, 5)))
    grid_effect = {d: float(np.abs(white_point_xy([0.0, 45.0], direction=d, model=fine)
                                   - white_point_xy([0.0, 45.0], direction=d, model=model)).max())
                   for d in ("horizontal", "vertical")}
    wide = replace(model, wavelengths_nm=tuple(float(w) for w in range(380, 781, 10)))
    range_effect = float(np.abs(white_point_xy([0.0, 45.0], model=wide) - white_point_xy([0.0, 45.0], model=model)).max())
    with open(OUT / "spectral_vs_rgb.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in r.items()})
    rec = {"what": __doc__.split("\n\n")[0], "patches": PATCHES, "angles_deg": ANGLES,
           "spectral_model": {"wavelengths_nm": [model.grid[0], model.grid[-1], 10.0], "backlight": model.backlight,
                              "filters_peak_fwhm_T": model.filters, "filter_passes": model.filter_passes},
           "on_axis_white_xy": [float(v) for v in white[:2] / white.sum()],
           "primaries_xy": [[float(v) for v in p[:2] / p.sum()] for p in prim],
           "grid_5nm_vs_10nm_max_dxy": grid_effect, "range_380_780_vs_400_700_max_dxy": range_effect,
           "rows": rows, "seconds": time.perf_counter() - t0}
    from lfsim._files import atomic_write_json

    atomic_write_json(OUT / "spectral_vs_rgb.json", rec)
    _plot(rows)
    print(json.dumps({k: rec[k] for k in ("on_axis_white_xy", "primaries_xy", "grid_5nm_vs_10nm_max_dxy",
                                          "range_380_780_vs_400_700_max_dxy", "seconds")}, indent=1))
    for r in rows:
        print(f"{r['direction']:15s} {r['angle_deg']:4.0f}°  ΔE(as sRGB) {r['de2000_as_srgb_mean']:5.2f}/"
              f"{r['de2000_as_srgb_max']:5.2f}  ΔE(primaries) {r['de2000_primaries_mean']:5.2f}/"
              f"{r['de2000_primaries_max']:5.2f} ({r['de2000_primaries_worst']})  ΔE(same lv) {r['de2000_same_levels_mean']:5.2f}/"
              f"{r['de2000_same_levels_max']:5.2f}  ΔE(E7) {r['de2000_e7_mean']:5.2f}/"
              f"{r['de2000_e7_max']:5.2f}  PSNR {r['psnr_as_srgb_db']:5.1f}/{r['psnr_primaries_db']:5.1f} dB  "
              f"white xy ({r['white_x']:.4f}, {r['white_y']:.4f})")
    return 0


def _plot(rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
    for dname, ls in (("horizontal", "-"), ("vertical-above", "--"), ("vertical-below", ":")):
        r = [x for x in rows if x["direction"] == dname]
        a = [x["angle_deg"] for x in r]
        ax[0].plot(a, [x["de2000_primaries_mean"] for x in r], "C0" + ls, label=f"{dname}, mean")
        ax[0].plot(a, [x["de2000_primaries_max"] for x in r], "C3" + ls, label=f"{dname}, max")
        ax[1].plot(a, [x["de2000_as_srgb_mean"] for x in r], "C0" + ls, label=f"{dname}, mean")
        ax[1].plot(a, [x["de2000_as_srgb_max"] for x in r], "C3" + ls, label=f"{dname}, max")
        ax[2].plot([x["white_x"] for x in r], [x["white_y"] for x in r], "k" + ls + "o", ms=3, label=dname)
    for axi, t in ((ax[0], "ΔE2000: 3-λ rung with the panel's primaries"),
                   (ax[1], "ΔE2000: 3-λ rung taken as sRGB")):
        axi.axhline(2.0, color="grey", lw=0.8)
        axi.set_xlabel("viewing angle (deg)")
        axi.set_title(t, fontsize=9)
    ax[0].set_ylabel("ΔE2000 vs spectral rung")
    ax[0].legend(fontsize=6)
    ax[2].set_xlabel("CIE x")
    ax[2].set_ylabel("CIE y")
    ax[2].set_title("white point 0–60° (spectral rung)", fontsize=9)
    ax[2].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(OUT / "spectral_vs_rgb.png", dpi=90)


if __name__ == "__main__":
    sys.exit(main())
