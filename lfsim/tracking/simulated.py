"""A simulated tracker replaying a head path with noise, dropouts and latency.

A :class:`HeadPath` is a time series of true head poses in the display frame (a CSV or JSON
file, or built in code). :class:`SimulatedTracker` samples it at ``rate_hz``: the sample
captured at path time ``τ_k = k / rate_hz`` carries the true pose at ``τ_k`` plus Gaussian
noise and is *delivered* ``latency_s`` later; no samples are captured inside dropout windows,
so the tracker holds its last pose (and flags it stale once it is older than ``stale_after_s``).
Everything is seeded, and the tracker is driven by the ``now`` passed to :meth:`poll`, so a
simulation is reproducible in virtual time.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import DEFAULT_VIEW_DISTANCE_M
from .base import Tracker
from .pose import HeadPose

__all__ = ["HeadPath", "SimulatedTracker"]

_COLUMNS = ("t_s", "x_m", "y_m", "z_m", "yaw_deg", "pitch_deg", "roll_deg")


@dataclass(frozen=True)
class HeadPath:
    """True head poses over time, display frame.

    Parameters
    ----------
    times_s : (K,) float
        Strictly increasing sample times, seconds (path time, 0 = start).
    poses : (K, 6) float
        x, y, z (metres), yaw, pitch, roll (degrees) at each time.
    """

    times_s: np.ndarray
    poses: np.ndarray

    def __post_init__(self):
        t = np.asarray(self.times_s, dtype=np.float64).reshape(-1)
        p = np.asarray(self.poses, dtype=np.float64)
        if p.ndim != 2 or p.shape != (t.size, 6):
            raise ValueError(f"head path: poses must be ({t.size}, 6) (x, y, z m, yaw, pitch, roll deg), got {p.shape}")
        if t.size < 1 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ValueError("head path: needs at least one sample and only finite values")
        if np.any(np.diff(t) <= 0):
            k = int(np.nonzero(np.diff(t) <= 0)[0][0])
            raise ValueError(f"head path: times must increase strictly (t[{k}] = {t[k]} s, t[{k + 1}] = {t[k + 1]} s)")
        if np.any(p[:, 2] <= 0):
            k = int(np.nonzero(p[:, 2] <= 0)[0][0])
            raise ValueError(f"head path: sample {k} has z = {p[k, 2]} m (the head must be in front of the display)")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "poses", p)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1] - self.times_s[0])

    def at(self, t) -> np.ndarray:
        """Linearly interpolated pose(s) ``(..., 6)`` at path time(s) ``t`` (held beyond the ends)."""
        t = np.asarray(t, dtype=np.float64)
        out = np.stack([np.interp(t, self.times_s, self.poses[:, j]) for j in range(6)], axis=-1)
        return out

    def pose_at(self, t: float) -> HeadPose:
        return HeadPose.from_array(self.at(float(t)))

    def speed_m_s(self) -> float:
        """Peak speed of the head point along the path, metres per second."""
        if self.times_s.size < 2:
            return 0.0
        v = np.linalg.norm(np.diff(self.poses[:, :3], axis=0), axis=1) / np.diff(self.times_s)
        return float(v.max())

    # ------------------------------------------------------------------ construction
    @classmethod
    def static(cls, position_m=(0.0, 0.0, DEFAULT_VIEW_DISTANCE_M), duration_s: float = 1.0) -> "HeadPath":
        p = np.array([[*position_m, 0, 0, 0]] * 2, dtype=np.float64)
        return cls(np.array([0.0, duration_s]), p)

    @classmethod
    def sweep(cls, amplitude_m: float = 0.05, period_s: float = 2.0, duration_s: float = 2.0, *,
              distance_m: float = DEFAULT_VIEW_DISTANCE_M, samples: int = 241, axis: int = 0) -> "HeadPath":
        """A sinusoidal sweep ``amplitude·sin(2πt/period)`` along one axis (0 = x) at ``distance_m``."""
        t = np.linspace(0.0, duration_s, samples)
        p = np.zeros((samples, 6))
        p[:, 2] = distance_m
        p[:, axis] += amplitude_m * np.sin(2 * math.pi * t / period_s)
        return cls(t, p)

    @classmethod
    def load(cls, path) -> "HeadPath":
        """Read a path file.

        ``.csv``: a header line naming the columns ``t_s, x_m, y_m, z_m`` and optionally
        ``yaw_deg, pitch_deg, roll_deg`` (missing angles are 0). ``.json``: an object with the
        same keys mapping to lists, or ``{"samples": [{"t_s": .., "x_m": .., ...}, ...]}``.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"head path file not found: {path}")
        if not path.is_file():
            raise ValueError(f"{path}: head path must be a file (.csv or .json), not a directory")
        suffix = path.suffix.lower()
        if suffix not in (".csv", ".json"):
            raise ValueError(f"{path}: head path files are .csv or .json, got '{suffix}'")
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
        if suffix == ".csv":
            try:
                rows = list(csv.DictReader(text.splitlines()))
            except csv.Error as exc:
                raise ValueError(f"{path}: not a valid CSV file ({exc})") from None
            cols = {k: [r.get(k) for r in rows] for k in _COLUMNS}
        else:
            try:
                d = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}: not valid JSON ({exc})") from None
            if isinstance(d, dict) and "samples" in d:
                if not isinstance(d["samples"], list) or not all(isinstance(v, dict) for v in d["samples"]):
                    raise ValueError(f"{path}: field 'samples' must be a list of objects "
                                     '{"t_s": .., "x_m": .., "y_m": .., "z_m": .., ...}')
                cols = {k: [v.get(k) for v in d["samples"]] for k in _COLUMNS}
            elif isinstance(d, dict):
                cols = {k: d.get(k) for k in _COLUMNS}
                for k, v in cols.items():
                    if v is not None and not isinstance(v, list):
                        raise ValueError(f"{path}: field '{k}' must be a list of numbers, got {type(v).__name__}")
            else:
                raise ValueError(f"{path}: expected a JSON object")
        for k in ("t_s", "x_m", "y_m", "z_m"):
            if cols.get(k) is None or any(v is None or v == "" for v in cols[k]):
                raise ValueError(f"{path}: column '{k}' is missing or has empty entries")
        n = len(cols["t_s"])
        data = np.zeros((n, len(_COLUMNS)))
        for j, k in enumerate(_COLUMNS):
            col = cols.get(k)
            if col is None or all(v in (None, "") for v in col):
                continue                                   # optional angle column absent: 0
            if len(col) != n or any(v in (None, "") for v in col):
                raise ValueError(f"{path}: column '{k}' has missing entries")
            try:
                data[:, j] = [float(v) for v in col]
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path}: column '{k}': non-numeric entry ({exc})") from None
        try:
            return cls(data[:, 0], data[:, 1:])
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    def save(self, path) -> None:
        """Write a ``.csv`` path file (atomically)."""
        from .._files import atomic_write_text
        lines = [",".join(_COLUMNS)]
        lines += [",".join(repr(float(v)) for v in (t, *p)) for t, p in zip(self.times_s, self.poses)]
        atomic_write_text(path, "\n".join(lines) + "\n")


class SimulatedTracker(Tracker):
    """Replay a :class:`HeadPath` as a tracker would report it.

    Parameters
    ----------
    path : HeadPath
        True head poses (display frame).
    rate_hz : float
        Sample rate of the tracker.
    latency_s : float
        Delay from capture to delivery.
    noise_m : float
        Standard deviation of the position noise per axis, metres.
    noise_deg : float
        Standard deviation of the angle noise, degrees.
    dropouts : list of (start_s, end_s)
        Path-time windows in which no sample is captured.
    dropout_rate_hz, dropout_s : float
        Additional random dropouts: a Poisson process of this rate, each ``dropout_s`` long.
    start_s : float
        Clock time at which path time 0 occurs (default: the clock at construction).
    seed : int
        Seed for noise and random dropouts.
    **kw
        :class:`~lfsim.tracking.base.Tracker` options (``ipd_m``, ``stale_after_s``, ``clock``).
    """

    def __init__(self, path: HeadPath, *, rate_hz: float = 60.0, latency_s: float = 0.0, noise_m: float = 0.0,
                 noise_deg: float = 0.0, dropouts=(), dropout_rate_hz: float = 0.0, dropout_s: float = 0.2,
                 start_s: float | None = None, seed: int = 0, **kw):
        super().__init__(**kw)
        for name, v in (("rate_hz", rate_hz),):
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"simulated tracker: {name} must be positive, got {v!r}")
        for name, v in (("latency_s", latency_s), ("noise_m", noise_m), ("noise_deg", noise_deg),
                        ("dropout_rate_hz", dropout_rate_hz), ("dropout_s", dropout_s)):
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"simulated tracker: {name} must be >= 0, got {v!r}")
        self.path = path
        self.rate_hz, self.latency_s = float(rate_hz), float(latency_s)
        self.noise_m, self.noise_deg = float(noise_m), float(noise_deg)
        self.seed = int(seed)
        self.start_s = self.clock() if start_s is None else float(start_s)
        windows = [(float(a), float(b)) for a, b in dropouts]
        for a, b in windows:
            if not b > a:
                raise ValueError(f"simulated tracker: dropout window ({a}, {b}) s must have end > start")
        rng = np.random.default_rng([self.seed, 1])
        if dropout_rate_hz > 0:
            t = 0.0
            horizon = path.times_s[-1] + 600.0             # sessions may run past the path's end
            while True:
                t += rng.exponential(1.0 / dropout_rate_hz)
                if t > horizon:
                    break
                windows.append((t, t + dropout_s))
        self.dropouts = sorted(windows)
        self._drop_starts = np.array([a for a, _ in self.dropouts])
        self._drop_ends = np.maximum.accumulate(np.array([b for _, b in self.dropouts])) if windows else np.zeros(0)
        self.dropout_rate_hz, self.dropout_s = float(dropout_rate_hz), float(dropout_s)
        self._next_k = 0

    def in_dropout(self, tau: float) -> bool:
        """Whether path time ``tau`` lies in a dropout window."""
        i = int(np.searchsorted(self._drop_starts, tau, side="right")) - 1
        return i >= 0 and tau < self._drop_ends[i]

    def _noisy(self, k: int, tau: float) -> HeadPose:
        p = self.path.at(tau)
        rng = np.random.default_rng([self.seed, 0, k])      # per-sample stream: order-independent
        p[:3] += rng.normal(0.0, self.noise_m, 3) if self.noise_m > 0 else 0.0
        p[3:] += rng.normal(0.0, self.noise_deg, 3) if self.noise_deg > 0 else 0.0
        return HeadPose.from_array(p)

    def _update(self, now: float) -> None:
        tau_now = now - self.start_s - self.latency_s        # newest capture time that has arrived
        while self._next_k / self.rate_hz <= tau_now + 1e-12:
            k = self._next_k
            self._next_k += 1
            tau = k / self.rate_hz
            if self.in_dropout(tau):
                continue
            self._accept(self._noisy(k, tau), self.start_s + tau, self.start_s + tau + self.latency_s)

    def true_pose(self, clock_time_s: float) -> HeadPose:
        """The true head pose at clock time ``clock_time_s``."""
        return self.path.pose_at(clock_time_s - self.start_s)

    def label(self) -> str:
        return f"simulated ({self.rate_hz:g} Hz, {self.path.duration_s:g} s path)"

    def describe(self) -> dict:
        return {"kind": "simulated", "rate_hz": self.rate_hz, "latency_s": self.latency_s, "noise_m": self.noise_m,
                "noise_deg": self.noise_deg, "dropouts": [list(w) for w in self.dropouts if w[0] <= self.path.times_s[-1]],
                "dropout_rate_hz": self.dropout_rate_hz, "dropout_s": self.dropout_s, "seed": self.seed,
                "start_s": self.start_s, "ipd_m": self.ipd_m, "stale_after_s": self.stale_after_s,
                "path": {"t_s": self.path.times_s.tolist(), "poses": self.path.poses.tolist()}}
