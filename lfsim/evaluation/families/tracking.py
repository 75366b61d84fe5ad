"""Warm-started tracking: PSNR per frame for k iterations per frame along a moving-head path, with
cold-start references (``figure = "tracking"``)."""

from __future__ import annotations

from dataclasses import dataclass

from ..cases import base_case
from ..config import Experiment, Section, Viewer
from ._common import brightness_note, caption as std_caption, sweep_of, with_sections


@dataclass(frozen=True)
class Sweep(Section):
    """``[sweep]``: warm iterations per frame ``k_iterations``; the head path (x from, to; cm),
    ``frames`` and the cold-start iterations of frame 0 (and of the converged reference)."""

    k_iterations: tuple = (1, 2, 5, 10)
    frames: int = 12
    path_cm: tuple = (-15.0, 15.0)
    cold_iterations: int = 100


def _sequence(sw: Sweep) -> dict:
    return {"path_cm": list(sw.path_cm), "frames": int(sw.frames), "cold_iterations": int(sw.cold_iterations)}


def cases(exp: Experiment) -> list[dict]:
    """One sequence per k, then a converged cold start at every frame, then a cold start with the
    largest k's budget."""
    sw = sweep_of(Sweep, exp)
    seq = _sequence(sw)
    base = base_case(exp.config, kind="sequence")
    kmax = int(max(sw.k_iterations))
    out = [with_sections(base, sequence={**seq, "k": int(k)}) for k in sw.k_iterations]
    out.append(with_sections(base, sequence={**seq, "k": seq["cold_iterations"], "cold": True}))
    out.append(with_sections(base, sequence={**seq, "k": kmax, "cold": True, "cold_iterations": kmax}))
    return out


def rows(exp: Experiment, results: list[dict]) -> list[dict]:
    ks = list(sweep_of(Sweep, exp).k_iterations)
    kmax = int(max(ks))
    xs = results[0]["head_x_cm"]
    out = []
    for k, r in zip(ks + ["cold", f"cold-{kmax}"], results):
        for f, (x, p) in enumerate(zip(xs, r["psnr_frames_db"])):
            out.append({"k": k, "frame": f, "head_x_cm": x, "psnr_db": p,
                        "flicker": r["flicker"][f - 1] if f > 0 else None, "frame_seconds": r["frame_seconds"][f]})
    return out


def plot(exp: Experiment, rows: list[dict], results: list[dict]):
    from ...plotting.tracking import plot_tracking_sequence

    ks = list(sweep_of(Sweep, exp).k_iterations)
    kmax = int(max(ks))
    series = {f"k = {k} warm iterations/frame": r["psnr_frames_db"] for k, r in zip(ks, results)}
    series[f"cold start, {kmax} iterations/frame (same budget)"] = results[-1]["psnr_frames_db"]
    flicker = {f"k = {k}": r["flicker"] for k, r in zip(ks, results)}
    flicker[f"cold, {kmax} it."] = results[-1]["flicker"]
    fig, _ = plot_tracking_sequence(results[0]["head_x_cm"], series, flicker=flicker,
                                    reference=results[-2]["psnr_frames_db"],
                                    title=exp.title or "Warm-started tracking")
    return fig


def caption(exp: Experiment, rows: list[dict], results: list[dict]) -> str:
    cold = int(sweep_of(Sweep, exp).cold_iterations)
    xs = results[0]["head_x_cm"]
    step = abs(xs[1] - xs[0]) if len(xs) > 1 else 0.0
    dist = Viewer.of(base_case(exp.config).get("viewer")).distance_cm
    extra = (f"Head moves {xs[0]:g} → {xs[-1]:g} cm in x ({step:.2g} cm/frame) at {dist:g} cm; frame 0 cold-started "
             f"with {cold} iterations, then k warm-started iterations per frame from the previous masks "
             f"(paper §4.2.1). Dashed: {cold} iterations from a random init at every frame. "
             f"{brightness_note(results)}")
    return std_caption(exp, extra)
