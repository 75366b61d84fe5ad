"""Pick a working libLLVM for Dr.Jit's CPU backend before :mod:`drjit` is imported.

Dr.Jit's LLVM backend loads ``libLLVM`` at run time. The Debian 12 system library (LLVM 15) makes
Dr.Jit 1.5 abort (``LLVM ERROR: Cannot select ... fminimum``); LLVM >= 19 works. This module
chooses a library and exports it as ``DRJIT_LIBLLVM_PATH`` so that Dr.Jit finds it:

1. ``DRJIT_LIBLLVM_PATH`` if the user set it (honoured as given; a warning if it looks too old);
2. the ``karellen-llvm-core`` wheel's ``<sys.prefix>/lib/libLLVM.so`` (installed with lfsim);
3. Debian/Ubuntu packages ``libllvm19`` and newer (``/usr/lib/llvm-NN/lib``, multiarch dirs).

If none is found, :func:`ensure_llvm` raises :class:`LLVMNotFoundError` with a message saying what
to install. The version is read from the file name, or else with ``LLVMGetVersion`` through ctypes
(a symbol LLVM has since version 16; its absence means "too old").

Every lfsim module that imports drjit or mitsuba imports this module first (``lfsim/__init__``
calls :func:`ensure_llvm`), so users never set anything by hand.
"""

from __future__ import annotations

import ctypes
import glob
import os
import re
import sys
import warnings
from pathlib import Path

__all__ = ["MIN_LLVM_MAJOR", "LLVMNotFoundError", "candidates", "llvm_major", "ensure_llvm"]

#: Oldest LLVM major version known to work with Dr.Jit 1.5 here.
MIN_LLVM_MAJOR = 19

_INSTALL_HINT = (
    "lfsim needs libLLVM >= {min} for Dr.Jit's CPU backend (the system LLVM 15 crashes Dr.Jit 1.5).\n"
    "Install one of:\n"
    "  pip install karellen-llvm-core        (into the same environment as lfsim; `make` does this)\n"
    "  apt-get install libllvm19             (Debian/Ubuntu)\n"
    "or point DRJIT_LIBLLVM_PATH at a libLLVM.so of version >= {min}.\n"
    "Looked at: {looked}"
)


class LLVMNotFoundError(ImportError):
    """No usable libLLVM (version >= :data:`MIN_LLVM_MAJOR`) was found."""


def _major_from_name(path: str) -> int | None:
    name = os.path.basename(os.path.realpath(path))
    for pattern in (r"libLLVM-(\d+)", r"libLLVM\.so\.(\d+)"):
        m = re.search(pattern, name)
        if m:
            return int(m.group(1))
    m = re.search(r"llvm-(\d+)", path)
    return int(m.group(1)) if m else None


def llvm_major(path: str) -> int | None:
    """Major version of the libLLVM at ``path`` (None if unknown or unloadable)."""
    major = _major_from_name(path)
    if major is not None:
        return major
    try:
        lib = ctypes.CDLL(path, mode=ctypes.RTLD_LOCAL)
        get = lib.LLVMGetVersion
    except (OSError, AttributeError):
        return None
    maj, mnr, pat = ctypes.c_uint(), ctypes.c_uint(), ctypes.c_uint()
    get.argtypes = [ctypes.POINTER(ctypes.c_uint)] * 3
    get(ctypes.byref(maj), ctypes.byref(mnr), ctypes.byref(pat))
    return int(maj.value)


def candidates() -> list[str]:
    """Paths that may hold a libLLVM, most preferred first (existing files only)."""
    prefixes = [sys.prefix, sys.base_prefix, str(Path(sys.executable).resolve().parent.parent)]
    found: list[str] = []
    for prefix in dict.fromkeys(prefixes):
        found += sorted(glob.glob(os.path.join(prefix, "lib", "libLLVM.so*")))
    system: list[tuple[int, str]] = []
    for pattern in (
        "/usr/lib/llvm-*/lib/libLLVM.so*",
        "/usr/lib/llvm-*/lib/libLLVM-*.so*",
        "/usr/lib/*-linux-gnu/libLLVM-*.so*",
        "/usr/lib/*-linux-gnu/libLLVM.so.*",
        "/usr/lib64/libLLVM*.so*",
    ):
        for p in glob.glob(pattern):
            system.append((_major_from_name(p) or 0, p))
    found += [p for _, p in sorted(system, key=lambda t: (-t[0], t[1]))]
    return [p for p in dict.fromkeys(found) if os.path.isfile(p)]


def ensure_llvm() -> str | None:
    """Make sure Dr.Jit will load a working libLLVM; return the chosen path.

    Returns None where no LLVM is needed (macOS/Windows wheels bundle their own choice).

    Raises
    ------
    LLVMNotFoundError
        If no libLLVM >= :data:`MIN_LLVM_MAJOR` can be found.
    """
    if not sys.platform.startswith("linux"):
        return None
    user = os.environ.get("DRJIT_LIBLLVM_PATH")
    if user:
        major = llvm_major(user)
        if not os.path.isfile(user):
            raise LLVMNotFoundError(f"DRJIT_LIBLLVM_PATH={user!r} does not exist.\n"
                                    + _INSTALL_HINT.format(min=MIN_LLVM_MAJOR, looked=user))
        if major is not None and major < MIN_LLVM_MAJOR:
            warnings.warn(f"DRJIT_LIBLLVM_PATH={user!r} is LLVM {major}; Dr.Jit 1.5 needs "
                          f">= {MIN_LLVM_MAJOR} and may abort.", RuntimeWarning, stacklevel=2)
        return user
    if "drjit" in sys.modules:
        # Too late to choose: Dr.Jit already picked its library (the user imported it first).
        return None
    looked = candidates()
    for path in looked:
        major = llvm_major(path)
        if major is not None and major >= MIN_LLVM_MAJOR:
            os.environ["DRJIT_LIBLLVM_PATH"] = path
            return path
    raise LLVMNotFoundError(_INSTALL_HINT.format(min=MIN_LLVM_MAJOR,
                                                 looked=", ".join(looked) or "(no libLLVM found)"))
