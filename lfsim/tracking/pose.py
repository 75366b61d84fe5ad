"""Head poses and the eyes they carry.

Convention (``docs/driver.md`` "Tracker protocol"): a head pose is a position (metres, display
frame) and three angles in degrees. With all angles zero the viewer looks along −z (at the
display), the head's right axis is +x and its up axis is +y. The head orientation is

    R_head = R_y(−yaw) · R_x(pitch) · R_z(−roll)

so positive **yaw** turns the face toward +x (as :func:`lfsim.geometry.eyes_from_head`),
positive **pitch** looks up and positive **roll** tilts the head to its right (the right eye
moves down). The eyes sit at ``mid ± (ipd/2)·R_head·x̂`` with ``mid = position +
R_head·eye_offset`` (the offset from the tracked point to the point between the eyes, head
frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import DEFAULT_IPD_M, check_eyes

__all__ = ["HeadPose", "rotation_ypr", "ypr_from_rotation", "eyes_from_pose"]


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_ypr(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Head orientation ``(3, 3)`` float64 from yaw, pitch, roll in degrees (module convention)."""
    return _ry(-math.radians(yaw_deg)) @ _rx(math.radians(pitch_deg)) @ _rz(-math.radians(roll_deg))


def ypr_from_rotation(R) -> tuple[float, float, float]:
    """Inverse of :func:`rotation_ypr`: (yaw, pitch, roll) in degrees, pitch in [−90, 90]."""
    R = np.asarray(R, dtype=np.float64).reshape(3, 3)
    # R = Ry(a) Rx(b) Rz(c) with a = -yaw, b = pitch, c = -roll:
    # R[1,2] = -sin b, R[0,2] = sin a cos b, R[2,2] = cos a cos b, R[1,0] = cos b sin c, R[1,1] = cos b cos c
    b = math.asin(max(-1.0, min(1.0, -R[1, 2])))
    a = math.atan2(R[0, 2], R[2, 2])
    c = math.atan2(R[1, 0], R[1, 1])
    return -math.degrees(a), math.degrees(b), -math.degrees(c)


@dataclass(frozen=True)
class HeadPose:
    """A head pose in some frame.

    Parameters
    ----------
    position_m : (3,) float
        Tracked head point, metres.
    yaw_deg, pitch_deg, roll_deg : float
        Orientation, degrees (module convention).
    """

    position_m: tuple[float, float, float]
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self):
        p = tuple(float(v) for v in np.asarray(self.position_m, dtype=np.float64).reshape(3))
        object.__setattr__(self, "position_m", p)
        vals = p + (self.yaw_deg, self.pitch_deg, self.roll_deg)
        if not all(math.isfinite(float(v)) for v in vals):
            raise ValueError(f"HeadPose must be finite, got position {p} m, "
                             f"angles {(self.yaw_deg, self.pitch_deg, self.roll_deg)} deg")
        for k in ("yaw_deg", "pitch_deg", "roll_deg"):
            object.__setattr__(self, k, float(getattr(self, k)))

    @property
    def rotation(self) -> np.ndarray:
        """Orientation matrix ``(3, 3)``: columns are the head's right, up and backward axes."""
        return rotation_ypr(self.yaw_deg, self.pitch_deg, self.roll_deg)

    @property
    def position(self) -> np.ndarray:
        """``(3,)`` float64 metres."""
        return np.asarray(self.position_m, dtype=np.float64)

    def as_array(self) -> np.ndarray:
        """``(6,)`` float64: x, y, z (metres), yaw, pitch, roll (degrees)."""
        return np.array([*self.position_m, self.yaw_deg, self.pitch_deg, self.roll_deg])

    @classmethod
    def from_array(cls, a) -> "HeadPose":
        a = np.asarray(a, dtype=np.float64).reshape(6)
        return cls(tuple(a[:3]), float(a[3]), float(a[4]), float(a[5]))

    @classmethod
    def from_rotation(cls, position_m, R) -> "HeadPose":
        y, p, r = ypr_from_rotation(R)
        return cls(tuple(np.asarray(position_m, dtype=np.float64).reshape(3)), y, p, r)

    def to_dict(self) -> dict:
        return {"position_m": list(self.position_m), "yaw_deg": self.yaw_deg,
                "pitch_deg": self.pitch_deg, "roll_deg": self.roll_deg}

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "pose") -> "HeadPose":
        try:
            return cls(tuple(d["position_m"]), float(d.get("yaw_deg", 0.0)), float(d.get("pitch_deg", 0.0)),
                       float(d.get("roll_deg", 0.0)))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{source}: bad head pose {d!r} ({exc})") from None


def eyes_from_pose(pose: HeadPose, ipd_m: float = DEFAULT_IPD_M, *, eye_offset_m=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Left and right eye points ``(2, 3)`` float64, metres, in the frame of ``pose``.

    Parameters
    ----------
    pose : HeadPose
        Head pose (display frame for eyes usable by the factorization).
    ipd_m : float
        Interpupillary distance, metres.
    eye_offset_m : (3,) float
        Offset from the tracked head point to the midpoint between the eyes, head frame, metres.

    Raises ValueError if an eye would lie at or behind the display plane.
    """
    if not (ipd_m > 0 and math.isfinite(ipd_m)):
        raise ValueError(f"ipd must be positive, got {ipd_m!r} m")
    R = pose.rotation
    mid = pose.position + R @ np.asarray(eye_offset_m, dtype=np.float64).reshape(3)
    right = R[:, 0]
    return check_eyes(np.stack([mid - 0.5 * ipd_m * right, mid + 0.5 * ipd_m * right]), name="tracked eyes")
