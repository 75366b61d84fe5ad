"""Size guards: estimate an allocation before making it, and refuse what cannot fit.

A request such as ``--conventional --views 2000x2000`` or ``--rank 20000`` would otherwise
allocate hundreds of GiB and be killed by the kernel minutes later, or swap the machine to a
halt. Callers estimate the bytes of their largest buffers and call :func:`check_allocation`
first; the error names what was asked for, the estimate and what is available.
"""

from __future__ import annotations

import os

__all__ = ["available_bytes", "check_allocation", "format_bytes"]

#: Fraction of the available memory one request may take (the rest is left for temporaries,
#: the Dr.Jit/Mitsuba runtimes and the rest of the machine). An assumption, not a measurement.
MAX_FRACTION = 0.8


def available_bytes() -> int:
    """Memory this process can still allocate without swapping, bytes.

    ``$LFSIM_MEMORY_LIMIT_BYTES`` overrides (tests, shared machines); otherwise Linux's
    ``MemAvailable`` from ``/proc/meminfo``, else the physical memory from ``sysconf``.
    """
    env = os.environ.get("LFSIM_MEMORY_LIMIT_BYTES")
    if env:
        try:
            value = int(float(env))
        except ValueError:
            raise ValueError(f"LFSIM_MEMORY_LIMIT_BYTES = {env!r} is not a number of bytes") from None
        if value <= 0:
            raise ValueError(f"LFSIM_MEMORY_LIMIT_BYTES = {env!r} must be positive")
        return value
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 1 << 62   # unknown: do not refuse


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human-readable string (``"644 GiB"``)."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024.0 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024.0
    raise AssertionError("unreachable")


def check_allocation(nbytes: float, what: str) -> None:
    """Raise ValueError if allocating ``nbytes`` for ``what`` would not fit in memory.

    Parameters
    ----------
    nbytes : float
        Estimated peak bytes of the request (its largest buffers together).
    what : str
        The request as the user wrote it, e.g. ``"--views 2000x2000 at 480x270"``.
    """
    limit = MAX_FRACTION * available_bytes()
    if nbytes > limit:
        raise ValueError(f"{what} needs about {format_bytes(nbytes)} of memory, more than the "
                         f"{format_bytes(limit)} available ({MAX_FRACTION:.0%} of free memory); "
                         f"reduce it")
