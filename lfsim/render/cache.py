"""Content-addressed cache of rendered views.

One entry per view, keyed by the SHA-256 of a canonical JSON description of everything that
changes its pixels: the scene digest (scene file bytes + every referenced mesh/texture's
bytes), the merged scene parameters, the eye point (exact float repr), the display window
(size, pitch, centre), the render settings (integrator, depth, sampling policy, seed), the
Mitsuba variant and version, and :data:`CACHE_VERSION`.

Entries live under ``$LFSIM_CACHE`` (default ``~/.cache/lfsim``) in ``render/<k[:2]>/<k>.npz``
and hold the image, its render record, the key and a SHA-256 checksum of the payload (key,
image shape/dtype/bytes and record), verified on every read. Each entry is written to a
temporary file in the same folder and renamed into place (:func:`lfsim._files.atomic_path`),
so an interrupted run leaves either the complete entry or none.

Integrity rules (each reported as an :class:`lfsim.LfsimWarning` naming the entry's path):

* an entry whose checksum does not match (planted pixels, a flipped bit), that does not parse,
  or that is not a regular file (a directory or link in its place) is removed and the view is
  recomputed; an entry written before checksums existed is replaced silently;
* a cache that cannot be written (read-only, no space, permission denied) does not stop a
  render: one warning names the folder and the reason and the results are not cached;
* temporary files left by a killed writer are not entries (``info()["temp_files"]``) and are
  removed when a cache on that folder is first opened in a process, once older than
  :data:`lfsim._files.STALE_TEMP_AGE_S`.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
import stat
from pathlib import Path

import numpy as np

from .._console import warn
from .._files import STALE_TEMP_AGE_S, atomic_path, cache_root, remove_stale_temps, temp_files

__all__ = ["CACHE_VERSION", "cache_root", "cache_key", "payload_checksum", "RenderCache"]

#: Bump when the renderer changes what a cached view would contain.
#: 2: each view renders with its own seed stream (1: every view of a call shared one).
#: (Adding the payload checksum did not change the key: entries without one are replaced.)
CACHE_VERSION = 2

_ENTRY_NAME = re.compile(r"[0-9a-f]{64}\.npz")
_ZIP_MAGIC = b"PK\x03\x04"
#: Folders whose leftover temporary files this process has already cleaned.
_CLEANED: set[Path] = set()


def cache_key(payload: dict) -> str:
    """SHA-256 (hex) of the canonical JSON of ``payload`` (sorted keys, exact float repr)."""
    text = json.dumps({"cache_version": CACHE_VERSION, **payload}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def payload_checksum(key: str, image: np.ndarray, record_text: str) -> str:
    """SHA-256 (hex) of an entry's payload: key, image dtype, shape and bytes, record JSON text."""
    image = np.ascontiguousarray(image)
    h = hashlib.sha256()
    for part in (key, image.dtype.str, repr(tuple(image.shape)), record_text):
        h.update(part.encode("utf-8"))
        h.update(b"\0")
    h.update(image.data)
    return h.hexdigest()


def _reason(exc: OSError) -> str:
    """Why a write failed, in words (``read-only file system``, ``no space left on device``)."""
    words = {errno.EROFS: "read-only file system", errno.ENOSPC: "no space left on device",
             errno.EACCES: "permission denied", errno.EPERM: "permission denied",
             errno.EDQUOT: "disk quota exceeded", errno.ENOTDIR: "a path component is not a folder",
             errno.EEXIST: "a file is in the way"}
    text = words.get(exc.errno) or exc.strerror or str(exc)
    return f"{text}: {exc.filename}" if exc.filename else text


class _Damaged(Exception):
    """An entry failed a check; the message says which."""


class RenderCache:
    """Per-view render cache in a folder (default :func:`cache_root` ``/ "render"``).

    Parameters
    ----------
    root : str or Path, optional
        Folder of the lfsim cache (the entries go in ``root/render``).

    Notes
    -----
    Opening a cache removes temporary files older than :data:`lfsim._files.STALE_TEMP_AGE_S`
    (one hour) left in its folder by killed writers, once per folder and process.
    """

    def __init__(self, root=None):
        self.root = Path(root).expanduser() if root is not None else cache_root()
        self.folder = self.root / "render"
        self._unwritable: OSError | None = None
        if self.folder not in _CLEANED:
            _CLEANED.add(self.folder)
            self.remove_stale_temps()

    def __repr__(self):
        return f"RenderCache({str(self.root)!r})"

    def path(self, key: str) -> Path:
        if len(key) != 64 or any(c not in "0123456789abcdef" for c in key):
            raise ValueError(f"cache key must be 64 lowercase hex digits, got {key!r}")
        return self.folder / key[:2] / f"{key}.npz"

    # ------------------------------------------------------------------ read
    def get(self, key: str):
        """``(image (H, W, 3) float32, record dict)`` for ``key``, or None on a miss.

        A damaged entry (checksum mismatch, unreadable, not a regular file) is reported with an
        :class:`lfsim.LfsimWarning` naming its path, removed, and counts as a miss; so does,
        silently, an entry written before entries carried a checksum.
        """
        p = self.path(key)
        try:
            st = os.lstat(p)
        except OSError:                     # missing, or its folder is not readable: a miss
            return None
        if not stat.S_ISREG(st.st_mode):
            self._drop(p, "not a regular file")
            return None
        try:
            return self._read(p, key, st.st_size)
        except _Damaged as exc:
            self._drop(p, str(exc))
        except Exception as exc:   # noqa: BLE001 - any unreadable entry is a damaged entry
            self._drop(p, f"unreadable: {type(exc).__name__}: {exc}")
        return None

    def _read(self, p: Path, key: str, size: int):
        with open(p, "rb") as fh:
            if fh.read(4) != _ZIP_MAGIC:
                raise _Damaged("not an npz archive")
        with np.load(p, allow_pickle=False) as z:
            declared = sum(i.file_size for i in z.zip.infolist())
            if declared > 2 * size + 65536:    # entries are stored uncompressed
                raise _Damaged(f"members declare {declared} bytes in a {size}-byte file")
            if "sha256" not in z.files:
                self._remove(p)                # written before checksums: stale, not damaged
                return None
            if str(z["key"]) != key:
                raise _Damaged("key mismatch")
            record_text = str(z["record"])
            checksum = str(z["sha256"])
            image = z["image"]
        if image.dtype != np.float32 or image.ndim != 3 or image.shape[2] != 3:
            raise _Damaged(f"image is {image.dtype} {image.shape}, expected float32 (H, W, 3)")
        if payload_checksum(key, image, record_text) != checksum:
            raise _Damaged("checksum mismatch: the stored image or record was modified")
        record = json.loads(record_text)
        if not isinstance(record, dict):
            raise _Damaged("record is not a JSON object")
        return np.array(image, dtype=np.float32), record

    @staticmethod
    def _remove(p: Path) -> None:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink(missing_ok=True)

    def _drop(self, p: Path, why: str) -> None:
        try:
            self._remove(p)
            done = "removed it; the view is recomputed"
        except OSError as exc:
            done = f"could not remove it ({_reason(exc)}); the view is recomputed"
        warn(f"render cache: damaged entry {p} ({why}); {done}", stacklevel=3)

    # ------------------------------------------------------------------ write
    def put(self, key: str, image: np.ndarray, record: dict) -> Path | None:
        """Store one view atomically; returns the entry's path.

        A cache that cannot be written (read-only, full, permission denied) is not an error: the
        first failure issues one :class:`lfsim.LfsimWarning` naming the cache folder and the
        reason, this cache object stops writing, and None is returned.
        """
        p = self.path(key)
        image = np.ascontiguousarray(image, dtype=np.float32)
        record_text = json.dumps(record, allow_nan=False)
        if self._unwritable is not None:
            return None
        try:
            self._clear_way(p)
            with atomic_path(p) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, image=image, record=np.array(record_text), key=np.array(key),
                             sha256=np.array(payload_checksum(key, image, record_text)))
        except OSError as exc:
            self._unwritable = exc
            warn(f"render cache {self.folder} cannot be written ({_reason(exc)}); "
                 f"results are not cached", stacklevel=2)
            return None
        return p

    def _clear_way(self, p: Path) -> None:
        """Remove what is not ours in an entry's place (a file named like its sub-folder, a
        directory or link named like the entry), reporting it."""
        for q, ok in ((p.parent, stat.S_ISDIR), (p, stat.S_ISREG)):
            try:
                mode = os.lstat(q).st_mode
            except FileNotFoundError:
                return
            if not ok(mode):
                self._drop(q, "not a folder" if q == p.parent else "not a regular file")

    # ------------------------------------------------------------------ housekeeping
    def entries(self) -> list[Path]:
        """Complete entries (``<64 hex>.npz`` files); temporary files are not entries."""
        if not self.folder.is_dir():
            return []
        return sorted(f for f in self.folder.glob("??/*.npz") if _ENTRY_NAME.fullmatch(f.name) and f.is_file())

    def temp_files(self) -> list[Path]:
        """Temporary files in the cache: writes in progress, or left by a killed writer."""
        return temp_files(self.folder, "??/*")

    def remove_stale_temps(self, max_age_s: float = STALE_TEMP_AGE_S, now: float | None = None) -> list[Path]:
        """Remove temporary files last modified more than ``max_age_s`` seconds ago; return them."""
        return remove_stale_temps(self.folder, "??/*", max_age_s=max_age_s, now=now)

    def info(self) -> dict:
        """``{"path", "entries", "bytes", "temp_files", "temp_bytes"}`` of the cache (bytes in B).

        ``entries``/``bytes`` count complete entries only; ``temp_files``/``temp_bytes`` the
        temporary files (writes in progress or left by killed writers).
        """
        def size(files):
            total = 0
            for f in files:
                try:
                    total += f.stat().st_size
                except OSError:
                    pass
            return int(total)

        files, temps = self.entries(), self.temp_files()
        return {"path": str(self.folder), "entries": len(files), "bytes": size(files),
                "temp_files": len(temps), "temp_bytes": size(temps)}

    def clear(self) -> int:
        """Remove every entry and every temporary file; returns the number of entries removed."""
        n = 0
        if not self.folder.is_dir():
            return 0
        for sub in self.folder.iterdir():
            if not sub.is_dir():
                continue
            for f in sub.iterdir():
                if f.suffix == ".npz" or f.name.startswith("."):
                    n += bool(_ENTRY_NAME.fullmatch(f.name))
                    f.unlink(missing_ok=True)
            try:
                sub.rmdir()
            except OSError:
                pass
        return n
