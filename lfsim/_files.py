"""Atomic file writes: write to a temporary file in the same folder, then rename.

An interrupted write leaves the previous file untouched (``os.replace`` is atomic on POSIX).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_json", "cache_root"]


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    ``suffix`` defaults to the target's suffix, so writers that pick a format from the file
    name (OpenImageIO) still see ``.exr`` / ``.png``. On error the temporary file is removed and
    ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", suffix=path.suffix if suffix is None else suffix,
                               dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)   # mkstemp makes 0600 files; give them the usual permissions
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def atomic_write_json(path, obj, *, indent: int = 2) -> None:
    """Write ``obj`` as JSON to ``path`` atomically (NaN/Inf are refused)."""
    atomic_write_text(path, json.dumps(obj, indent=indent, allow_nan=False, sort_keys=False) + "\n")


def cache_root() -> Path:
    """lfsim's cache folder: ``$LFSIM_CACHE`` if set, else ``~/.cache/lfsim``.

    Each stage keeps its own sub-folder (``render/``, ``stack/``); ``lfsim cache --clear``
    empties the render cache.
    """
    env = os.environ.get("LFSIM_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "lfsim"
