"""Recordings of live sessions: the writer (:class:`Recorder`).

A recording is a folder (``docs/driver.md`` "Recording format"); its files, the format's name,
version and reader (:func:`load_recording`) are in :mod:`lfsim.recording_format`.

Replaying a recording ("what did the viewer see?") is simulation, so it lives with evaluation:
:func:`lfsim.evaluation.replay.replay`.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from .._files import atomic_write_json
from ..recording_format import RECORDING_FORMAT, RECORDING_VERSION, load_recording

__all__ = ["Recorder", "RECORDING_FORMAT", "RECORDING_VERSION", "load_recording"]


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
