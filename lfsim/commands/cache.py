"""``lfsim cache``: inspect or clear the render cache (``$LFSIM_CACHE`` or ``~/.cache/lfsim``)."""

from __future__ import annotations

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("cache", help="show or clear the render cache",
                              description=__doc__)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--info", action="store_true", help="print location, entries and size (default)")
    g.add_argument("--clear", action="store_true", help="delete every cached render")
    return p


def run(args) -> int:
    from ..render.cache import RenderCache

    cache = RenderCache()
    if args.clear:
        n = cache.clear()
        print(f"render cache {cache.folder}: removed {n} entries")
        return 0
    info = cache.info()
    print(f"render cache {info['path']}: {info['entries']} entries, {info['bytes'] / 1e6:.1f} MB")
    return 0
