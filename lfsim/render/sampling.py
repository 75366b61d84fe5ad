"""Noise-targeted sampling: two independent half renders, noise from their difference.

Each view is rendered as two independent halves ``A`` and ``B`` (disjoint seeds), each the mean
of ``n`` samples per pixel. Their mean ``(A + B)/2`` is the view; with ``A`` and ``B`` unbiased
and independent, the mean-squared noise of that view is estimated by

    MSE ≈ mean((A − B)²) / 4        (over pixels and channels)

and reported as a PSNR against peak 1, ``10·log10(1 / MSE)`` dB (the views are linear and the
scenes are lit so that white is about 1). Adaptive sampling renders ``spp_start`` samples, then
doubles the count (adding as many new samples to each half as it already holds, so nothing is
thrown away) until the estimate reaches the target or ``max_spp`` is reached.

Large frames are split into passes of at most :data:`MAX_LANES` samples so the LLVM backend's
wavefront fits in memory.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .settings import RenderSettings

__all__ = ["noise_psnr_db", "render_halves", "render_adaptive", "ViewStats", "MAX_LANES"]

#: Most samples (pixels × spp) rendered in one Mitsuba pass.
MAX_LANES = 1 << 21


def noise_psnr_db(a: np.ndarray, b: np.ndarray, peak: float = 1.0) -> float:
    """Estimated noise PSNR (dB) of ``(a + b)/2`` from two independent, equally sampled halves.

    Parameters
    ----------
    a, b : (H, W, C) float
        Half renders with the same number of samples each.
    peak : float
        Peak signal value (1 for lfsim views).

    Returns
    -------
    float
        ``10·log10(peak² / (mean((a − b)²)/4))``; ``inf`` if the halves are identical.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"noise_psnr_db: halves differ in shape {a.shape} vs {b.shape}")
    mse = float(np.mean((a - b) ** 2)) / 4.0
    return math.inf if mse == 0.0 else 10.0 * math.log10(peak * peak / mse)


@dataclass
class ViewStats:
    """What rendering one view took: samples per pixel (total), noise estimate, passes, time."""

    spp: int
    noise_psnr_db: float
    passes: int
    time_s: float
    nonfinite: int = 0

    def to_dict(self) -> dict:
        return {"spp": self.spp,
                "noise_psnr_db": None if math.isinf(self.noise_psnr_db) else round(self.noise_psnr_db, 3),
                "passes": self.passes, "time_s": round(self.time_s, 4), "nonfinite": self.nonfinite}


class _Half:
    """Running mean of one half's passes."""

    def __init__(self):
        self.sum = None
        self.n = 0

    def add(self, img: np.ndarray, spp: int):
        w = img.astype(np.float64) * spp
        self.sum = w if self.sum is None else self.sum + w
        self.n += spp

    @property
    def mean(self) -> np.ndarray:
        return self.sum / self.n


def render_halves(render_pass, n_per_half: int, halves, *, lanes_per_spp: int, seed_base: int,
                  pass_counter: list, on_pass=None) -> None:
    """Add ``n_per_half`` samples per pixel to each of the two halves.

    ``render_pass(spp, seed) -> (H, W, 3)`` renders one pass; halves get disjoint seeds
    (``seed_base + 2·k`` for A, ``+ 2·k + 1`` for B, k counting passes). ``on_pass()`` (no
    arguments), if given, is called after each pass of both halves.
    """
    chunk = max(1, MAX_LANES // max(1, lanes_per_spp))
    left = n_per_half
    while left > 0:
        s = min(chunk, left)
        k = pass_counter[0]
        for j, half in enumerate(halves):
            half.add(render_pass(s, seed_base + 2 * k + j), s)
        pass_counter[0] += 1
        left -= s
        if on_pass is not None:
            on_pass()


def render_adaptive(render_pass, settings: RenderSettings, *, pixels: int,
                    stream: int = 0, on_pass=None) -> tuple[np.ndarray, ViewStats]:
    """Render one view to the noise target (or with the fixed spp) of ``settings``.

    Parameters
    ----------
    render_pass : callable ``(spp: int, seed: int) -> (H, W, 3) float``
        Renders one independent pass with ``spp`` samples per pixel.
    settings : RenderSettings
    pixels : int
        H·W (to size the passes).
    stream : int
        Selects this view's seed stream (with ``settings.seed``): views with different streams
        get uncorrelated noise (:func:`lfsim.render.render_views` derives it from the eye).
    on_pass : callable, optional
        Progress within the view: called after every pass as ``on_pass(state)`` with ``state`` a
        dict of ``spp`` (samples per pixel so far, both halves), ``passes`` (so far),
        ``target_spp`` (the fixed spp, or the next adaptive round's total), ``max_spp`` and
        ``noise_psnr_db`` (the latest estimate in dB, None before the first round ends).

    Returns
    -------
    image : (H, W, 3) float32
        ``(A + B)/2``, clamped at 0; non-finite pass pixels are set to 0 and counted.
    stats : ViewStats
    """
    t0 = time.perf_counter()
    halves = (_Half(), _Half())
    counter = [0]
    seed_base = ((int(settings.seed) + int(stream)) & 0x7FFF) << 16

    nonfinite = [0]

    def clean_pass(spp, seed):
        img = np.asarray(render_pass(spp, seed), dtype=np.float64)
        bad = ~np.isfinite(img)
        if bad.any():                        # a NaN/Inf sample would poison the noise estimate
            nonfinite[0] += int(bad.sum())
            img = np.where(bad, 0.0, img)
        return img

    state = {"spp": 0, "passes": 0, "target_spp": 0,
             "max_spp": settings.spp if settings.spp is not None else settings.max_spp, "noise_psnr_db": None}

    def report():
        state.update(spp=2 * halves[0].n, passes=counter[0])
        on_pass(dict(state))

    def add(n):
        state["target_spp"] = 2 * (halves[0].n + n)
        render_halves(clean_pass, n, halves, lanes_per_spp=pixels, seed_base=seed_base, pass_counter=counter,
                      on_pass=None if on_pass is None else report)

    if settings.spp is not None:
        add(settings.spp // 2)
    else:
        add(max(1, settings.spp_start // 2))
        while True:
            psnr = noise_psnr_db(halves[0].mean, halves[1].mean)
            state["noise_psnr_db"] = None if math.isinf(psnr) else psnr
            total = 2 * halves[0].n
            if psnr >= settings.noise_target_db or 2 * total > settings.max_spp:
                break
            add(halves[0].n)                 # double the total sample count
    a, b = halves[0].mean, halves[1].mean
    psnr = noise_psnr_db(a, b)
    img = np.maximum(0.5 * (a + b), 0.0).astype(np.float32)
    return img, ViewStats(spp=2 * halves[0].n, noise_psnr_db=psnr, passes=counter[0],
                          time_s=time.perf_counter() - t0, nonfinite=nonfinite[0])
