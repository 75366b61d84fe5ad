"""``lfsim demo [--out results/demo]``: the main job end to end on the default scene.

Renders the two tracked eyes' target views of the default scene (Mitsuba) on a native-pitch
crop of the prototype panel, factorizes them into T front/rear masks (Dr.Jit core), simulates
what the eyes perceive through the dual-LCD stack (default model rung), and writes to ``--out``:

* ``targets.exr`` (views file), ``masks.exr`` (mask file), ``perceived.exr`` (views file of the
  perceived views through the stack, ÷β), plus sRGB PNGs of targets and perceived views;
* ``psnr.json``: PSNR per eye (ideal stack and the chosen rung), β in both conventions, the
  perceived brightness, timings of every stage and the exact setup;
* ``summary.png``: a one-page summary figure.

It is what ``make demo`` runs; on 2 CPU cores it takes a few minutes (first-time kernel
compilation and the render included).
"""

from __future__ import annotations

import time

__all__ = ["add_parser", "run", "DEFAULT_SCENE", "DEFAULT_CROP"]

#: The demo's scene: fine detail near the display plane, the paper's Fig. 1 scene analogue.
DEFAULT_SCENE = "fairy"
#: The demo's native-pitch crop of the 1920×1080 prototype panel (columns, rows).
DEFAULT_CROP = (480, 270)
#: The files the demo writes into ``--out``.
OUTPUT_FILES = ("targets.exr", "masks.exr", "perceived.exr", "psnr.json", "summary.png",
                "target_left.png", "target_right.png", "perceived_left.png", "perceived_right.png")


def _crop(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--crop must look like 480x270, got {text!r}") from None
    if w < 2 or h < 2:
        raise ValueError(f"--crop must be at least 2x2 pixels, got {text!r}")
    return w, h


def _viewer_cm(text: str) -> list[float]:
    """``"x,y,z"`` (cm) → three finite floats; ValueError (one line) otherwise."""
    import math

    parts = text.split(",")
    try:
        head = [float(v) for v in parts]
    except ValueError:
        head = []
    if len(head) != 3 or not all(math.isfinite(v) for v in head):
        raise ValueError(f"--viewer must be x,y,z in cm (e.g. 0,0,75), got {text!r}")
    return head


def _check_args(args) -> None:
    """One-line ValueErrors for every bad number, before anything is rendered or written."""
    import math

    if args.rank < 1:
        raise ValueError(f"--rank must be >= 1, got {args.rank}")
    if args.iterations < 1:
        raise ValueError(f"--iterations must be >= 1, got {args.iterations}")
    if not (math.isfinite(args.beta_paper) and args.beta_paper > 0):
        raise ValueError(f"--beta-paper must be a positive finite number, got {args.beta_paper}")
    if not (math.isfinite(args.ipd_cm) and args.ipd_cm > 0):
        raise ValueError(f"--ipd-cm must be a positive finite distance in cm, got {args.ipd_cm}")
    if args.spp is not None and args.spp < 1:
        raise ValueError(f"--spp must be >= 1, got {args.spp}")


def add_parser(subparsers):
    p = subparsers.add_parser("demo", help="render → factorize → simulate → PSNR + summary figure (make demo)",
                              description=__doc__)
    p.add_argument("--out", default="results/demo", help="output folder (default: results/demo)")
    p.add_argument("--scene", default=DEFAULT_SCENE, help=f"scene name or XML file (default: {DEFAULT_SCENE})")
    p.add_argument("--crop", default="x".join(map(str, DEFAULT_CROP)),
                   help="native-pitch window of the prototype panel, WxH (default: %(default)s)")
    p.add_argument("--viewer", default="0,0,75", help="head centre x,y,z in cm (default: 0,0,75)")
    p.add_argument("--ipd-cm", type=float, default=6.5, help="interpupillary distance, cm (default 6.5)")
    p.add_argument("--rank", type=int, default=4, help="time-multiplexed sub-frames T (default 4, as the paper)")
    p.add_argument("--beta-paper", type=float, default=0.5,
                   help="brightness β in the paper's convention (default 0.5; lfsim β = β_paper/T)")
    p.add_argument("--iterations", type=int, default=100, help="factorization iterations (default 100)")
    p.add_argument("--method", default="exact", help="factorization method (default exact)")
    p.add_argument("--model", default=None, help="stack model rung (default: the stack's DEFAULT_RUNG)")
    p.add_argument("--spp", type=int, default=None, help="fixed samples per pixel (default: noise-targeted)")
    return p


def run(args) -> int:
    from pathlib import Path

    import numpy as np

    from .. import Display, beta_from_paper, eyes_from_head, factorize, reconstruct, save_masks, save_views
    from .._console import progress as progress_bar
    from .._files import atomic_path, atomic_write_json
    from ..evaluation.cases import score
    from ..factorization import check_size
    from ..geometry import check_eyes, perceived_fov_deg
    from ..plotting.style import save_figure, to_srgb
    from ..plotting.summary import plot_demo_summary
    from ._args import check_outputs

    _check_args(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file; the demo writes a folder of outputs")
    w, h = _crop(args.crop)
    display = Display.prototype().crop(w, h)
    head_cm = _viewer_cm(args.viewer)
    head = np.asarray(head_cm) / 100.0
    yaw = -float(np.degrees(np.arctan2(head[0], head[2])))
    eyes = check_eyes(eyes_from_head(head, args.ipd_cm / 100.0, yaw_deg=yaw), name="--viewer eyes", display=display)
    check_size(len(eyes), h, w, args.rank)             # --rank / --crop too big: fail before rendering
    # every file the demo writes: none may be the scene file, each must be writable
    check_outputs({"--scene": args.scene} if Path(args.scene).is_file() else {},
                  {f"--out ({name})": out / name for name in OUTPUT_FILES})
    out.mkdir(parents=True, exist_ok=True)
    beta = beta_from_paper(args.beta_paper, args.rank)
    stages, seconds = [], {}

    def say(msg):
        print(f"[demo] {msg}", flush=True)

    # 1. targets -------------------------------------------------------------------------------
    t0 = time.perf_counter()
    from ..render import render_views, select_variant

    variant = select_variant()
    say(f"rendering {len(eyes)} views of '{args.scene}' at {w}x{h} (Mitsuba {variant}) ...")
    kw = {"spp": args.spp} if args.spp else {}

    def progress(done, total, rec=None):
        say(f"  view {done}/{total} rendered")

    targets, render_info = render_views(args.scene, eyes, display, progress=progress, return_info=True, **kw)
    targets = np.asarray(targets, np.float32)
    stages.append("render")
    scene_desc = f"scene '{args.scene}'"
    seconds["targets"] = time.perf_counter() - t0
    save_views(out / "targets.exr", targets, eyes, display, meta=render_info.to_meta())

    # 2. factorize -----------------------------------------------------------------------------
    say(f"factorizing: T = {args.rank}, β_paper = {args.beta_paper:g} (lfsim β = {beta:g}), "
        f"{args.iterations} iterations, method '{args.method}' ...")
    t0 = time.perf_counter()
    with progress_bar(args.iterations, desc="factorize", unit="it") as bar:
        res = factorize(targets, eyes, display, rank=args.rank, beta=beta, iterations=args.iterations,
                        method=args.method, seed=0, callback=lambda entry: bar.update(1))
    seconds["factorize"] = time.perf_counter() - t0
    stages.append("factorize")
    masks = res.masks
    masks.extra.update({"scene": args.scene, "beta_paper": args.beta_paper})
    save_masks(out / "masks.exr", masks)

    # 3. simulate through the stack --------------------------------------------------------------
    ideal = np.asarray(reconstruct(masks, eyes, display), np.float32)
    perceived = {"ideal stack": ideal / beta}
    psnr = {"ideal": score(ideal, targets, eyes, display, beta)}
    t0 = time.perf_counter()
    from ..stack import DEFAULT_RUNG, simulate

    model = args.model or DEFAULT_RUNG
    say(f"simulating the perceived views through the '{model}' stack rung ...")
    sim = np.asarray(simulate(masks, eyes, display, model=model), np.float32)
    stages.append("simulate")
    if model != "ideal":
        perceived[f"{model} stack"] = sim / beta
        psnr[model] = score(sim, targets, eyes, display, beta)
    seconds["simulate"] = time.perf_counter() - t0
    save_views(out / "perceived.exr", np.clip(sim / beta, 0, None), eyes, display,
               meta={"what": f"perceived views through the '{model}' stack rung, divided by beta", "beta": beta})
    for i, name in enumerate(("left", "right")):
        for label, imgs in (("target", targets), ("perceived", sim / beta)):
            import OpenImageIO as oiio

            img = (to_srgb(imgs[i]) * 255 + 0.5).astype(np.uint8)
            with atomic_path(out / f"{label}_{name}.png") as tmp:
                o = oiio.ImageOutput.create(str(tmp))
                o.open(str(tmp), oiio.ImageSpec(img.shape[1], img.shape[0], 3, "uint8"))
                o.write_image(img)
                o.close()

    # 4. numbers + summary -------------------------------------------------------------------------
    hist = {"iteration": [e["iteration"] for e in res.history],
            "psnr_db": [e["psnr_db"] for e in res.history], "energy": [e["energy"] for e in res.history],
            "seconds": [e["seconds"] for e in res.history]}
    record = {
        "scene": args.scene, "scene_desc": scene_desc,
        "display": display.to_dict(), "crop": [w, h], "native_pitch": True,
        "eyes_m": eyes.tolist(), "perceived_fov_deg": list(perceived_fov_deg(eyes, display)),
        "rank": args.rank, "beta": beta, "beta_paper": args.beta_paper, "iterations": args.iterations,
        "method": args.method, "model": model,
        "psnr_db": {k: {"left": v[0], "right": v[1], "mean": float(np.mean(v))} for k, v in psnr.items()},
        "perceived_mean": float(np.mean(sim)), "target_mean": float(np.mean(targets)),
        "seconds": seconds, "seconds_per_iteration": float(np.median(hist["seconds"])) if hist["seconds"] else None,
        "stages": stages, "history": hist,
        "render": render_info.to_meta(),
    }
    atomic_write_json(out / "psnr.json", _jsonable(record))
    text = "\n".join([
        f"scene: {scene_desc}; display: {w}×{h} native-pitch crop of the prototype",
        f"  (pp 0.311 mm, d 3.3 cm); eyes at head {head_cm} cm, IPD {args.ipd_cm:g} cm",
        f"T = {args.rank}, β_paper = {args.beta_paper:g} → lfsim β = {beta:g} (perceived brightness)",
        f"method {args.method}, {args.iterations} iterations; stack rung '{model}'",
        *[f"PSNR {k:>9s}: left {v[0]:.2f} dB, right {v[1]:.2f} dB" for k, v in psnr.items()],
        f"time: targets {seconds['targets']:.1f} s, factorize {seconds['factorize']:.1f} s, "
        f"simulate {seconds['simulate']:.1f} s",
    ])
    fig, _ = plot_demo_summary(targets, masks.front, masks.rear, perceived, history=hist,
                               psnr_rows=[(f"{k} stack" if k != "ideal" else "ideal stack", v) for k, v in psnr.items()],
                               text=text, title="lfsim demo: head-tracked dual-layer light field display")
    save_figure(fig, out / "summary", formats=("png",), dpi=110)   # PNG only (an SVG of the images is ~4 MB)
    say("done. Outputs:")
    for name in ("summary.png", "psnr.json", "masks.exr", "targets.exr", "perceived.exr",
                 "perceived_left.png", "perceived_right.png"):
        say(f"  {out / name}")
    for k, v in psnr.items():
        say(f"PSNR ({k}): left {v[0]:.2f} dB, right {v[1]:.2f} dB")
    return 0


def _jsonable(obj):
    from ..evaluation.sweep import json_clean

    return json_clean(obj)
