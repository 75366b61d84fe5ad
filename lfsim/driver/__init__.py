"""Hardware driver: play mask files on two stacked panels, the tracked live loop, recordings.

Layers (``docs/driver.md``): :mod:`.drive` (masks → drive levels), :mod:`.playback`
(window-system independent engine: double buffer, sub-frame scheduler, frame statistics),
:mod:`.gl` (moderngl backends: glfw windows and headless EGL framebuffers),
:mod:`.patterns` (alignment test patterns), :mod:`.live` (tracker → targets → warm-started
factorization → swap), :mod:`.recording` (session recordings and their replay).

GL modules import moderngl/glfw only when a backend is created.
"""

from __future__ import annotations

from .._lazy import lazy_getattr
from .drive import DriveSet, drive_set, drive_to_masks, resolve_calibrations
from .patterns import MODES, PATTERNS, make_test_pattern
from .playback import DriverWarning, FrameStats, Player, SwapEvent, VirtualClock

__all__ = [
    "DriveSet", "drive_set", "drive_to_masks", "resolve_calibrations",
    "PATTERNS", "MODES", "make_test_pattern",
    "Player", "FrameStats", "SwapEvent", "VirtualClock", "DriverWarning",
    "HeadlessBackend", "WindowBackend", "egl_available",
    "LiveLoop", "ViewsLookup", "RenderSource", "PlanesSource", "LiveUpdate", "target_source",
    "Recorder", "replay", "ReplayReport", "load_recording",
]

_LAZY = {"HeadlessBackend": "gl", "WindowBackend": "gl", "egl_available": "gl",
         "LiveLoop": "live", "ViewsLookup": "live", "RenderSource": "live", "PlanesSource": "live",
         "LiveUpdate": "live", "target_source": "live", "Recorder": "recording", "replay": "recording",
         "ReplayReport": "recording", "load_recording": "recording"}


__getattr__ = lazy_getattr(__name__, _LAZY, globals())
