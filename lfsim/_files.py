"""Atomic file writes: write to a temporary file in the same folder, then rename.

An interrupted write leaves the previous file untouched (``os.replace`` is atomic on POSIX).
A process killed mid-write (SIGKILL, power loss) cannot remove its temporary file
(``.<name>.tmp-<pid>@<host>-XXXX<suffix>``); the stores that own a folder (the render cache, the
sweep store) remove such leftovers when they start (:func:`remove_stale_temps`): at once when
the writer named in the file is a process of this host that no longer runs, otherwise once the
file is older than :data:`STALE_TEMP_AGE_S`, so a concurrent writer's live temporary file is
never touched.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
import tempfile
import time
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_json", "cache_root", "STALE_TEMP_AGE_S",
           "is_temp_name", "temp_files", "remove_stale_temps"]

#: Age (seconds since last modification) after which an :func:`atomic_path` temporary file is
#: a leftover of a killed writer: a live writer fills its temporary file within seconds.
STALE_TEMP_AGE_S = 3600.0

_TEMP_MARK = ".tmp-"
_HOST = re.sub(r"[^A-Za-z0-9_.]", "_", socket.gethostname())[:64] or "host"
_OWNER = re.compile(r"\.tmp-(\d+)@([A-Za-z0-9_.]+)-")


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    ``suffix`` defaults to the target's suffix, so writers that pick a format from the file
    name (OpenImageIO) still see ``.exr`` / ``.png``. On error the temporary file is removed and
    ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{_TEMP_MARK}{os.getpid()}@{_HOST}-", suffix=path.suffix if suffix is None else suffix,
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


def is_temp_name(name: str) -> bool:
    """True for a file name made by :func:`atomic_path` (``.<name>.tmp-XXXX<suffix>``)."""
    return name.startswith(".") and _TEMP_MARK in name


def temp_files(folder, pattern: str = "*") -> list[Path]:
    """The :func:`atomic_path` temporary files among ``folder.glob(pattern)`` (sorted)."""
    folder = Path(folder)
    try:
        return sorted(p for p in folder.glob(pattern) if is_temp_name(p.name) and p.is_file())
    except OSError:           # unreadable folder: nothing to report
        return []


def _writer_is_gone(name: str) -> bool:
    """True if the temporary file ``name`` names a writer process of this host that has exited."""
    m = _OWNER.search(name)
    if m is None or m.group(2) != _HOST:
        return False
    pid = int(m.group(1))
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError):
        return False
    return False


def remove_stale_temps(folder, pattern: str = "*", *, max_age_s: float = STALE_TEMP_AGE_S,
                       now: float | None = None) -> list[Path]:
    """Remove temporary files of killed writers from ``folder``; return the removed paths.

    A temporary file goes when the writer its name records (pid on this host) no longer runs,
    or, for files of other hosts and unnamed ones, when it is older than ``max_age_s``.

    Parameters
    ----------
    folder : str or Path
        Folder to clean (missing: nothing to do).
    pattern : str
        Glob below ``folder`` selecting candidate files (``"*"``; ``"??/*"`` for the render cache).
    max_age_s : float
        Age limit for temporary files whose writer cannot be checked; a younger one may belong
        to a writer that is still running (on another host sharing the folder).
    now : float, optional
        Current time (seconds since the epoch, as :func:`time.time`); for tests.
    """
    now = time.time() if now is None else float(now)
    removed = []
    for p in temp_files(folder, pattern):
        try:
            if _writer_is_gone(p.name) or now - p.stat().st_mtime > max_age_s:
                p.unlink()
                removed.append(p)
        except OSError:       # gone meanwhile, or a read-only folder: leave it
            continue
    return removed
