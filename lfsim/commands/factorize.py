"""``lfsim factorize VIEWS --rank T --beta B --iterations K --out MASKS``: views → mask file.

Loads a views file, runs :func:`lfsim.factorize` with a progress bar (iteration, energy, PSNR),
writes the mask file (``docs/formats.md``) and optionally a metrics JSON: PSNR per view and
overall, the perceived brightness β (lfsim's and the paper's convention), the energy/PSNR
history, seconds per iteration, method and setup.

β: lfsim's β is the perceived brightness, ``(1/T) Σ_t F_t G_t ≈ β·L``; ``--paper-beta`` reads
B in the paper's convention (``Σ_t F_t G_t ≈ β_paper·L``, so β = B / T).
"""

from __future__ import annotations

import time

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser(
        "factorize", help="factorize a views file into T front/rear masks",
        description="Factorize the target views of VIEWS into T time-multiplexed front and rear "
                    "masks (weighted multiplicative updates) and write a mask file.")
    p.add_argument("views", metavar="VIEWS", help="views file (lfsim-views EXR, e.g. from `lfsim render`)")
    p.add_argument("--rank", "-T", type=int, required=True, metavar="T", help="number of sub-frames T (>= 1)")
    p.add_argument("--beta", "-b", type=float, required=True, metavar="B",
                   help="brightness β: perceived = β·target (lfsim convention; see --paper-beta)")
    p.add_argument("--paper-beta", action="store_true",
                   help="B is the paper's β (Σ_t F_t G_t ≈ β·L): lfsim's β = B / T")
    p.add_argument("--iterations", "-k", type=int, required=True, metavar="K", help="iterations (>= 1)")
    p.add_argument("--method", "-m", default="exact", metavar="M",
                   help="factorization method (default: exact; see `lfsim.METHODS`)")
    p.add_argument("--init", metavar="MASKS", help="warm start from this mask file (same display and rank)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random initial masks (default 0)")
    p.add_argument("--out", "-o", required=True, metavar="MASKS", help="output mask file (.exr)")
    p.add_argument("--metrics", metavar="JSON", help="write PSNR per view, history and timings as JSON")
    p.add_argument("--backend", choices=("llvm", "cuda"), default="llvm",
                   help="Dr.Jit backend (default llvm: CPU)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    return p


def _check_args(args) -> None:
    from ._args import check_outputs

    if args.rank < 1:
        raise ValueError(f"--rank must be >= 1, got {args.rank}")
    if args.iterations < 1:
        raise ValueError(f"--iterations must be >= 1, got {args.iterations}")
    if not (args.beta > 0 and args.beta < float("inf")):
        raise ValueError(f"--beta must be a positive number (finite, > 0), got {args.beta}")
    # before any work: an output must not replace an input, and every output must be writable
    check_outputs({"VIEWS": args.views, "--init": args.init}, {"--out": args.out, "--metrics": args.metrics})


def run(args) -> int:
    _check_args(args)
    import warnings

    import numpy as np

    from .. import __version__
    from .._files import atomic_write_json
    from .._console import LfsimWarning, progress as progress_bar, warn
    from ..factorization import METHODS, check_size, factorize, target_warnings
    from ..io import load_masks, load_views, read_views_meta, save_masks
    from ..masks import beta_from_paper, beta_to_paper
    from ..weights import tracked_weights
    from .evaluate import METRICS_FORMAT, METRICS_VERSION, _finite, check_same_geometry, evaluate_masks

    if args.method not in METHODS:
        raise ValueError(f"unknown factorization method {args.method!r}; valid methods: {', '.join(sorted(METHODS))}")
    if args.backend != "llvm":          # fail early, with a one-line message, if CUDA is unusable
        from ..backends import jit_backend
        try:
            jit_backend(args.backend)
        except RuntimeError as exc:
            raise ValueError(f"--backend {args.backend}: {exc}") from None
    T, K = args.rank, args.iterations
    beta = beta_from_paper(args.beta, T) if args.paper_beta else float(args.beta)
    views, eyes, display = load_views(args.views)
    views_meta = read_views_meta(args.views)
    try:
        check_size(views.shape[0], *display.shape, T)
    except ValueError as exc:
        raise ValueError(f"--rank {T}: {exc}") from None

    init = None
    if args.init:
        init = load_masks(args.init)
        check_same_geometry(init.display, display, what_a=f"--init {args.init}", what_b=f"views {args.views}")
        if init.rank != T:
            raise ValueError(f"--init {args.init} has rank {init.rank}, but --rank is {T}")

    # black targets / β that clips: warn here, naming the file (the library's own, unnamed
    # warnings of the same checks are silenced below)
    for msg in target_warnings(views, beta, tracked_weights(eyes, display).masks, rank=T,
                               source=f"views {args.views}"):
        warn(msg)

    bar = progress_bar(K, desc=f"factorize T={T} {args.method}", unit="it", disable=True if args.quiet else None)

    def progress(*cb_args):              # callback(record); callback(iteration, record) also works
        record = cb_args[-1]
        post = {}
        if record.get("energy") is not None:
            post["energy"] = f"{record['energy']:.4g}"
        if record.get("psnr_db") is not None:
            post["psnr"] = f"{record['psnr_db']:.2f} dB"
        bar.set_postfix(post, refresh=False)
        bar.update(1)

    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="target views: ", category=LfsimWarning)
            result = factorize(views, eyes, display, rank=T, beta=beta, iterations=K, method=args.method,
                               init=init, seed=args.seed, backend=args.backend, callback=progress)
    except BaseException:
        bar.leave = False                # erase the bar: the error message stays one line
        raise
    finally:
        bar.close()
    wall = time.perf_counter() - t0

    masks = result.masks
    masks.extra = {**masks.extra, "views_file": str(args.views), "seed": args.seed,
                   "init": None if init is None else str(args.init),
                   "beta_argument": float(args.beta), "paper_beta": bool(args.paper_beta)}
    save_masks(args.out, masks)

    history = [dict(r) for r in result.history]
    seconds = [float(r["seconds"]) for r in history if r.get("seconds") is not None]
    ev = evaluate_masks(masks, views, eyes, display)
    print(f"wrote {args.out}: T = {T}, {K} iterations ({args.method}), PSNR {ev['psnr_db']:.2f} dB at "
          f"β = {beta:.4g} (paper β = {beta_to_paper(beta, T):.4g}), "
          f"{(np.median(seconds) if seconds else wall / K) * 1e3:.1f} ms/iteration (median; total {wall:.1f} s)")

    if args.metrics:
        atomic_write_json(args.metrics, {
            "format": METRICS_FORMAT, "version": METRICS_VERSION, "command": "factorize",
            "software_version": __version__,
            "views_file": str(args.views), "masks_file": str(args.out),
            "method": args.method, "backend": getattr(result, "backend", args.backend),
            "rank": T, "iterations": K, "seed": args.seed,
            "init": None if init is None else str(args.init),
            "beta_argument": float(args.beta), "paper_beta": bool(args.paper_beta),
            **_finite(ev),
            "initial_energy": _finite(getattr(result, "initial_energy", None)),
            "energy": _finite([r.get("energy") for r in history]),
            "history": [_finite(r) for r in history],
            # median: robust to the first iteration, which includes Dr.Jit's kernel compilation
            "seconds_per_iteration": float(np.median(seconds)) if seconds else wall / K,
            "seconds_per_iteration_mean": float(np.mean(seconds)) if seconds else wall / K,
            "first_iteration_seconds": seconds[0] if seconds else None,
            "total_seconds": wall,
            "setup": {"display": display.to_dict(), "eyes_m": eyes.tolist(), "num_views": int(views.shape[0]),
                      "views_meta": views_meta.get("meta", {})},
        })
    return 0
