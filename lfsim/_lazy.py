"""Lazy attribute loading for packages whose public names live in heavier submodules."""

from __future__ import annotations

import importlib

__all__ = ["lazy_getattr"]


def lazy_getattr(package: str, names: dict[str, str], namespace: dict):
    """A module ``__getattr__`` that imports ``package.<names[attr]>`` on first use of ``attr``.

    The value is cached in ``namespace`` (the package's ``globals()``), so later look-ups are
    plain attribute reads.
    """

    def __getattr__(name: str):
        mod = names.get(name)
        if mod is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{mod}", package), name)
        namespace[name] = value
        return value

    return __getattr__
