"""``lfsim evaluate MASKS VIEWS [--metrics JSON]``: PSNR of a mask file against target views.

The masks are reconstructed with the ideal multiplicative stack (time average of the T
sub-frames, :func:`lfsim.reconstruct`) at the eye points of the views file, and compared with
the targets scaled by the masks' β over the constrained rays of each view
(:func:`lfsim.tracked_weights`, :func:`lfsim.psnr`; β convention in ``docs/geometry.md``).
"""

from __future__ import annotations

import math
import sys

from ._args import add_metrics_flag, write_metrics

__all__ = ["add_parser", "run", "evaluate_masks", "check_same_geometry", "METRICS_FORMAT"]

#: ``format`` field of the JSON written by ``lfsim evaluate --json`` and ``lfsim factorize --metrics``.
METRICS_FORMAT = "lfsim-metrics"
#: 2: non-finite numbers are the strings "inf"/"-inf"/"nan" (version 1 wrote null), docs/formats.md.
METRICS_VERSION = 2

#: Display fields that must agree for masks to be shown on / evaluated against a views file.
_GEOMETRY_FIELDS = ("width", "height", "pitch_m", "spacing_m", "center_m", "panel_size", "window_offset")


def add_parser(subparsers):
    p = subparsers.add_parser(
        "evaluate", help="PSNR of a mask file against a views file (ideal reconstruction)",
        description="Reconstruct MASKS at the eye points of VIEWS (ideal stack, time average) and "
                    "print the PSNR per view and overall against β·target over the constrained rays.")
    p.add_argument("masks", metavar="MASKS", help="mask file (lfsim-masks EXR)")
    p.add_argument("views", metavar="VIEWS", help="views file (lfsim-views EXR)")
    add_metrics_flag(p, "the results (--json is the same option)", "--json")
    return p


def check_same_geometry(a, b, *, what_a: str, what_b: str) -> None:
    """Raise ValueError listing the display fields in which ``a`` and ``b`` differ."""
    da, db = a.to_dict(), b.to_dict()
    diffs = []
    for key in _GEOMETRY_FIELDS:
        x, y = da[key], db[key]
        same = (all(math.isclose(p, q, rel_tol=1e-9, abs_tol=1e-12) for p, q in zip(x, y)) and len(x) == len(y)
                if isinstance(x, list) else
                math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12))
        if not same:
            diffs.append(f"{key} {x} vs {y}")
    if diffs:
        raise ValueError(f"{what_a} and {what_b} have different display geometry: " + "; ".join(diffs))


def evaluate_masks(masks, views, eyes, display, *, source: str | None = None) -> dict:
    """PSNR per view and overall of ``masks`` reconstructed at ``eyes`` against ``views``.

    Parameters
    ----------
    masks : lfsim.Masks
    views : (N, H, W, 3) float32, linear
    eyes : (N, 3) float, metres
    display : lfsim.Display
        Geometry of the views; must match ``masks.display``.
    source : str, optional
        Name of the views (e.g. ``"views v.exr"``): if given, warn (:func:`lfsim._console.warn`)
        when the targets are black or the masks' β clips them
        (:func:`lfsim.factorization.target_warnings`), i.e. when the score is meaningless.

    Returns
    -------
    dict
        ``psnr_db`` (overall, pooled over all constrained rays of all views), ``psnr_per_view_db``
        (list of N; NaN for a view without constrained rays), ``constrained_rays_per_view`` (list of N), ``beta`` and ``beta_paper``
        (perceived brightness the targets are scaled by), ``mean_perceived`` (mean perceived
        value over constrained rays, linear).
    """
    import numpy as np

    from .._console import warn
    from ..factorization import reconstruct, target_warnings
    from ..masks import beta_to_paper
    from ..metrics import psnr, psnr_per_view
    from ..weights import tracked_weights

    check_same_geometry(masks.display, display, what_a="masks", what_b="views")
    perceived = np.asarray(reconstruct(masks, eyes, display))        # (N, H, W, 3)
    w = tracked_weights(eyes, display).masks                           # (N, H, W) bool
    n = views.shape[0]
    if not w.any():
        raise ValueError("no ray from the views' eye points passes through both layers of the display "
                         "window: nothing to evaluate")
    if source is not None:
        for msg in target_warnings(views, masks.beta, w, rank=masks.rank, source=source):
            warn(msg)
    per_view = [float(p) for p in psnr_per_view(perceived, views, beta=masks.beta, weights=w)]
    overall = float(psnr(perceived, views, beta=masks.beta, weights=w))
    return {
        "psnr_db": overall,
        "psnr_per_view_db": per_view,
        "constrained_rays_per_view": [int(w[i].sum()) for i in range(n)],
        "beta": float(masks.beta),
        "beta_paper": beta_to_paper(masks.beta, masks.rank),
        "mean_perceived": float(perceived[w].mean()),
    }


def format_report(result: dict, *, eyes) -> str:
    lines = [f"{'view':>4}  {'eye x, y, z (cm)':>24}  {'PSNR (dB)':>9}  {'constrained':>11}"]
    for i, (p, n) in enumerate(zip(result["psnr_per_view_db"], result["constrained_rays_per_view"])):
        e = ", ".join(f"{100 * c:.2f}" for c in eyes[i])
        lines.append(f"{i:>4}  {e:>24}  {p:9.2f}  {n:>11}")
    lines.append(f"overall PSNR {result['psnr_db']:.2f} dB at perceived brightness β = {result['beta']:.4g} "
                 f"(paper β = {result['beta_paper']:.4g})")
    return "\n".join(lines)


def run(args) -> int:
    from ._args import check_outputs

    check_outputs({"MASKS": args.masks, "VIEWS": args.views}, {"--metrics": args.metrics})
    from .. import __version__
    from ..io import load_masks, load_views

    masks = load_masks(args.masks)
    views, eyes, display = load_views(args.views)
    try:
        check_same_geometry(masks.display, display, what_a=f"masks {args.masks}", what_b=f"views {args.views}")
    except ValueError as exc:
        raise ValueError(f"{exc} (the masks were not made for these views' display window)") from None
    result = evaluate_masks(masks, views, eyes, display, source=f"views {args.views}")
    print(format_report(result, eyes=eyes))
    if args.metrics:
        write_metrics(args.metrics, {
            "format": METRICS_FORMAT, "version": METRICS_VERSION, "command": "evaluate",
            "software_version": __version__,
            "masks_file": str(args.masks), "views_file": str(args.views),
            "method": masks.method, "rank": masks.rank, "iterations": masks.iterations,
            **result,
            "display": display.to_dict(), "eyes_m": eyes.tolist(),
        })
        print(f"wrote {args.metrics}", file=sys.stderr)
    return 0


