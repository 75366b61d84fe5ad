"""Hardware driver: play mask files on two stacked panels, the tracked live loop, recordings.

Layers (``docs/driver.md``): :mod:`.drive` (masks → drive levels), :mod:`.playback`
(window-system independent engine: double buffer, sub-frame scheduler, frame statistics),
:mod:`.gl` (moderngl backends: glfw windows and headless EGL framebuffers),
:mod:`.patterns` (alignment test patterns), :mod:`.live` (tracker → targets → warm-started
factorization → swap), :mod:`.interfaces` (the target-source and mask-solver protocols the live
loop is given), :mod:`.recording` (writing session recordings).

The driver imports neither the renderer, the factorization core, the stack simulator nor
evaluation (DESIGN §7): concrete target sources and the mask solver are in
:mod:`lfsim.live_sources`, replaying a recording is :func:`lfsim.evaluation.replay.replay`.
GL modules import moderngl/glfw only when a backend is created.
"""

from __future__ import annotations

from .._lazy import lazy_getattr
from .drive import DriveSet, drive_set, drive_to_masks, resolve_calibrations
from .patterns import MODES, PATTERNS, alignment_pattern
from .playback import DriverWarning, FrameStats, NullBackend, Player, SwapEvent, VirtualClock

__all__ = [
    "DriveSet", "drive_set", "drive_to_masks", "resolve_calibrations",
    "PATTERNS", "MODES", "alignment_pattern",
    "Player", "FrameStats", "SwapEvent", "VirtualClock", "DriverWarning", "NullBackend",
    "HeadlessBackend", "WindowBackend", "egl_available",
    "LiveLoop", "LiveUpdate", "TargetSource", "MaskSolver",
    "Recorder", "load_recording",
]

_LAZY = {"HeadlessBackend": "gl", "WindowBackend": "gl", "egl_available": "gl",
         "LiveLoop": "live", "LiveUpdate": "live", "TargetSource": "interfaces", "MaskSolver": "interfaces",
         "Recorder": "recording", "load_recording": "recording"}


__getattr__ = lazy_getattr(__name__, _LAZY, globals())
