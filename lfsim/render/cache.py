"""Content-addressed cache of rendered views.

One entry per view, keyed by the SHA-256 of a canonical JSON description of everything that
changes its pixels: the scene digest (scene file bytes + every referenced mesh/texture's
bytes), the merged scene parameters, the eye point (exact float repr), the display window
(size, pitch, centre), the render settings (integrator, depth, sampling policy, seed), the
Mitsuba variant and version, and :data:`CACHE_VERSION`.

Entries live under ``$LFSIM_CACHE`` (default ``~/.cache/lfsim``) in ``render/<k[:2]>/<k>.npz``
and hold the image and its render record. Each entry is written to a temporary file in the same
folder and renamed into place (:func:`lfsim._files.atomic_path`), so an interrupted run leaves
either the complete entry or none; an unreadable entry is treated as a miss and removed.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

import numpy as np

from .._files import atomic_path, cache_root

__all__ = ["CACHE_VERSION", "cache_root", "cache_key", "RenderCache"]

#: Bump when the renderer changes what a cached view would contain.
#: 2: each view renders with its own seed stream (1: every view of a call shared one).
CACHE_VERSION = 2


def cache_key(payload: dict) -> str:
    """SHA-256 (hex) of the canonical JSON of ``payload`` (sorted keys, exact float repr)."""
    text = json.dumps({"cache_version": CACHE_VERSION, **payload}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class RenderCache:
    """Per-view render cache in a folder (default :func:`cache_root` ``/ "render"``).

    Parameters
    ----------
    root : str or Path, optional
        Folder of the lfsim cache (the entries go in ``root/render``).
    """

    def __init__(self, root=None):
        self.root = Path(root).expanduser() if root is not None else cache_root()
        self.folder = self.root / "render"

    def __repr__(self):
        return f"RenderCache({str(self.root)!r})"

    def path(self, key: str) -> Path:
        if len(key) != 64 or any(c not in "0123456789abcdef" for c in key):
            raise ValueError(f"cache key must be 64 lowercase hex digits, got {key!r}")
        return self.folder / key[:2] / f"{key}.npz"

    def get(self, key: str):
        """``(image (H, W, 3) float32, record dict)`` for ``key``, or None on a miss."""
        p = self.path(key)
        if not p.is_file():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                image = np.array(z["image"], dtype=np.float32)
                record = json.loads(str(z["record"]))
                if str(z["key"]) != key:
                    raise ValueError("key mismatch")
        except Exception as exc:   # noqa: BLE001 - any unreadable entry is a miss
            warnings.warn(f"render cache: dropping unreadable entry {p} ({exc})", RuntimeWarning, stacklevel=2)
            try:
                p.unlink()
            except FileNotFoundError:
                pass
            return None
        return image, record

    def put(self, key: str, image: np.ndarray, record: dict) -> Path:
        """Store one view atomically; returns the entry's path."""
        p = self.path(key)
        image = np.ascontiguousarray(image, dtype=np.float32)
        with atomic_path(p) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, image=image, record=np.array(json.dumps(record, allow_nan=False)),
                         key=np.array(key))
        return p

    def entries(self) -> list[Path]:
        return sorted(self.folder.glob("??/*.npz")) if self.folder.is_dir() else []

    def info(self) -> dict:
        """``{"path", "entries", "bytes"}`` of the cache."""
        files = self.entries()
        return {"path": str(self.folder), "entries": len(files),
                "bytes": int(sum(f.stat().st_size for f in files))}

    def clear(self) -> int:
        """Remove every entry (and stale temporary files); returns the number of entries removed."""
        n = 0
        if not self.folder.is_dir():
            return 0
        for sub in self.folder.iterdir():
            if not sub.is_dir():
                continue
            for f in sub.iterdir():
                if f.suffix == ".npz" or f.name.startswith("."):
                    n += f.suffix == ".npz" and not f.name.startswith(".")
                    f.unlink(missing_ok=True)
            try:
                sub.rmdir()
            except OSError:
                pass
        return n
