"""Test patterns for aligning the two panels.

Pattern names: ``KIND[:PARAM][@MODE]``.

=========  ==========================================================  ==================
KIND       image                                                       PARAM
=========  ==========================================================  ==================
cross      white 1-px cross through the panel centre, on black         line width px (1)
grid       white 1-px lines every PARAM px from the centre, on black   spacing px (64)
checker    checkerboard of PARAM-px squares                            square size (32)
solid      every pixel at drive level PARAM                            level (max)
ramp       horizontal ramp of 16 grey steps from 0 to max              steps (16)
corners    L-shaped markers in the four corners, the top-left one      size px (40)
           doubled (shows orientation and per-panel flips)
=========  ==========================================================  ==================

MODE says which panel shows it (the other is white, i.e. fully transmissive):
``both`` (default: the same image on both panels, one sub-frame), ``front``, ``rear``, or
``flip``: two sub-frames, the pattern on the front panel then on the rear panel, so that at
144 Hz a viewer sees both superposed; misaligned panels show a doubled pattern.
"""

from __future__ import annotations

import numpy as np

from .drive import DriveSet

__all__ = ["alignment_pattern", "PATTERNS", "MODES"]

PATTERNS = ("cross", "grid", "checker", "solid", "ramp", "corners")
MODES = ("both", "front", "rear", "flip")


def _image(kind: str, param: int | None, W: int, H: int, top: int) -> np.ndarray:
    rows, cols = np.mgrid[0:H, 0:W]
    if kind == "cross":
        w = param or 1
        c0, r0 = W // 2 - w // 2, H // 2 - w // 2
        on = ((cols >= c0) & (cols < c0 + w)) | ((rows >= r0) & (rows < r0 + w))
    elif kind == "grid":
        s = param or 64
        on = ((cols - W // 2) % s == 0) | ((rows - H // 2) % s == 0)
    elif kind == "checker":
        s = param or 32
        on = ((cols // s + rows // s) % 2) == 0
    elif kind == "solid":
        lvl = top if param is None else param
        if not 0 <= lvl <= top:
            raise ValueError(f"test pattern solid:{lvl}: level must lie in [0, {top}]")
        return np.full((H, W, 3), lvl, dtype=np.int64)
    elif kind == "ramp":
        n = param or 16
        step = np.minimum(cols * n // W, n - 1)
        return np.repeat(np.rint(step * top / max(n - 1, 1)).astype(np.int64)[..., None], 3, axis=-1)
    elif kind == "corners":
        s = param or 40
        s = max(2, min(s, W // 2, H // 2))
        t = max(1, s // 8)
        on = np.zeros((H, W), dtype=bool)
        for rr, cc in ((rows, cols), (rows, W - 1 - cols), (H - 1 - rows, cols), (H - 1 - rows, W - 1 - cols)):
            on |= ((rr < t) & (cc < s)) | ((cc < t) & (rr < s))
        on |= ((rows >= 2 * t) & (rows < 3 * t) & (cols >= 2 * t) & (cols < s)) | \
              ((cols >= 2 * t) & (cols < 3 * t) & (rows >= 2 * t) & (rows < s))        # top-left doubled
    else:
        raise ValueError(f"unknown test pattern '{kind}'; choose one of {', '.join(PATTERNS)}")
    return np.repeat(np.where(on, top, 0)[..., None], 3, axis=-1)


def alignment_pattern(name: str, panel_size: tuple[int, int], bit_depth: int = 8) -> DriveSet:
    """The :class:`DriveSet` of an alignment test pattern (``lfsim drive --test-pattern NAME``).

    Parameters
    ----------
    name : str
        ``KIND[:PARAM][@MODE]`` (module docstring).
    panel_size : (int, int)
        Panel size ``(W, H)`` in pixels.
    bit_depth : int
        Bits per channel; white is drive level ``2**bit_depth - 1``.

    Returns
    -------
    DriveSet
        ``(1, H, W, 3)`` per panel, or ``(2, H, W, 3)`` in ``flip`` mode.

    Raises
    ------
    ValueError
        Unknown kind or mode, or a parameter that is not a (positive) integer.
    """
    spec, _, mode = name.partition("@")
    mode = mode or "both"
    if mode not in MODES:
        raise ValueError(f"test pattern '{name}': mode '{mode}' is not one of {', '.join(MODES)}")
    kind, _, p = spec.partition(":")
    try:
        param = int(p) if p else None
    except ValueError:
        raise ValueError(f"test pattern '{name}': parameter '{p}' must be an integer") from None
    if param is not None and param < (0 if kind == "solid" else 1):
        raise ValueError(f"test pattern '{name}': parameter must be positive, got {param}")
    W, H = panel_size
    top = 2 ** bit_depth - 1
    img = _image(kind, param, W, H, top)[None]               # (1, H, W, 3)
    white = np.full_like(img, top)
    if mode == "both":
        front, rear = img, img
    elif mode == "front":
        front, rear = img, white
    elif mode == "rear":
        front, rear = white, img
    else:                                                      # flip: pattern on front, then on rear
        front, rear = np.concatenate([img, white]), np.concatenate([white, img])
    return DriveSet(front, rear, bit_depth, source=f"test pattern {name}", meta={"pattern": name})
