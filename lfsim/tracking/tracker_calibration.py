"""Tracker → display calibration: where the tracker sits relative to the display.

A tracker reports head poses in its own frame (camera or tracking-space origin). The
calibration is the rigid transform of that frame in the display frame,

    p_display = R · p_tracker + t,        R_head,display = R · R_head,tracker

with ``R`` a proper rotation and ``t`` the tracker origin in display coordinates (metres). The
default (:meth:`TrackerCalibration.default`, named ``"viewer-75cm"``) maps the tracker origin
to the paper's viewing position, 75 cm in front of the display centre, so opentrack's
"centred" pose (0, 0, 0) is a viewer straight in front at 75 cm;
:meth:`TrackerCalibration.identity` is the identity (tracker frame = display frame).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import DEFAULT_VIEW_DISTANCE_M
from .pose import HeadPose, rotation_ypr

__all__ = ["TrackerCalibration"]


@dataclass(frozen=True)
class TrackerCalibration:
    """Pose of the tracker frame in the display frame.

    Parameters
    ----------
    rotation : (3, 3) float
        Rotation taking tracker-frame directions to display-frame directions (det = +1).
    translation_m : (3,) float
        Tracker origin in the display frame, metres.
    name : str
        Where it came from.
    """

    rotation: np.ndarray
    translation_m: tuple[float, float, float] = (0.0, 0.0, DEFAULT_VIEW_DISTANCE_M)
    name: str = "custom"

    def __post_init__(self):
        R = np.asarray(self.rotation, dtype=np.float64)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ValueError(f"tracker calibration '{self.name}': rotation must be a finite 3x3 matrix, "
                             f"got shape {R.shape}")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError(f"tracker calibration '{self.name}': rotation must be a proper rotation "
                             f"(orthonormal, det +1), got det {np.linalg.det(R):.6g}")
        t = np.asarray(self.translation_m, dtype=np.float64).reshape(-1)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise ValueError(f"tracker calibration '{self.name}': translation_m must be 3 finite numbers, "
                             f"got {self.translation_m!r}")
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "translation_m", tuple(float(v) for v in t))

    @classmethod
    def identity(cls) -> "TrackerCalibration":
        """The identity: the tracker reports display-frame poses (no rotation, no offset)."""
        return cls(np.eye(3), (0.0, 0.0, 0.0), "identity")

    @classmethod
    def default(cls) -> "TrackerCalibration":
        """``"viewer-75cm"``: tracker axes parallel to the display's, tracker origin at the
        paper's viewing position 75 cm in front of the display centre (``translation_m`` =
        (0, 0, 0.75) m), so a tracker's centred pose (0, 0, 0) is a viewer straight in front."""
        return cls(np.eye(3), (0.0, 0.0, DEFAULT_VIEW_DISTANCE_M), "viewer-75cm")

    @classmethod
    def translation(cls, translation_m, *, name: str = "translation") -> "TrackerCalibration":
        """Tracker axes parallel to the display's, tracker origin at ``translation_m`` (metres)."""
        return cls(np.eye(3), tuple(translation_m), name)

    @classmethod
    def from_ypr(cls, translation_m, yaw_deg: float = 0.0, pitch_deg: float = 0.0, roll_deg: float = 0.0,
                 *, name: str = "ypr") -> "TrackerCalibration":
        """Tracker frame rotated by yaw/pitch/roll (the head-pose convention of :mod:`.pose`)."""
        return cls(rotation_ypr(yaw_deg, pitch_deg, roll_deg), tuple(translation_m), name)

    # ------------------------------------------------------------------ mapping
    def to_display(self, pose: HeadPose) -> HeadPose:
        """Map a tracker-frame pose into the display frame."""
        p = self.rotation @ pose.position + np.asarray(self.translation_m)
        return HeadPose.from_rotation(p, self.rotation @ pose.rotation)

    def to_tracker(self, pose: HeadPose) -> HeadPose:
        """Inverse of :meth:`to_display`."""
        p = self.rotation.T @ (pose.position - np.asarray(self.translation_m))
        return HeadPose.from_rotation(p, self.rotation.T @ pose.rotation)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict:
        return {"name": self.name, "rotation": self.rotation.tolist(), "translation_m": list(self.translation_m)}

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "tracker calibration") -> "TrackerCalibration":
        if not isinstance(d, dict):
            raise ValueError(f"{source}: expected an object, got {type(d).__name__}")
        unknown = set(d) - {"name", "rotation", "translation_m", "ypr_deg"}
        if unknown:
            raise ValueError(f"{source}: unknown field(s) {sorted(unknown)}")
        if "translation_m" not in d:
            raise ValueError(f"{source}: missing field 'translation_m'")
        if "rotation" in d and "ypr_deg" in d:
            raise ValueError(f"{source}: give either 'rotation' or 'ypr_deg', not both")
        try:
            if "ypr_deg" in d:
                y, p, r = (float(v) for v in d["ypr_deg"])
                if not all(math.isfinite(v) for v in (y, p, r)):
                    raise ValueError("non-finite angle")
                R = rotation_ypr(y, p, r)
            else:
                R = np.asarray(d.get("rotation", np.eye(3)), dtype=np.float64)
            return cls(R, tuple(d["translation_m"]), str(d.get("name", source)))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path) -> "TrackerCalibration":
        """Read a JSON file ``{"translation_m": [x, y, z], "ypr_deg": [y, p, r]}`` (or ``rotation``)."""
        path = Path(path)
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from None
        return cls.from_dict(d, source=str(path))
