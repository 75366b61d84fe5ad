"""``lfsim cache``: inspect or clear the render cache (``$LFSIM_CACHE`` or ``~/.cache/lfsim``).

``--info`` counts complete entries only; temporary files (a write in progress, or left by a
killed run) are reported separately and removed automatically once an hour old. ``--clear``
removes entries and temporary files.
"""

from __future__ import annotations

import argparse

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("cache", help="show or clear the render cache",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--info", action="store_true", help="print location, entries and size (default)")
    g.add_argument("--clear", action="store_true", help="delete every cached render (and temporary files)")
    return p


def run(args) -> int:
    from .._files import STALE_TEMP_AGE_S
    from ..render.cache import RenderCache

    cache = RenderCache()
    if args.clear:
        n = cache.clear()
        print(f"render cache {cache.folder}: removed {n} entries")
        return 0
    info = cache.info()
    line = f"render cache {info['path']}: {info['entries']} entries, {info['bytes'] / 1e6:.1f} MB"
    if info["temp_files"]:
        line += (f"; {info['temp_files']} temporary files ({info['temp_bytes'] / 1e6:.1f} MB) of writes in"
                 f" progress or killed, not entries (removed once {STALE_TEMP_AGE_S / 3600:g} h old)")
    print(line)
    return 0
