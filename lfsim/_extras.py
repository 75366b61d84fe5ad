"""Optional dependencies (``pip install 'lfsim[EXTRA]'``) imported with a one-line error.

The extras are declared in ``pyproject.toml``: ``driver`` (moderngl, glfw: the GL display
driver) and ``sweeps`` (dask[distributed]: ``lfsim figures`` on Dask). A missing one raises
:class:`MissingExtraError`, which is an :class:`ImportError` (``except ImportError`` still
works) and a :class:`ValueError` (the CLI prints it as one ``error:`` line and exits 2).
"""

from __future__ import annotations

import importlib

__all__ = ["MissingExtraError", "require"]


class MissingExtraError(ImportError, ValueError):
    """An optional dependency of an lfsim extra is not installed."""


def require(module: str, extra: str, what: str):
    """Import ``module`` or raise :class:`MissingExtraError` naming the extra to install.

    Parameters
    ----------
    module : str
        Module to import (``"moderngl"``, ``"distributed"``).
    extra : str
        The lfsim extra that provides it (``"driver"``, ``"sweeps"``).
    what : str
        What needs it, for the message (``"the GL display driver"``).

    Returns
    -------
    module
        The imported module.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(f"{what} needs {module!r}, which cannot be imported ({exc}): "
                                f"pip install 'lfsim[{extra}]'", name=module) from None
