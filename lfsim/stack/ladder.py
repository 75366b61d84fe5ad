"""The model ladder: one API, four rungs of physical fidelity.

=============  =======================================================================  ==========
rung           what it models                                                            cost
=============  =======================================================================  ==========
``ideal``      the multiplicative stack of the factorization core (``lfsim.reconstruct``)  1×
``gamma``      ideal × the paper's angle-dependent brightness ``exp(−θ²/a² − φ²/b²)``      ~1×
               (a, b fitted to the TN stack, §4.2.3)
``tn``         polarization model: sheet polarizers (finite extinction, off-axis leak),    ~1×
               two TN cells (director from Frank–Oseen, extended Jones per ray and
               colour), 8-bit drive with on-axis calibration, backlight cos^m falloff
``prototype``  tn + backlight non-uniformity + diffuser (blur, depolarization) +           ~1.3×
               front-panel misalignment + LC temporal response
=============  =======================================================================  ==========

Cost: time relative to ``ideal`` with the Dr.Jit backend (default); the numpy reference
(``backend="numpy"``) of the polarized rungs is 5–20× slower (``python -m lfsim.bench --only stack``).

All rungs return perceived views ``(N, H, W, 3)`` float32 in the factorization's units: the
time average over the T sub-frames, normalised so that both layers at full transmittance seen
on-axis (panel centre) give 1. So ``ideal`` is exactly the core's ``R``, and ``R/β`` compares
with the target views. :func:`rung_report` measures how much each rung changes PSNR; the default
rung (:data:`DEFAULT_RUNG`) is chosen from it (``docs/physics.md``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..geometry import Display, check_eyes
from .elements import Backlight, Diffuser, LCResponse, Misalignment
from .panel import LCDStack, StackTables, dot4, stack_tables
from .sampling import bilinear, constrained, ideal_views, layer_coords, texel_directions

__all__ = ["simulate", "StackParams", "RUNGS", "DEFAULT_RUNG", "rung_report", "check_masks", "psnr_views",
           "perceived_luminance"]

#: Rungs from cheapest to most complete.
RUNGS = ("ideal", "gamma", "tn", "prototype")
#: Default rung of :func:`simulate` and ``lfsim simulate`` (see docs/physics.md, "Choosing a rung").
DEFAULT_RUNG = "prototype"


@dataclass(frozen=True)
class StackParams:
    """Parameters of every element; each rung switches on the elements it models.

    Parameters
    ----------
    stack : LCDStack
        Polarizers, cells, wavelengths and the tabulation grid.
    backlight, diffuser, misalignment, temporal : element dataclasses
        Used by the ``prototype`` rung only (switch one off with ``enabled=False``).
    calibration : {"on-axis", "tracked", "raw"}
        How mask transmittances become drive levels in the polarized rungs: ``"on-axis"``
        inverts each layer's on-axis response per channel (what a calibrated driver does);
        ``"tracked"`` inverts, per screen tile (``tile_px``), the response toward the tracked
        head (``calibration_point_m``, default the mean of the eyes), normalised to that
        direction's own white (so only the white falloff remains: compensate it with
        ``ray_gain``); ``"raw"`` uses the mask value as the drive code.
    subpixel_stripes : bool
        ``prototype`` rung: model the vertical R|G|B sub-pixel stripes of both panels: channel c
        of a pixel sits at ``(c − 1)/3`` pixel from its centre (R left, B right), so each channel
        samples both layers a third of a pixel apart (box-filter approximation of the colour
        filters). Off by default.
    calibration_point_m : (3,) float or None
        Head position the ``"tracked"`` calibration aims at, metres.
    tile_px : int
        Screen tiles (pixels) sharing one viewing direction in the response look-up.
    gamma_ab_deg : (a, b) or None
        Angular-brightness constants of the ``gamma`` rung, degrees; None: fitted to ``stack``
        (:func:`lfsim.stack.compensation.fit_angular_falloff`).
    """

    stack: LCDStack = field(default_factory=LCDStack)
    backlight: Backlight = field(default_factory=Backlight)
    diffuser: Diffuser = field(default_factory=Diffuser)
    misalignment: Misalignment = field(default_factory=lambda: Misalignment(shift_m=(0.5 * 0.0311e-2, 0.0),
                                                                           rotation_deg=0.01, gap_error_m=2e-4))
    temporal: LCResponse = field(default_factory=LCResponse)
    calibration: str = "on-axis"
    gamma_ab_deg: tuple[float, float] | None = None
    calibration_point_m: tuple[float, float, float] | None = None
    subpixel_stripes: bool = False
    tile_px: int = 8

    def __post_init__(self):
        if int(self.tile_px) != self.tile_px or not (1 <= self.tile_px <= 256):
            raise ValueError(f"StackParams.tile_px must be an integer in [1, 256], got {self.tile_px!r}")
        if self.calibration not in ("on-axis", "tracked", "raw"):
            raise ValueError(f"StackParams.calibration must be 'on-axis', 'tracked' or 'raw', got {self.calibration!r}")
        if self.gamma_ab_deg is not None:
            a, b = self.gamma_ab_deg
            if not (a > 0 and b > 0):
                raise ValueError(f"StackParams.gamma_ab_deg must be two positive angles, got {self.gamma_ab_deg!r}")


def check_masks(masks, display: Display):
    """``(front, rear)`` float32 arrays from a :class:`lfsim.Masks` or a pair; checked against ``display``."""
    if hasattr(masks, "front") and hasattr(masks, "rear"):
        md = getattr(masks, "display", None)
        if md is not None and (md.shape != display.shape or not math.isclose(md.pitch_m, display.pitch_m)
                               or not math.isclose(md.spacing_m, display.spacing_m)
                               or not np.allclose(md.center_m, display.center_m)):
            raise ValueError(f"masks were made for display {md.width}x{md.height} pitch {md.pitch_m:g} m "
                             f"spacing {md.spacing_m:g} m at {md.center_m}, but the simulation uses "
                             f"{display.width}x{display.height} pitch {display.pitch_m:g} m spacing "
                             f"{display.spacing_m:g} m at {display.center_m}")
        front, rear = masks.front, masks.rear
    else:
        try:
            front, rear = masks
        except (TypeError, ValueError):
            raise ValueError("masks must be a lfsim.Masks or a (front, rear) pair of (T, H, W, 3) arrays") from None
    front = np.asarray(front, dtype=np.float32)
    rear = np.asarray(rear, dtype=np.float32)
    H, W = display.shape
    for name, a in (("front", front), ("rear", rear)):
        if a.ndim != 4 or a.shape[1:] != (H, W, 3):
            raise ValueError(f"masks.{name} has shape {a.shape}, but the display is {W}x{H}: expected (T, {H}, {W}, 3)")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"masks.{name} must be finite transmittances in [0, 1], found "
                             f"{int(np.count_nonzero(~np.isfinite(a)))} non-finite value(s)")
        if a.size and (a.min() < 0 or a.max() > 1):
            raise ValueError(f"masks.{name} must be transmittances in [0, 1], found values in "
                             f"[{float(a.min()):g}, {float(a.max()):g}]")
    if front.shape != rear.shape:
        raise ValueError(f"front {front.shape} and rear {rear.shape} masks differ in shape")
    return front, rear


# --------------------------------------------------------------------------- drive mapping
def on_axis_responses(tab: StackTables, bit_depth: int = 8) -> dict:
    """On-axis responses at the panel's integer levels, per layer and channel.

    Returns ``{"rear": (3, K), "front": (3, K), "white": (3,)}``: relative transmittances
    (monotone envelopes normalised to their maximum; on-axis the TN response is monotone except
    where the cell's first transmission maximum lies above the white voltage, as for blue in a
    first-minimum cell), ``K = 2^bit_depth``, and the absolute on-axis white-white intensity of
    the stack (both layers at their brightest level). The front layer's response is taken with
    the rear layer at its brightest level.
    """
    K = 2 ** int(bit_depth)
    c = tab.center
    k0 = np.array([tab.k[c]])
    out = {"rear": np.empty((3, K)), "front": np.empty((3, K)), "white": np.empty(3)}
    for ch in range(3):
        rear = tab.tile_curves("rear", ch, k0, k0, K)[0].astype(np.float64)      # (K, 4)
        front = tab.tile_curves("front", ch, k0, k0, K)[0].astype(np.float64)
        tr = rear[:, 0] + rear[:, 1]
        rw = rear[int(np.argmax(tr))]
        tf = dot4(front, rw)
        out["white"][ch] = tf.max()
        for name, t in (("rear", tr), ("front", tf)):
            env = np.maximum.accumulate(t)
            out[name][ch] = env / env[-1]
    return out


def drive_levels(masks, response) -> np.ndarray:
    """Integer drive levels (int64, same shape as ``masks`` (..., 3)) whose on-axis response is
    nearest to the mask transmittance, per channel (``response``: (3, K) monotone).

    Uses :meth:`lfsim.drive_levels.DriveCalibration.drive_levels` through a 2^16-entry look-up
    table of the mask value (exact up to 1/65535 in transmittance).
    """
    lut = _level_luts(response)
    out = np.empty(masks.shape, dtype=np.int64)
    for ch in range(3):
        q = np.rint(np.clip(masks[..., ch], 0.0, 1.0) * np.float32(65535)).astype(np.int64)
        out[..., ch] = np.take(lut[ch], q)
    return out


def _level_luts(response) -> np.ndarray:
    """``(3, 65536)`` int64: drive level for the mask value ``q / 65535`` per channel."""
    from ..drive_levels import DriveCalibration

    K = response.shape[1]
    bits = int(round(math.log2(K)))
    grid = np.linspace(0.0, 1.0, 65536)
    return np.stack([DriveCalibration(response[ch], bits, "on-axis").drive_levels(grid).astype(np.int64)
                     for ch in range(3)])


def _calibration_luts(curves0) -> dict:
    """On-axis calibration look-up tables ``{"front": (3, 65536), "rear": (3, 65536)}`` (int64)."""
    return {name: _level_luts(curves0[name]) for name in ("front", "rear")}


# --------------------------------------------------------------------------- simulate
def simulate(masks, eyes, display: Display, *, model: str = DEFAULT_RUNG, params: StackParams | None = None,
             progress=None, backend: str | None = None) -> np.ndarray:
    """Perceived views of the masks through the simulated dual-LCD stack.

    Parameters
    ----------
    masks : lfsim.Masks or (front, rear)
        ``(T, H, W, 3)`` float32 transmittances in [0, 1] for ``display``.
    eyes : (N, 3) float
        Eye or camera points, metres, display frame, z > 0 (anywhere in front of the display).
    display : Display
        Geometry; must match the masks.
    model : {"ideal", "gamma", "tn", "prototype"}
        Rung of the model ladder.
    params : StackParams, optional
        Element parameters (defaults: the prototype, ``docs/physics.md``).
    progress : callable(str), optional
        Called with a short message per view. Given, the first use of a stack's TN response
        tables (``tn``, ``prototype``, and ``gamma`` without ``gamma_ab_deg``) also shows the
        table build as a progress bar on stderr (:func:`lfsim.stack.panel.stack_tables`); a
        cached table shows nothing. Without it the build is silent.
    backend : {"llvm", "cuda", "numpy"}, optional
        Implementation of the polarized rungs (``tn``, ``prototype``): Dr.Jit on the CPU
        (``"llvm"``, default; ``$LFSIM_STACK_BACKEND`` overrides the default) or GPU
        (``"cuda"``), or the numpy reference (``"numpy"``, ~10× slower; the tests compare the
        two). The ``ideal`` and ``gamma`` rungs use the core's ``lfsim.reconstruct`` (Dr.Jit,
        on ``"cuda"`` when that is named).

    Returns
    -------
    (N, H, W, 3) float32
        Time-averaged perceived views, 1 = both layers white on-axis.

    References
    ----------
    Chen et al. 2014, §3.1 (image formation), §4.1 (stack), §4.2.3 (angle-dependent brightness).
    """
    if model not in RUNGS:
        raise ValueError(f"unknown stack model {model!r}; choose one of {', '.join(RUNGS)}")
    eyes = check_eyes(eyes, display=display)
    front, rear = check_masks(masks, display)
    params = StackParams() if params is None else params
    if progress is not None and (model in ("tn", "prototype") or (model == "gamma" and not params.gamma_ab_deg)):
        stack_tables(params.stack, progress=True)      # ~30 s on the first run, then cached
    if model == "ideal":
        return _ideal(front, rear, display, eyes, backend)
    if model == "gamma":
        from .compensation import angular_gain, fit_angular_falloff

        a, b = params.gamma_ab_deg or fit_angular_falloff(params.stack,
                                                          falloff_exponent=params.backlight.falloff_exponent)
        gain = angular_gain(display, eyes, a, b)                      # (N, H, W)
        return (_ideal(front, rear, display, eyes, backend) * gain[..., None]).astype(np.float32)
    be = backend or os.environ.get("LFSIM_STACK_BACKEND") or "llvm"
    from .jit import STACK_BACKENDS

    if be not in STACK_BACKENDS:
        raise ValueError(f"unknown stack backend {be!r}; choose one of {', '.join(STACK_BACKENDS)}")
    full = model == "prototype"
    if be == "numpy":
        return _polarized(front, rear, display, eyes, params, full=full, progress=progress)
    from .jit import polarized_views

    levels = None if params.calibration == "on-axis" else _levels(front, rear, display, eyes, params, be)
    return polarized_views(front, rear, display, eyes, params, full=full, backend=be, progress=progress,
                           levels=levels)


def _levels(front, rear, display, eyes, params, backend="llvm"):
    """Drive levels ``(lf, lg)`` of the "tracked" and "raw" calibrations (int64, masks' shape)."""
    K = 2 ** display.bit_depth
    if params.calibration == "tracked":
        from .jit import inverter

        tab = stack_tables(params.stack)
        point = np.mean(eyes, axis=0) if params.calibration_point_m is None else \
            check_eyes(np.asarray(params.calibration_point_m).reshape(1, 3), name="calibration_point_m")[0]
        return _tracked_levels(tab, front, rear, display, point, params.tile_px, K, invert=inverter(backend))
    return np.rint(front * (K - 1)).astype(np.int64), np.rint(rear * (K - 1)).astype(np.int64)


def _ideal(front, rear, display, eyes, backend=None):
    """The core's multiplicative model (``lfsim.reconstruct``: 0 on unconstrained rays); a Dr.Jit
    ``backend`` ("llvm"/"cuda") is passed on, "numpy" runs it on the default one."""
    from ..factorization import reconstruct

    be = backend if backend in ("llvm", "cuda") else None
    return np.asarray(reconstruct((front, rear), eyes, display, backend=be), dtype=np.float32)


def _tiles(display: Display, eye, z_layer: float, tile_px: int):
    """Tile id map ``(H, W)`` int64 and the tile-centre directions ``(kx, ky)`` toward ``eye``."""
    H, W = display.shape
    nty, ntx = -(-H // tile_px), -(-W // tile_px)
    rows = np.minimum((np.arange(nty) + 0.5) * tile_px, H) 
    cols = np.minimum((np.arange(ntx) + 0.5) * tile_px, W)
    x, y = display.to_metres(cols, rows)                               # tile centres, metres
    X, Y = np.meshgrid(x, y)
    d = np.stack([eye[0] - X, eye[1] - Y, np.full_like(X, eye[2] - z_layer)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    tid = (np.arange(H) // tile_px)[:, None] * ntx + (np.arange(W) // tile_px)[None, :]
    return tid, d[..., 0].ravel(), d[..., 1].ravel()


def _gather_curve(curve, tid, level) -> np.ndarray:
    """``curve[tid, level]`` for a ``(n, K, 4)`` float32 curve table: ``(..., 4)`` float32."""
    K = curve.shape[1]
    flat = curve.reshape(-1, 4).view(np.complex128)[:, 0]
    return np.take(flat, tid * K + level).view(np.float32).reshape(level.shape + (4,))


def _invert_numpy(flat, masks_ch, tid, K):
    """Nearest level of the per-tile monotone responses ``flat`` (tile ``j`` offset by 2j) for
    every mask value (``(T, H, W)``, tile map ``tid``): int64 ``(T, H, W)``."""
    q = np.clip(masks_ch, 0.0, 1.0).astype(np.float64) + 2.0 * tid[None]
    hi = np.clip(np.searchsorted(flat, q, side="left"), 1, flat.size - 1)
    lo = hi - 1
    pick = np.where(np.abs(flat[lo] - q) <= np.abs(flat[hi] - q), lo, hi)
    return np.clip(pick - tid[None] * K, 0, K - 1)


def _tracked_levels(tab: StackTables, front, rear, display: Display, point, tile_px: int, K: int, invert=None):
    """Drive levels from per-tile responses toward ``point`` (each normalised to its own white).

    ``invert``: the inversion :func:`_invert_numpy` (default) or its Dr.Jit twin (same result).
    """
    invert = _invert_numpy if invert is None else invert
    tid_f, fx, fy = _tiles(display, point, display.front_z, tile_px)
    tid_g, gx, gy = _tiles(display, point, display.rear_z, tile_px)
    lf = np.empty(front.shape, dtype=np.int64)
    lg = np.empty(rear.shape, dtype=np.int64)
    n = fx.size
    base = (2.0 * np.arange(n))[:, None]                               # offsets make one sorted array
    for ch in range(3):
        rg = tab.tile_curves("rear", ch, gx, gy, K)                        # (n, K, 4) float32
        tg = rg[..., 0].astype(np.float64) + rg[..., 1].astype(np.float64)
        del rg
        rf = tab.tile_curves("front", ch, fx, fy, K).astype(np.float64)
        # the front response with the rear at its brightest level seen along the same direction
        rw = tab.tile_curves("rear", ch, fx, fy, K)
        best = np.argmax(rw[..., 0].astype(np.float64) + rw[..., 1].astype(np.float64), axis=1)
        rw = rw[np.arange(n), best].astype(np.float64)
        tf = np.einsum("nkc,nc->nk", rf, rw)
        for t_resp, masks, tid, out in ((tg, rear, tid_g, lg), (tf, front, tid_f, lf)):
            env = np.maximum.accumulate(t_resp, axis=1)
            env = env / env[:, -1:]
            flat = (env + base).ravel()
            out[..., ch] = invert(flat, masks[..., ch], tid, K)
    return lf, lg


def _rung_elements(tab, display: Display, params: "StackParams", full: bool):
    """The elements a polarized rung uses, shared by the numpy and Dr.Jit paths.

    ``full`` (the ``prototype`` rung) switches on backlight non-uniformity, diffuser,
    misalignment and LC temporal response; ``tn`` keeps only the cells, polarizers and the
    backlight's angular falloff. Returns ``(curves0, i_ref, backlight, diffuser | None,
    misalignment | None, temporal | None, z_front, z_rear, half_panel_m)``, where ``curves0``
    are the on-axis responses and ``i_ref`` (3,) the on-axis white-white intensity.
    """
    curves0 = on_axis_responses(tab, display.bit_depth)
    i_ref = curves0["white"]
    bl = params.backlight if full else replace(params.backlight, nonuniformity=0.0)
    dif = params.diffuser if (full and params.diffuser.enabled) else None
    mis = params.misalignment if (full and not params.misalignment.is_identity) else None
    tmp = params.temporal if (full and params.temporal.enabled) else None
    gap = mis.gap_error_m if mis is not None else 0.0
    zf, zg = display.front_z + 0.5 * gap, display.rear_z - 0.5 * gap
    half = (0.5 * display.panel_size[0] * display.pitch_m, 0.5 * display.panel_size[1] * display.pitch_m)
    return curves0, i_ref, bl, dif, mis, tmp, zf, zg, half


def _polarized(front, rear, display, eyes, params: StackParams, *, full: bool, progress=None):
    tab = stack_tables(params.stack)
    K = 2 ** display.bit_depth
    T = front.shape[0]
    curves0, i_ref, bl, dif, mis, tmp, zf, zg, half = _rung_elements(tab, display, params, full)
    if params.calibration == "on-axis":
        lf = drive_levels(front, curves0["front"])
        lg = drive_levels(rear, curves0["rear"])
    elif params.calibration == "tracked":
        point = np.mean(eyes, axis=0) if params.calibration_point_m is None else \
            check_eyes(np.asarray(params.calibration_point_m).reshape(1, 3), name="calibration_point_m")[0]
        lf, lg = _tracked_levels(tab, front, rear, display, point, params.tile_px, K)
    else:
        lf = np.rint(front * (K - 1)).astype(np.int64)
        lg = np.rint(rear * (K - 1)).astype(np.int64)
    out = np.zeros((eyes.shape[0],) + display.shape + (3,), dtype=np.float32)
    sub_s = 1.0 / display.refresh_hz
    if tmp is not None:
        _, c1, c2 = tmp.relaxation_coefficients(sub_s)
    if dif is not None:
        from scipy.ndimage import gaussian_filter

        sig_px = dif.sigma_m / display.pitch_m
        dp = dif.depolarization
    ts = params.tile_px
    for i, e in enumerate(eyes):
        if progress is not None:
            progress(f"view {i + 1}/{eyes.shape[0]}")
        if mis is not None:
            uf, vf = layer_coords(display, e, zf, shift_m=mis.shift_m, rotation_deg=mis.rotation_deg)
        else:
            uf, vf = layer_coords(display, e, zf)
        ug, vg = layer_coords(display, e, zg)
        tid_f, tkx_f, tky_f = _tiles(display, e, display.front_z, ts)
        tid_g, tkx_g, tky_g = _tiles(display, e, display.rear_z, ts)
        kxg, kyg, xg, yg = texel_directions(display, e, display.rear_z)
        light = bl.factor(xg, yg, kxg, kyg, half)[..., None] if bl.enabled else None   # (H, W, 1)
        for ch in range(3):
            cf = tab.tile_curves("front", ch, tkx_f, tky_f, K)
            cg = tab.tile_curves("rear", ch, tkx_g, tky_g, K)
            RF = np.stack([_gather_curve(cf, tid_f, lf[t, ..., ch]) for t in range(T)])   # (T, H, W, 4)
            RG = np.stack([_gather_curve(cg, tid_g, lg[t, ..., ch]) for t in range(T)])
            if light is not None:
                RG *= light
            if dif is not None:
                # partial depolarization: ρ → (1 − δ) ρ + δ tr(ρ) I/2
                tr = RG[..., 0] + RG[..., 1]
                RG[..., 0] = (1 - dp) * RG[..., 0] + 0.5 * dp * tr
                RG[..., 1] = (1 - dp) * RG[..., 1] + 0.5 * dp * tr
                RG[..., 2:] *= (1 - dp)
                if sig_px > 1e-3:
                    RG = gaussian_filter(RG, sigma=(0, sig_px, sig_px, 0), mode="nearest", truncate=3.0)
            acc = np.zeros(display.shape, dtype=np.float32)
            # sub-pixel stripes: the channel's sub-pixel centre is (ch − 1)/3 px right of the pixel centre
            off = (ch - 1) / 3.0 if (full and params.subpixel_stripes) else 0.0
            ufc, ugc = uf - off, ug - off
            if tmp is None:
                for t in range(T):
                    acc += dot4(bilinear(RF[t], ufc, vf), bilinear(RG[t], ugc, vg))
            else:
                DF = tmp.start_values(RF, sub_s) - RF
                DG = tmp.start_values(RG, sub_s) - RG
                for t in range(T):
                    F, G = bilinear(RF[t], ufc, vf), bilinear(RG[t], ugc, vg)
                    dF, dG = bilinear(DF[t], ufc, vf), bilinear(DG[t], ugc, vg)
                    acc += dot4(F, G) + c1 * (dot4(F, dG) + dot4(dF, G)) + c2 * dot4(dF, dG)
            out[i, ..., ch] = acc / (T * i_ref[ch])
    return out


def perceived_luminance(views, display: Display, *, model: str = DEFAULT_RUNG,
                        params: StackParams | None = None) -> np.ndarray:
    """Absolute luminance of views from :func:`simulate`, cd/m² ``(N, H, W, 3)`` float32.

    ``views`` are relative (1 = both layers white, seen on-axis at the panel centre); this scales
    them by the backlight's ``luminance_cd_m2`` times the stack's on-axis white transmittance per
    channel: 1 for the lossless ``ideal``/``gamma`` stacks, and for ``tn``/``prototype`` the
    polarizers' and cells' white-white transmittance of unpolarized light (about k1³/2 ≈ 0.33
    with the default polarizers), from the same tables :func:`simulate` uses.
    """
    if model not in RUNGS:
        raise ValueError(f"unknown stack model {model!r}; choose one of {', '.join(RUNGS)}")
    params = StackParams() if params is None else params
    views = np.asarray(views, dtype=np.float32)
    if views.ndim != 4 or views.shape[-1] != 3:
        raise ValueError(f"views must be (N, H, W, 3), got shape {views.shape}")
    white = np.ones(3)
    if model in ("tn", "prototype"):
        white = on_axis_responses(stack_tables(params.stack), display.bit_depth)["white"]
    return (views * (params.backlight.luminance_cd_m2 * white).astype(np.float32)).astype(np.float32)


# --------------------------------------------------------------------------- PSNR and the rung report
def psnr_views(perceived, targets, beta, weights=None) -> np.ndarray:
    """PSNR per view (dB, peak 1) of ``perceived / β`` against ``targets`` over constrained rays
    (:func:`lfsim.metrics.psnr_per_view`); ``beta`` a float or broadcastable to (N, H, W)."""
    from ..metrics import psnr_per_view

    return np.asarray(psnr_per_view(perceived, targets, beta=beta, weights=weights), dtype=np.float64)


def rung_report(masks, eyes, display: Display, *, targets=None, beta: float | None = None,
                params: StackParams | None = None, rungs=RUNGS, reference: str = "prototype") -> dict:
    """How much each rung changes the picture, so users can pick the cheapest accurate one.

    For each rung: the wall time, PSNR of ``perceived/β`` against ``targets`` (if given), and
    the PSNR of the rung against the ``reference`` rung (both divided by β; 'fidelity': how close
    a cheaper rung gets to the most complete model). Only constrained rays count.

    Returns
    -------
    dict ``{"rungs": {name: {"seconds", "psnr_target_db" (per view), "psnr_vs_reference_db"
    (per view), "mean_brightness"}}, "reference": reference}``
    """
    eyes = check_eyes(eyes)
    if beta is None:
        beta = float(getattr(masks, "beta", 1.0))
    w = constrained(display, eyes)
    views = {}
    rep = {}
    for name in dict.fromkeys(list(rungs) + [reference]):
        t0 = time.perf_counter()
        views[name] = simulate(masks, eyes, display, model=name, params=params)
        rep[name] = {"seconds": time.perf_counter() - t0,
                     "mean_brightness": float(views[name][w].mean()) if w.any() else float("nan")}
        if targets is not None:
            rep[name]["psnr_target_db"] = psnr_views(views[name], targets, beta, w).tolist()
    for name in rep:
        rep[name]["psnr_vs_reference_db"] = psnr_views(views[name], views[reference] / beta, beta, w).tolist() \
            if name != reference else None
    return {"reference": reference, "beta": beta, "rungs": rep}
