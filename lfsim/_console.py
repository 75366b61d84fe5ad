"""One console style for every long step and every warning lfsim prints.

Library code reports through two channels and never prints directly:

* :func:`progress` — a tqdm bar on stderr with lfsim's settings (``desc`` names the step, the
  unit says what is counted: ``view``, ``pass``, ``it``, ``table``, ``frame``);
* :func:`warn` — a :class:`LfsimWarning` through :mod:`warnings`, so Python callers can filter
  or turn them into errors (``warnings.simplefilter("error", lfsim.LfsimWarning)``) while the
  CLI prints each as one line ``lfsim COMMAND: warning: ...`` (:func:`install_cli_warnings`).

Progress bars are off when ``LFSIM_PROGRESS=0`` or when the caller passes ``disable=True``.
"""

from __future__ import annotations

import os
import sys
import warnings

__all__ = ["LfsimWarning", "warn", "progress", "install_cli_warnings"]


class LfsimWarning(UserWarning):
    """An output will be meaningless or lossy (black scene, β that clips, dropped tracker poses)."""


def warn(message: str, *, stacklevel: int = 2) -> None:
    """Issue ``message`` as an :class:`LfsimWarning` attributed to the caller's caller."""
    warnings.warn(message, LfsimWarning, stacklevel=stacklevel + 1)


def progress(total=None, *, desc: str, unit: str, disable: bool | None = None, leave: bool = True, **kw):
    """A tqdm progress bar on stderr in lfsim's style.

    Parameters
    ----------
    total : int or float, optional
        Units of work; None for an open-ended count.
    desc : str
        The step, e.g. ``"render fairy view 1/2"``.
    unit : str
        What one update counts.
    disable : bool, optional
        Force the bar off (True) or on (False); default: on unless ``LFSIM_PROGRESS=0``.
    """
    from tqdm import tqdm

    if disable is None:
        disable = os.environ.get("LFSIM_PROGRESS", "1") == "0"
    return tqdm(total=total, desc=desc, unit=unit, disable=disable, leave=leave, file=sys.stderr,
                dynamic_ncols=True, **kw)


def install_cli_warnings(command: str) -> None:
    """Print warnings as ``lfsim COMMAND: warning: message`` (one line, no source line)."""

    def show(message, category, filename, lineno, file=None, line=None):
        stream = sys.stderr if file is None else file
        text = str(message).replace("\n", " ")
        kind = "warning" if issubclass(category, LfsimWarning) else f"warning ({category.__name__})"
        print(f"lfsim {command}: {kind}: {text}", file=stream)

    warnings.showwarning = show
