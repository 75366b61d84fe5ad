"""opentrack "UDP over network" receiver.

opentrack's UDP output sends one datagram per tracking frame: six little-endian IEEE-754
doubles ``x, y, z`` (centimetres) and ``yaw, pitch, roll`` (degrees), 48 bytes, no header and
no timestamp (opentrack ``proto-udp``; default port 4242). The receiver runs a background
thread that timestamps each datagram on arrival (``time.perf_counter``), rejects malformed ones
with a counted :class:`~lfsim.tracking.base.TrackerWarning` and maps valid poses into the
display frame with a :class:`~lfsim.tracking.tracker_calibration.TrackerCalibration`.
"""

from __future__ import annotations

import math
import operator
import socket
import struct
import threading
import time

from .base import Tracker
from .tracker_calibration import TrackerCalibration
from .pose import HeadPose

__all__ = ["OpentrackUDP", "encode_packet", "parse_packet", "PACKET_SIZE", "DEFAULT_PORT"]

#: Bytes per opentrack UDP datagram (6 float64).
PACKET_SIZE = 48
#: opentrack's default UDP port.
DEFAULT_PORT = 4242
_FMT = "<6d"
#: Plausibility limits: |position| per axis (cm) and |angle| (degrees).
MAX_POSITION_CM = 500.0
MAX_ANGLE_DEG = 360.0


def encode_packet(x_cm: float, y_cm: float, z_cm: float, yaw_deg: float, pitch_deg: float, roll_deg: float) -> bytes:
    """The 48-byte datagram opentrack sends for this pose."""
    return struct.pack(_FMT, x_cm, y_cm, z_cm, yaw_deg, pitch_deg, roll_deg)


def parse_packet(data: bytes) -> HeadPose:
    """Decode one datagram into a tracker-frame :class:`HeadPose` (metres, degrees).

    Raises ValueError with the reason (``truncated``, ``oversized``, ``non-finite``,
    ``out-of-range``) as the first word of the message.
    """
    n = len(data)
    if n < PACKET_SIZE:
        raise ValueError(f"truncated: {n} bytes, expected {PACKET_SIZE} (six little-endian float64)")
    if n > PACKET_SIZE:
        raise ValueError(f"oversized: {n} bytes, expected {PACKET_SIZE} (six little-endian float64)")
    x, y, z, yaw, pitch, roll = struct.unpack(_FMT, data)
    vals = (x, y, z, yaw, pitch, roll)
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"non-finite: values {vals}")
    if max(abs(x), abs(y), abs(z)) > MAX_POSITION_CM or max(abs(yaw), abs(pitch), abs(roll)) > MAX_ANGLE_DEG:
        raise ValueError(f"out-of-range: position ({x:g}, {y:g}, {z:g}) cm, angles ({yaw:g}, {pitch:g}, {roll:g}) deg "
                         f"(limits {MAX_POSITION_CM:g} cm, {MAX_ANGLE_DEG:g} deg)")
    return HeadPose((0.01 * x, 0.01 * y, 0.01 * z), yaw, pitch, roll)


class OpentrackUDP(Tracker):
    """Receive opentrack UDP poses on ``host:port``.

    Parameters
    ----------
    port : int
        UDP port, 0 … 65535 (0: an ephemeral port, see :attr:`port`).
    host : str
        Address to bind (``"0.0.0.0"`` to accept a tracker on another machine).
    calibration : TrackerCalibration, optional
        Tracker frame → display frame (default :meth:`TrackerCalibration.default`: tracker
        origin 75 cm in front of the display centre).
    **kw
        :class:`~lfsim.tracking.base.Tracker` options (``ipd_m``, ``stale_after_s``, ...).
    """

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1", *,
                 calibration: TrackerCalibration | None = None, **kw):
        if isinstance(port, bool) or not hasattr(port, "__index__") or not 0 <= operator.index(port) <= 65535:
            raise ValueError(f"opentrack UDP: port must be an integer 0..65535 (0: any free port), got {port!r}")
        port = operator.index(port)
        super().__init__(**kw)
        self.calibration = calibration or TrackerCalibration.default()
        self.host = host
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, int(port)))
        except OSError as exc:
            self._sock.close()
            raise OSError(f"opentrack UDP: cannot bind {host}:{port} ({exc.strerror or exc})") from None
        self._sock.settimeout(0.05)
        self.port = self._sock.getsockname()[1]
        self.datagrams = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, name=f"opentrack-udp-{self.port}", daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._sock.recv(4096)
            except socket.timeout:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                time.sleep(0.01)
                continue
            t = time.perf_counter()
            try:
                pose = parse_packet(data)
            except ValueError as exc:
                msg = str(exc)
                self._reject(msg.split(":", 1)[0], msg)
            else:
                self._accept(self.calibration.to_display(pose), t, t)
            # counted only once the datagram is fully processed, so that wait_for(n) returning
            # True means the n-th datagram's pose (or its rejection) is already visible to poll()
            self.datagrams += 1

    def wait_for(self, count: int, timeout_s: float = 2.0) -> bool:
        """Block until ``count`` datagrams (valid or not) arrived and were processed, at most
        ``timeout_s``; True if they did (bounded: tests never hang on a lost datagram)."""
        end = time.perf_counter() + timeout_s
        while self.datagrams < count and time.perf_counter() < end:
            time.sleep(0.002)
        return self.datagrams >= count

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._sock.close()

    def label(self) -> str:
        return f"opentrack UDP {self.host}:{self.port}"

    def describe(self) -> dict:
        return {"kind": "opentrack-udp", "host": self.host, "port": self.port, "ipd_m": self.ipd_m,
                "stale_after_s": self.stale_after_s, "calibration": self.calibration.to_dict()}
