"""Head tracking: the tracker interface, opentrack UDP, a simulated tracker, view-cone sizing.

Dependency direction: tracking uses only :mod:`lfsim.geometry` (and :mod:`lfsim._files`); the
driver's live loop consumes it. See ``docs/driver.md`` ("Tracker protocol").
"""

from __future__ import annotations

from .base import Tracker, TrackerReading, TrackerStats, TrackerWarning
from .tracker_calibration import TrackerCalibration
from .cone import ConeSpec, MotionEstimator, ViewConePolicy
from .opentrack import DEFAULT_PORT, PACKET_SIZE, OpentrackUDP, encode_packet, parse_packet
from .pose import HeadPose, eyes_from_pose, rotation_ypr, ypr_from_rotation
from .simulated import HeadPath, SimulatedTracker

__all__ = [
    "Tracker", "TrackerReading", "TrackerStats", "TrackerWarning",
    "TrackerCalibration",
    "ConeSpec", "MotionEstimator", "ViewConePolicy",
    "OpentrackUDP", "encode_packet", "parse_packet", "PACKET_SIZE", "DEFAULT_PORT",
    "HeadPose", "eyes_from_pose", "rotation_ypr", "ypr_from_rotation",
    "HeadPath", "SimulatedTracker",
    "make_tracker",
]


def make_tracker(spec: str, *, calibration: TrackerCalibration | None = None, **kw) -> Tracker:
    """A tracker from a command-line spec.

    ``udp`` / ``udp:PORT`` / ``udp:HOST:PORT``: :class:`OpentrackUDP` (default 127.0.0.1:4242);
    ``sim:PATHFILE``: :class:`SimulatedTracker` replaying a head path file (``kw`` may carry
    ``noise_m``, ``latency_s``, ``rate_hz``, ``dropout_rate_hz``, ``seed``, ``display``, ...).
    A bad spec, port (outside 0 … 65535) or path file raises a one-line ValueError (or
    OSError) naming it.
    """
    kind, _, rest = spec.partition(":")
    if kind == "udp":
        host, port = "127.0.0.1", DEFAULT_PORT
        if rest:
            h, _, p = rest.rpartition(":")
            try:
                port = int(p)
            except ValueError:
                port = -1
            if not 0 <= port <= 65535:
                raise ValueError(f"tracker spec '{spec}': port must be an integer 0..65535 (0: any free port), "
                                 f"got '{p}'")
            host = h or host
        udp_kw = {k: v for k, v in kw.items() if k in ("ipd_m", "stale_after_s", "eye_offset_m", "display")}
        return OpentrackUDP(port, host, calibration=calibration, **udp_kw)
    if kind == "sim":
        if not rest:
            raise ValueError(f"tracker spec '{spec}': sim needs a head path file, sim:PATHFILE")
        return SimulatedTracker(HeadPath.load(rest), **kw)
    raise ValueError(f"tracker spec '{spec}': expected udp[:[HOST:]PORT] or sim:PATHFILE")
