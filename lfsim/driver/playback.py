"""The playback engine: double-buffered mask sets, the sub-frame scheduler and frame statistics.

Independent of the window system: a :class:`Player` drives any backend with
``upload(slot, drive_set)`` and ``present(slot, t)`` (:mod:`lfsim.driver.gl`).

Timing model (``docs/driver.md``): frame ``n`` is due at ``t0 + n/fps``; the engine renders it,
then (without vsync) waits for the deadline, and takes that moment as its presentation (with
vsync the buffer swap blocks until the vertical blank instead, ``t0`` is the first swap's
return, and a swap that returns more than half a period early — vsync not in effect, as under
a virtual X server — is followed by a wait for the deadline, so playback never races). The player shows
sub-frame ``t = n mod T`` of the *current* set on both panels in the same frame. A submitted
set is uploaded into the slot that is not on screen as soon as the engine's thread sees it,
and becomes current only at the next cycle boundary (before a frame with t = 0), so a cycle
always shows T sub-frames of one complete set. A frame presented later than its deadline +
``miss_tolerance`` counts as a missed deadline; the schedule is then re-anchored at that frame
(the late sub-frame stayed on screen longer; none is skipped, so every cycle keeps its order).
"""

from __future__ import annotations

import math
import threading
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .drive import DriveSet, drive_set

__all__ = ["Player", "FrameStats", "SwapEvent", "VirtualClock", "DriverWarning", "NullBackend"]


class DriverWarning(UserWarning):
    """A mask set was refused (bad file, wrong resolution); the display keeps the last complete set."""


class VirtualClock:
    """A clock for deterministic runs: ``sleep_until`` advances time instead of waiting.

    ``frame_cost_s`` is added on every :meth:`tick` (the player calls it after each present) to
    model the time a frame takes to render.
    """

    def __init__(self, start_s: float = 0.0, frame_cost_s: float = 0.0):
        self.t = float(start_s)
        self.frame_cost_s = float(frame_cost_s)

    def __call__(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, float(t))

    def advance(self, dt: float) -> None:
        self.t += float(dt)

    def tick(self) -> None:
        self.t += self.frame_cost_s


class _RealClock:
    def __call__(self) -> float:
        return time.perf_counter()

    @staticmethod
    def sleep_until(t: float) -> None:
        while True:
            dt = t - time.perf_counter()
            if dt <= 0:
                return
            time.sleep(dt if dt > 0.002 else 0)     # spin the last 2 ms

    def tick(self) -> None:
        pass


@dataclass
class SwapEvent:
    """A mask set became current: ``first_photon_s`` is when its sub-frame 0 was presented."""

    serial: int
    source: str
    frame: int
    submitted_s: float
    uploaded_s: float
    first_photon_s: float
    meta: dict


@dataclass
class FrameStats:
    """Presented frames, missed deadlines and the jitter of the presentation intervals."""

    period_s: float
    presented: int = 0
    missed: int = 0
    cycles: int = 0
    swaps: int = 0
    refused: int = 0
    superseded: int = 0
    intervals: list = field(default_factory=list)

    def to_dict(self) -> dict:
        iv = np.asarray(self.intervals, dtype=np.float64)
        dev = iv - self.period_s
        return {"period_s": self.period_s, "presented": self.presented, "missed": self.missed, "cycles": self.cycles,
                "swaps": self.swaps, "refused": self.refused, "superseded": self.superseded,
                "mean_interval_s": float(iv.mean()) if iv.size else None,
                "achieved_hz": float(1.0 / iv.mean()) if iv.size and iv.mean() > 0 else None,
                "jitter_rms_s": float(np.sqrt(np.mean(dev ** 2))) if iv.size else None,
                "jitter_max_s": float(np.abs(dev).max()) if iv.size else None}


class NullBackend:
    """A backend that shows nothing: the engine's logic and timing without a window system
    (benchmarks of the compute path, tests of the loop).

    Parameters
    ----------
    panel_size : (W, H) int
        Output panel size in pixels.
    bit_depth : int
        Bits per channel the panels take.

    Attributes
    ----------
    slots : list of two DriveSet or None
        The set last uploaded into each of the two slots.
    """

    vsync = False

    def __init__(self, panel_size, bit_depth: int = 8):
        self.panel_size, self.bit_depth = tuple(panel_size), int(bit_depth)
        self.slots = [None, None]

    def upload(self, slot: int, dset) -> None:
        self.slots[slot] = dset

    def present(self, slot: int, t: int) -> None:
        pass


class Player:
    """Show mask sets on a backend, sub-frame by sub-frame, double-buffered.

    Parameters
    ----------
    backend : GLBackend-like
        ``panel_size``, ``bit_depth``, ``vsync``, ``upload(slot, dset)``, ``present(slot, t)``.
    fps : float
        Panel refresh rate (sub-frames per second).
    paced : bool
        Sleep until each frame's deadline (a backend with vsync is paced by the swap and is
        never slept for). False: present as fast as possible (tests, benchmarks).
    clock : callable
        Seconds; ``time.perf_counter`` by default, or a :class:`VirtualClock`.
    miss_tolerance : float
        Fraction of a period a frame may be late before it counts as missed.
    calibration : optional
        Drive calibration(s) for :meth:`submit_masks` / :meth:`submit_file`.
    on_swap : callable, optional
        Called with each :class:`SwapEvent` (on the engine's thread).
    on_frame : callable, optional
        Called after each present with ``(frame, t, serial, present_time_s)``.
    """

    def __init__(self, backend, *, fps: float = 144.0, paced: bool = True, clock=None, miss_tolerance: float = 0.5,
                 calibration=None, on_swap=None, on_frame=None):
        if not (fps > 0 and math.isfinite(fps)):
            raise ValueError(f"fps must be positive, got {fps!r}")
        self.backend = backend
        self.fps = float(fps)
        self.period_s = 1.0 / self.fps
        self.paced = bool(paced)
        self.clock = clock or _RealClock()
        self.miss_tolerance = float(miss_tolerance)
        self.calibration = calibration
        self.on_swap, self.on_frame = on_swap, on_frame
        self.stats = FrameStats(self.period_s)
        self.errors: list[str] = []
        self.swaps: list[SwapEvent] = []
        self._lock = threading.Lock()
        self._pending: tuple | None = None          # (DriveSet, submitted_s)
        self._current: DriveSet | None = None
        self._shown_slot = 0
        self._back: tuple | None = None             # (DriveSet, submitted_s, uploaded_s) in slot 1 - shown
        self._t = 0                                  # next sub-frame index
        self._frame = 0
        self._anchor: tuple[int, float] | None = None   # (frame, deadline of that frame)
        self._last_present: float | None = None

    # ------------------------------------------------------------------ input (any thread)
    def submit(self, dset: DriveSet) -> None:
        """Queue a drive set; it is shown from the next cycle boundary (a newer submit replaces it).

        Raises ValueError (and keeps showing the current set) if it does not fit the panels.
        """
        try:
            dset.check_fits(self.backend.panel_size, self.backend.bit_depth)
        except ValueError as exc:
            self._refuse(str(exc))
            raise
        with self._lock:
            if self._pending is not None:
                self.stats.superseded += 1
            self._pending = (dset, self.clock())

    def convert(self, masks, *, source: str = "", meta: dict | None = None) -> DriveSet:
        """Drive levels of :class:`~lfsim.masks.Masks` for these panels (refused with a
        ValueError, counted and warned, if they do not fit)."""
        try:
            if masks.display.bit_depth != self.backend.bit_depth:
                raise ValueError(f"{source or 'masks'}: display bit depth {masks.display.bit_depth} but the output "
                                 f"panels take {self.backend.bit_depth} bits")
            return drive_set(masks, self.calibration, source=source, meta=meta, panel_size=self.backend.panel_size)
        except ValueError as exc:
            self._refuse(str(exc))
            raise

    def submit_masks(self, masks, *, source: str = "", meta: dict | None = None) -> DriveSet:
        """Convert :class:`~lfsim.masks.Masks` to drive levels and :meth:`submit` them."""
        dset = self.convert(masks, source=source, meta=meta)
        self.submit(dset)
        return dset

    def submit_file(self, path) -> bool:
        """Load a mask file and submit it; on any error warn, count it and keep the current set.

        Returns True if the set was queued.
        """
        from ..io import load_masks
        try:
            masks = load_masks(path)
        except (ValueError, OSError) as exc:
            self._refuse(str(exc))
            return False
        try:
            self.submit_masks(masks, source=str(path))      # refuses (and warns) by itself
        except ValueError:
            return False
        return True

    def _refuse(self, msg: str) -> None:
        with self._lock:
            self.errors.append(msg)
            self.stats.refused += 1
        keep = "; still showing the last complete set" if self._current is not None else ""
        warnings.warn(f"lfsim drive: refused mask set: {msg}{keep}", DriverWarning, stacklevel=3)

    # ------------------------------------------------------------------ engine (the GL thread)
    @property
    def current(self) -> DriveSet | None:
        """The set on screen (None before the first swap)."""
        return self._current

    @property
    def next_subframe(self) -> int:
        return self._t

    def _upload_pending(self) -> None:
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is None:
            return
        dset, submitted = pending
        if self._back is not None:
            self.stats.superseded += 1               # uploaded but never shown
        back = 1 - self._shown_slot
        self.backend.upload(back, dset)
        self._back = (dset, submitted, self.clock())

    def step(self) -> bool:
        """Present one frame. Returns False if there is nothing to show yet."""
        self._upload_pending()
        cur = self._current
        T = cur.rank if cur is not None else 1
        swapped = None
        if self._t % T == 0 and self._back is not None:      # cycle boundary: swap in the complete set
            dset, submitted, uploaded = self._back
            self._back = None
            self._shown_slot = 1 - self._shown_slot
            self._current = cur = dset
            self._t = 0
            swapped = (dset, submitted, uploaded)
        if cur is None:
            return False
        t = self._t
        vsync = bool(getattr(self.backend, "vsync", False))
        if self._anchor is None and not vsync:
            self._anchor = (self._frame, self.clock())
        # with vsync the schedule is anchored at the first swap's return (a vertical blank), so
        # the phase of the blank within a period is not mistaken for lateness
        deadline = None if self._anchor is None else \
            self._anchor[1] + (self._frame - self._anchor[0]) * self.period_s
        self.backend.present(self._shown_slot, t)        # render (+ swap: blocks for vblank with vsync)
        self.clock.tick()
        if self.paced and deadline is not None:
            if not vsync:
                self.clock.sleep_until(deadline)          # headless / no vsync: hold until the deadline
            elif self.clock() < deadline - 0.5 * self.period_s:
                # the swap returned half a period early: vsync is not in effect (a virtual X
                # server, a driver override); pace by the clock instead of racing through
                self.clock.sleep_until(deadline)
        shown = self.clock()
        if deadline is None:
            self._anchor = (self._frame, shown)
            deadline = shown
        st = self.stats
        if self._last_present is not None:
            st.intervals.append(shown - self._last_present)
        self._last_present = shown
        if shown > deadline + self.miss_tolerance * self.period_s:
            st.missed += 1
            self._anchor = (self._frame, shown)                 # re-anchor the schedule here
        st.presented += 1
        if swapped is not None:
            dset, submitted, uploaded = swapped
            st.swaps += 1
            ev = SwapEvent(dset.serial, dset.source, self._frame, submitted, uploaded, shown, dset.meta)
            self.swaps.append(ev)
            if self.on_swap is not None:
                self.on_swap(ev)
        if self.on_frame is not None:
            self.on_frame(self._frame, t, cur.serial, shown)
        self._frame += 1
        self._t = (t + 1) % cur.rank
        if self._t == 0:
            st.cycles += 1
        return True

    def run(self, *, duration_s: float | None = None, frames: int | None = None, should_stop=None) -> FrameStats:
        """Present frames until ``duration_s`` passed, ``frames`` were shown, or ``should_stop()``."""
        if duration_s is None and frames is None and should_stop is None:
            raise ValueError("Player.run: give duration_s, frames or should_stop")
        start = self.clock()
        n = 0
        while True:
            if frames is not None and n >= frames:
                break
            if duration_s is not None and self.clock() - start >= duration_s:
                break
            if should_stop is not None and should_stop():
                break
            if not self.step():
                if self.paced:
                    self.clock.sleep_until(self.clock() + self.period_s)
                else:
                    break
            n += 1
        return self.stats
