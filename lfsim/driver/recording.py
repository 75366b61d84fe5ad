"""Recordings of live sessions and their replay ("what did the viewer see?").

A recording is a folder (``docs/driver.md`` "Recording format")::

    session.json        format "lfsim-recording" v1: display, target source, tracker
                        description (a simulated tracker includes its true head path),
                        factorization settings, frame rate; "summary" added at close
    tracker.jsonl       one JSON object per accepted tracker sample, plus one per stale
                        episode start ("event": "stale")
    updates.jsonl       one per live update: eyes, cone, latency parts, mask file
    swaps.jsonl         one per mask set shown: serial, first-photon time, live update index
    masks/update_NNNNNN.exr   the masks of each update (lfsim.io.save_masks; every n-th)

:func:`replay` re-simulates the session: at each evaluation time it takes the mask set that
was on screen, the **true** eye positions (the simulated tracker's path; for a real tracker the
recorded poses, flagged as such, or a head path you supply), simulates the perceived views
(ideal stack = :func:`lfsim.factorization.reconstruct`, or a :mod:`lfsim.stack` model), and
compares them with the targets rendered for the true eyes: PSNR per frame and eye, and flicker.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._files import atomic_write_json
from ..geometry import Display

__all__ = ["Recorder", "replay", "ReplayReport", "RECORDING_FORMAT", "RECORDING_VERSION", "load_recording"]

RECORDING_FORMAT, RECORDING_VERSION = "lfsim-recording", 1


class Recorder:
    """Write a live session into ``folder`` (created; must be empty or not exist).

    Parameters
    ----------
    folder : path
    session : dict
        Settings to store in ``session.json`` (display, source, tracker, rank, ...).
    masks_every : int
        Save the masks of every n-th update (0: none; replay then cannot re-simulate).
    """

    def __init__(self, folder, session: dict, *, masks_every: int = 1):
        self.folder = Path(folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise ValueError(f"recording folder {self.folder} exists and is not empty")
        (self.folder / "masks").mkdir(parents=True, exist_ok=True)
        self.masks_every = int(masks_every)
        self.session = {"format": RECORDING_FORMAT, "version": RECORDING_VERSION,
                        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **session}
        atomic_write_json(self.folder / "session.json", self.session)
        self._lock = threading.Lock()
        self._files = {k: open(self.folder / f"{k}.jsonl", "a", encoding="utf-8")
                       for k in ("tracker", "updates", "swaps")}
        self._stale = False
        self._saved: set[int] = set()          # updates whose mask file is complete on disk
        self._held: dict[int, list] = {}       # update index -> log lines waiting for its mask file
        self.closed = False

    def _write(self, kind: str, obj: dict) -> None:
        """Append one line and flush it, so that a killed session loses at most a torn last line."""
        with self._lock:
            if not self.closed:
                self._write_locked(kind, obj)

    def _write_locked(self, kind: str, obj: dict) -> None:
        fh = self._files[kind]
        fh.write(json.dumps(obj, allow_nan=False) + "\n")
        fh.flush()

    def _write_after_masks(self, index, kind: str, obj: dict) -> None:
        """Write a log line about update ``index`` once its mask file is complete (at once if it
        has none or it is already saved): a line never refers to a mask file still being written."""
        with self._lock:
            if self.closed:
                return
            if index is None or self._masks_name(index) is None or index in self._saved:
                self._write_locked(kind, obj)
            else:
                self._held.setdefault(index, []).append((kind, obj))

    def record_sample(self, sample: dict) -> None:
        """One accepted tracker sample (:meth:`lfsim.tracking.Tracker.add_listener`)."""
        self._write("tracker", sample)

    def record_reading(self, r) -> None:
        """A polled reading: written only when it starts a stale episode (samples come from
        :meth:`record_sample`)."""
        if r.stale and not self._stale:
            d = r.to_dict()
            d["event"] = "stale"
            self._write("tracker", d)
        self._stale = r.stale

    def _masks_name(self, index: int) -> str | None:
        if self.masks_every and index % self.masks_every == 0:
            return f"masks/update_{index:06d}.exr"
        return None

    def record_masks(self, update, masks) -> None:
        """Save the masks of an update (atomically: temp file, then rename), then write the log
        lines about it that were held back until the file is complete (its swap and update
        lines: the masks are saved after the submit, so the swap may come first)."""
        name = self._masks_name(update.index)
        if name is None:
            return
        from ..io import save_masks
        save_masks(self.folder / name, masks, compression="zip")
        with self._lock:
            self._saved.add(update.index)
            held = self._held.pop(update.index, [])
            if not self.closed:
                for kind, obj in held:
                    self._write_locked(kind, obj)

    def record_update(self, update) -> None:
        d = update.to_dict()
        d["masks_file"] = self._masks_name(update.index)
        self._write_after_masks(update.index, "updates", d)

    def record_swap(self, ev) -> None:
        ui = ev.meta.get("live_update")
        self._write_after_masks(ui, "swaps", {"serial": ev.serial, "source": ev.source, "frame": ev.frame,
                                              "submitted_s": ev.submitted_s, "uploaded_s": ev.uploaded_s,
                                              "first_photon_s": ev.first_photon_s, "live_update": ui})

    def close(self, summary: dict | None = None, pending_updates=()) -> None:
        """Write updates that were never shown, the summary, and close the files.

        Lines still held for a mask file that was never written (the session stopped between a
        submit and the save) are written with ``masks_file`` = null: replay then uses the
        previous saved set for that time, as for ``masks_every`` > 1.
        """
        for up in pending_updates:
            if up.first_photon_s is None:
                self.record_update(up)
        with self._lock:
            for index in sorted(self._held):
                for kind, obj in self._held[index]:
                    if kind == "updates":
                        obj = {**obj, "masks_file": None}
                    self._write_locked(kind, obj)
            self._held.clear()
            self.closed = True
            for fh in self._files.values():
                fh.close()
        if summary is not None:
            self.session["summary"] = summary
            atomic_write_json(self.folder / "session.json", self.session)


def _jsonl(path: Path) -> list[dict]:
    """The objects of a ``.jsonl`` log; a torn last line (a session killed mid-write: no final
    newline) is ignored, a bad line anywhere else is an error naming the file and line."""
    if not path.exists():
        return []
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    lines = text.split("\n")
    torn = lines.pop()                     # "" after a final newline, else an unfinished line
    out = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            obj = None
        if not isinstance(obj, dict):
            raise ValueError(f"{path}: line {i + 1} is not a JSON object")
        out.append(obj)
    if torn.strip():
        try:
            obj = json.loads(torn)
        except json.JSONDecodeError:
            obj = None
        if isinstance(obj, dict):
            out.append(obj)                # complete, only its newline missing
    return out


def load_recording(folder) -> dict:
    """Read a recording folder: ``{"session", "tracker", "updates", "swaps", "folder"}``."""
    folder = Path(folder)
    sp = folder / "session.json"
    if not sp.exists():
        raise FileNotFoundError(f"{folder}: not a recording (no session.json)")
    try:
        session = json.loads(sp.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{sp}: not valid JSON ({exc})") from None
    if session.get("format") != RECORDING_FORMAT:
        raise ValueError(f"{sp}: field 'format' is {session.get('format')!r}, expected {RECORDING_FORMAT!r}")
    ver = session.get("version")
    if not isinstance(ver, int) or ver < 1 or ver > RECORDING_VERSION:
        raise ValueError(f"{sp}: field 'version' = {ver!r}; this lfsim reads {RECORDING_FORMAT} up to version "
                         f"{RECORDING_VERSION}")
    return {"folder": folder, "session": session, "tracker": _jsonl(folder / "tracker.jsonl"),
            "updates": _jsonl(folder / "updates.jsonl"), "swaps": _jsonl(folder / "swaps.jsonl")}


@dataclass
class ReplayReport:
    """What the viewer saw, frame by frame.

    Attributes
    ----------
    times_s : (F,) float
        Evaluation times (session clock).
    psnr_db : (F, 2) float
        PSNR of the perceived view (R/β) vs the target at the true eyes, per eye (left, right),
        over constrained rays, peak 1.
    flicker : (F, 2) float
        RMS frame-to-frame change of the error image ``R/β − L`` (0 for the first frame).
    brightness : (F,) float
        Mean perceived over mean target luminance (≈ β when the fit is good).
    eye_error_m : (F, 2) float
        Distance between the true eyes and the nearest point the masks were computed for.
    update_index : (F,) int
        Live update whose masks were on screen (−1: none yet; frame skipped in the summary).
    truth : str
        ``"simulated-path"``, ``"given-path"`` or ``"tracked"`` (no ground truth recorded).
    """

    times_s: np.ndarray
    psnr_db: np.ndarray
    flicker: np.ndarray
    brightness: np.ndarray
    eye_error_m: np.ndarray
    update_index: np.ndarray
    truth: str
    simulator: str
    notes: list = field(default_factory=list)

    def summary(self) -> dict:
        ok = self.update_index >= 0
        p = self.psnr_db[ok]
        f = self.flicker[ok][1:] if ok.sum() > 1 else np.zeros((0, 2))
        return {"frames": int(ok.sum()), "truth": self.truth, "simulator": self.simulator,
                "psnr_db_mean": float(np.mean(p)) if p.size else None,
                "psnr_db_min": float(np.min(p)) if p.size else None,
                "flicker_rms_mean": float(np.mean(f)) if f.size else None,
                "brightness_mean": float(np.mean(self.brightness[ok])) if ok.any() else None,
                "eye_error_m_mean": float(np.mean(self.eye_error_m[ok])) if ok.any() else None}

    def to_dict(self) -> dict:
        return {"summary": self.summary(), "times_s": self.times_s.tolist(), "psnr_db": self.psnr_db.tolist(),
                "flicker": self.flicker.tolist(), "brightness": self.brightness.tolist(),
                "eye_error_m": self.eye_error_m.tolist(), "update_index": self.update_index.tolist(),
                "notes": list(self.notes)}


def _simulator(sim):
    if callable(sim):
        return sim, getattr(sim, "__name__", "custom")
    if sim in (None, "ideal"):
        from ..factorization import reconstruct
        return (lambda m, e, d: reconstruct(m, e, d)), "ideal"
    from .. import stack

    def run(m, e, d):
        return stack.simulate(m, e, d, model=sim)
    return run, f"stack:{sim}"


def replay(recording_dir, *, source=None, truth=None, simulator="ideal", rate_hz: float | None = None,
           max_frames: int | None = 200, out=None, progress: bool | None = None) -> ReplayReport:
    """Re-simulate a recorded live session at the true eye positions.

    Parameters
    ----------
    recording_dir : path
        A folder written by :class:`Recorder`.
    source : target source, optional
        ``targets(eyes) -> (N, H, W, 3)``; default: re-created from the recorded description.
    truth : HeadPath, optional
        True head path in session clock time (default: the simulated tracker's path, else the
        recorded tracker poses).
    simulator : "ideal", a :mod:`lfsim.stack` model name, or callable(masks, eyes, display)
        How the perceived views are formed.
    rate_hz : float, optional
        Evaluation rate (default: one frame per T-cycle, ``fps / T``).
    max_frames : int, optional
        Cap on evaluated frames (evenly thinned).
    out : path, optional
        Write the report as JSON here.
    progress : bool, optional
        Show a progress bar on stderr (:func:`lfsim._console.progress`, one step per evaluated
        frame); default: on unless ``LFSIM_PROGRESS=0``.

    A recording cut short (a killed session: no ``summary`` in ``session.json``, possibly a torn
    last log line) is replayed up to its last complete mask set; the report's notes say so.

    Returns
    -------
    ReplayReport
    """
    from .._console import progress as progress_bar
    from ..io import load_masks
    from ..tracking.pose import HeadPose, eyes_from_pose
    from ..tracking.simulated import HeadPath
    from ..weights import tracked_weights
    from .live import target_source

    rec = load_recording(recording_dir)
    folder, session = rec["folder"], rec["session"]
    display = Display.from_dict(session["display"], source=f"{folder}/session.json: display")
    ipd = float(session.get("ipd_m", session.get("tracker", {}).get("ipd_m", 0.065)))
    src = source if source is not None else target_source(session["source"], display)
    sim, sim_name = _simulator(simulator)
    notes = []

    # ---- truth: head pose at session clock time t
    trk = session.get("tracker", {})
    if truth is not None:
        start = 0.0
        path, truth_kind = truth, "given-path"
    elif trk.get("kind") == "simulated" and "path" in trk:
        path = HeadPath(np.asarray(trk["path"]["t_s"]), np.asarray(trk["path"]["poses"]))
        start, truth_kind = float(trk.get("start_s", 0.0)), "simulated-path"
    else:
        samples = [s for s in rec["tracker"] if not s.get("stale")]
        if not samples:
            raise ValueError(f"{folder}: no tracker samples recorded and no true head path given")
        t = np.array([s["capture_time_s"] for s in samples])
        p = np.array([[*s["position_m"], s["yaw_deg"], s["pitch_deg"], s["roll_deg"]] for s in samples])
        keep = np.concatenate([[True], np.diff(t) > 0])
        path, start, truth_kind = HeadPath(t[keep], p[keep]), 0.0, "tracked"
        notes.append("no ground truth recorded: evaluated at the tracked poses (tracker error is invisible)")

    # ---- mask timeline
    updates = {u["index"]: u for u in rec["updates"]}
    timeline = []                                              # (first_photon_s, update index, masks file)
    for s in rec["swaps"]:
        ui = s.get("live_update")
        if ui is None or ui not in updates:
            continue
        mf = updates[ui].get("masks_file")
        if mf is not None and not (folder / mf).exists():      # session ended before it was written
            mf = None
        timeline.append((float(s["first_photon_s"]), int(ui), mf))
    timeline.sort()
    if not timeline:
        raise ValueError(f"{folder}: the recording shows no live mask set (no swaps recorded)")
    if all(mf is None for _, _, mf in timeline):
        raise ValueError(f"{folder}: the recording holds no mask files (recorded with masks_every = 0?); "
                         "replay needs them")
    rank = int(session.get("rank", 4))
    fps = float(session.get("fps", display.refresh_hz))
    rate = float(rate_hz) if rate_hz else fps / rank
    t0 = timeline[0][0]
    if "summary" not in session:
        notes.append(f"recording cut short (no summary: the session did not close); replayed up to its last "
                     f"complete mask set (live update {timeline[-1][1]}, shown at {timeline[-1][0]:.3f} s)")
    t_end = float(session.get("summary", {}).get("end_s", max(timeline[-1][0], t0) + 1.0 / rate))
    times = np.arange(t0, t_end, 1.0 / rate)
    if max_frames is not None and times.size > max_frames:
        times = times[np.linspace(0, times.size - 1, max_frames).round().astype(int)]

    cache: dict[str, object] = {}
    starts = np.array([x[0] for x in timeline])
    F = times.size
    psnr = np.full((F, 2), np.nan)
    flick = np.zeros((F, 2))
    bright = np.full(F, np.nan)
    err = np.full((F, 2), np.nan)
    uidx = np.full(F, -1, dtype=np.int64)
    prev = None
    missing_masks = 0
    bar = progress_bar(F, desc=f"replay {folder.name}", unit="frame",
                       disable=None if progress is None else not progress)
    for k, t in enumerate(times):
        j = int(np.searchsorted(starts, t + 1e-9, side="right")) - 1   # a set shown at t (±1 ns) counts
        while j >= 0 and timeline[j][2] is None:               # masks of this update not saved
            j -= 1
            missing_masks += 1
        if j < 0:
            bar.update(1)
            continue
        _, ui, mf = timeline[j]
        if mf not in cache:
            cache.clear()
            cache[mf] = load_masks(folder / mf)
        masks = cache[mf]
        pose = HeadPose.from_array(path.at(t - start))
        eyes = eyes_from_pose(pose, ipd)
        R = sim(masks, eyes, display) / masks.beta             # (2, H, W, 3)
        L = src.targets(eyes)
        valid = tracked_weights(eyes, display).masks           # (2, H, W)
        e_img = R - L
        for i in range(2):
            v = valid[i]
            mse = float(np.mean(e_img[i][v] ** 2)) if v.any() else np.nan
            psnr[k, i] = 10 * np.log10(1.0 / max(mse, 1e-20))
            if prev is not None:
                both = v & prev[1][i]
                d = e_img[i][both] - prev[0][i][both]
                flick[k, i] = float(np.sqrt(np.mean(d ** 2))) if d.size else 0.0
        vv = valid[..., None].repeat(3, -1)
        bright[k] = float((R * masks.beta)[vv].mean() / max(L[vv].mean(), 1e-12))
        used = np.asarray(masks.eyes)
        err[k] = np.linalg.norm(eyes[:, None, :] - used[None, :, :], axis=-1).min(axis=1)
        uidx[k] = ui
        prev = (e_img, valid)
        bar.update(1)
    bar.close()
    if missing_masks:
        notes.append(f"{missing_masks} frame(s) used an earlier update's masks (masks_every > 1)")
    report = ReplayReport(times, psnr, flick, bright, err, uidx, truth_kind, sim_name, notes)
    if out is not None:
        atomic_write_json(out, report.to_dict())
    return report
