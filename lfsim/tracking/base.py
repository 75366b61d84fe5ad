"""The tracker interface shared by the opentrack receiver and the simulated tracker.

A :class:`Tracker` is polled by the live loop; :meth:`Tracker.poll` returns the newest
:class:`TrackerReading` (display frame) or ``None`` before the first valid sample. A tracker that
stops delivering samples keeps returning its last pose with ``stale = True`` once the pose is
older than ``stale_after_s``; ``new`` tells whether a sample arrived since the previous poll.
"""

from __future__ import annotations

import math
import threading
import time
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from .._console import LfsimWarning
from ..geometry import DEFAULT_IPD_M, check_eyes
from .pose import HeadPose, eyes_from_pose

__all__ = ["Tracker", "TrackerReading", "TrackerStats", "TrackerWarning"]


class TrackerWarning(LfsimWarning):
    """A tracker sample was rejected (malformed packet, implausible pose, eyes too near the
    display) or the tracker went silent."""


@dataclass(frozen=True)
class TrackerReading:
    """One tracker sample mapped into the display frame.

    Attributes
    ----------
    seq : int
        Index of the sample (counts valid samples from 0).
    pose : HeadPose
        Head pose, display frame (metres, degrees).
    eyes : (2, 3) float64
        Left and right eye points, display frame, metres.
    capture_time_s : float
        When the pose was true (tracker clock = the host's ``time.perf_counter`` base); for a
        network tracker that does not say, the arrival time.
    arrival_time_s : float
        When the sample reached lfsim.
    poll_time_s : float
        When this reading was returned by :meth:`Tracker.poll`.
    new : bool
        A sample arrived since the previous poll.
    stale : bool
        The pose is older than the tracker's ``stale_after_s`` (the tracker went silent or
        dropped out); the pose is the last one held.
    """

    seq: int
    pose: HeadPose
    eyes: np.ndarray
    capture_time_s: float
    arrival_time_s: float
    poll_time_s: float
    new: bool
    stale: bool

    @property
    def age_s(self) -> float:
        """Time since the pose was captured, seconds (at the poll)."""
        return self.poll_time_s - self.capture_time_s

    def to_dict(self) -> dict:
        return {"seq": self.seq, **self.pose.to_dict(), "eyes_m": np.asarray(self.eyes).tolist(),
                "capture_time_s": self.capture_time_s, "arrival_time_s": self.arrival_time_s,
                "poll_time_s": self.poll_time_s, "new": self.new, "stale": self.stale}


@dataclass
class TrackerStats:
    """Counters of a tracker: accepted and rejected samples by reason, stale episodes."""

    accepted: int = 0
    rejected: dict = field(default_factory=dict)
    stale_episodes: int = 0

    @property
    def rejected_total(self) -> int:
        return int(sum(self.rejected.values()))

    def to_dict(self) -> dict:
        return {"accepted": self.accepted, "rejected": dict(self.rejected), "rejected_total": self.rejected_total,
                "stale_episodes": self.stale_episodes}


class Tracker(ABC):
    """Base class: holds the newest pose, derives eyes, flags stale poses, counts rejections.

    Parameters
    ----------
    ipd_m : float
        Interpupillary distance, metres.
    stale_after_s : float
        A pose older than this (at a poll) is flagged stale.
    eye_offset_m : (3,) float
        Tracked point → mid-eye offset, head frame, metres.
    clock : callable
        Monotonic clock in seconds (default ``time.perf_counter``).
    display : Display, optional
        The display the poses are used for: samples whose eyes it cannot show (nearer than one
        layer gap, :func:`lfsim.geometry.check_eyes`) are rejected (reason ``eyes-too-near``)
        and the last valid pose is held. :class:`lfsim.driver.LiveLoop` sets it.
    """

    #: Warn on the first rejection of each kind and then every ``warn_every``-th.
    warn_every = 100

    def __init__(self, *, ipd_m: float = DEFAULT_IPD_M, stale_after_s: float = 0.25,
                 eye_offset_m=(0.0, 0.0, 0.0), clock=time.perf_counter, display=None):
        if not (ipd_m > 0 and math.isfinite(ipd_m)):
            raise ValueError(f"tracker: ipd must be positive, got {ipd_m!r} m")
        if not (stale_after_s > 0):
            raise ValueError(f"tracker: stale_after_s must be positive, got {stale_after_s!r}")
        self.ipd_m = float(ipd_m)
        self.stale_after_s = float(stale_after_s)
        self.eye_offset_m = tuple(float(v) for v in eye_offset_m)
        self.clock = clock
        self.display = display
        self.stats = TrackerStats()
        self._lock = threading.Lock()
        self._latest: tuple | None = None       # (seq, pose, eyes, capture, arrival)
        self._last_polled_seq = -1
        self._was_stale = False
        self._listeners: list = []

    def add_listener(self, fn) -> None:
        """Call ``fn(sample: dict)`` for every accepted sample, on the thread that receives it
        (for recording the full tracker stream; the live loop itself only sees the newest)."""
        self._listeners.append(fn)

    # ------------------------------------------------------------------ for subclasses
    def _accept(self, pose: HeadPose, capture_time_s: float, arrival_time_s: float) -> bool:
        """Store a display-frame pose; returns False (and counts a rejection) if its eyes are invalid."""
        try:
            eyes = eyes_from_pose(pose, self.ipd_m, eye_offset_m=self.eye_offset_m)
        except ValueError as exc:
            self._reject("eyes-behind-display", str(exc))
            return False
        if self.display is not None:
            try:
                check_eyes(eyes, name="tracked eyes", display=self.display)
            except ValueError as exc:
                self._reject("eyes-too-near", str(exc))
                return False
        with self._lock:
            seq = 0 if self._latest is None else self._latest[0] + 1
            self._latest = (seq, pose, eyes, float(capture_time_s), float(arrival_time_s))
            self.stats.accepted += 1
        if self._listeners:
            sample = {"seq": seq, **pose.to_dict(), "eyes_m": eyes.tolist(), "capture_time_s": float(capture_time_s),
                      "arrival_time_s": float(arrival_time_s), "stale": False}
            for fn in self._listeners:
                fn(sample)
        return True

    def _reject(self, reason: str, detail: str) -> None:
        with self._lock:
            n = self.stats.rejected.get(reason, 0) + 1
            self.stats.rejected[reason] = n
        if n == 1 or n % self.warn_every == 0:
            warnings.warn(f"{type(self).__name__}: rejected sample ({reason}, {n} so far): {detail}",
                          TrackerWarning, stacklevel=3)

    # ------------------------------------------------------------------ interface
    def _update(self, now: float) -> None:
        """Bring the tracker up to time ``now`` (simulated trackers generate samples here)."""

    def poll(self, now: float | None = None) -> TrackerReading | None:
        """The newest reading at time ``now`` (default: the clock), or None before any sample."""
        now = self.clock() if now is None else float(now)
        self._update(now)
        with self._lock:
            latest = self._latest
        if latest is None:
            return None
        seq, pose, eyes, cap, arr = latest
        new = seq != self._last_polled_seq
        self._last_polled_seq = seq
        stale = (now - arr) > self.stale_after_s
        if stale and not self._was_stale:
            self.stats.stale_episodes += 1
            warnings.warn(f"{type(self).__name__}: no sample for {now - arr:.3f} s "
                          f"(> {self.stale_after_s:g} s); holding the last pose", TrackerWarning, stacklevel=2)
        self._was_stale = stale
        return TrackerReading(seq, pose, eyes.copy(), cap, arr, now, new, stale)

    def close(self) -> None:
        """Release resources (sockets, threads)."""

    def label(self) -> str:
        """Short name for messages, e.g. ``"opentrack UDP 127.0.0.1:4242"``."""
        return type(self).__name__

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @abstractmethod
    def describe(self) -> dict:
        """JSON-serialisable description (kind and settings) for recordings."""
