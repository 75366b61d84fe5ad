"""Helpers shared by the figure families: case variants, section overrides, caption parts."""

from __future__ import annotations

from ..cases import base_case, clean_scene
from ..config import Experiment, deep_merge

__all__ = ["with_sections", "case_variants", "override_case", "brightness_note", "caption"]


def with_sections(case: dict, **sections) -> dict:
    """``case`` with tables merged (dict values) or keys replaced (other values); a new dict."""
    out = dict(case)
    for sec, vals in sections.items():
        if isinstance(vals, dict):
            out[sec] = {**out.get(sec, {}), **vals}
        else:
            out[sec] = vals
    return out


def override_case(base: dict, over: dict) -> dict:
    """A ``sweep.configs``/``sweep.cases`` entry (its ``label`` dropped) merged over a base case."""
    case = deep_merge(base, {k: v for k, v in over.items() if k != "label"})
    if "scene" in case:
        case["scene"] = clean_scene(case["scene"])
    return case


def case_variants(exp: Experiment) -> list[tuple[str, dict]]:
    """(label, base case) for each entry of ``sweep.configs`` (or the base config alone)."""
    base = base_case(exp.config)
    configs = exp.section("sweep").get("configs") or [{"label": "default"}]
    return [(c.get("label", "default"), override_case(base, c)) for c in configs]


def brightness_note(results: list[dict]) -> str:
    """The β (both conventions) the results were run with, in words."""
    b = sorted({(round(r["beta"], 6), round(r["beta_paper"], 6), r.get("rank")) for r in results if "beta" in r})
    if not b:
        return ""
    bp = sorted({y for _, y, _ in b})
    lo, hi = min(x for x, _, _ in b), max(x for x, _, _ in b)
    span = f"{lo:.3g}" if lo == hi else f"{lo:.3g}–{hi:.3g}"
    return (f"Brightness: β_paper = {', '.join(f'{v:g}' for v in bp)} (sum convention), i.e. perceived brightness "
            f"lfsim β = β_paper/T = {span}.")


def caption(exp: Experiment, extra: str = "", *, crops=None, methods=None) -> str:
    """The standard caption: the file's ``caption``, display window, targets, β, method, ``extra``."""
    from ...plotting.style import NATIVE_PITCH_NOTE

    cfg = exp.config
    parts = [exp.caption]
    disp = cfg.get("display", {})
    if crops:
        parts.append(f"Display: {', '.join(f'{w}×{h}' for w, h in crops)} px, each a {NATIVE_PITCH_NOTE}.")
    elif "crop" in disp:
        parts.append(f"Display: {disp['crop'][0]}×{disp['crop'][1]} px {NATIVE_PITCH_NOTE}.")
    if cfg.get("scene"):
        parts.append(f"Targets: {exp.scene.describe()}.")
    fact = cfg.get("factorize", {})
    if "beta_paper" in fact and "β_paper" not in extra:           # not twice (brightness_note)
        parts.append(f"β_paper = {fact['beta_paper']:g} (lfsim β = β_paper/T, e.g. {fact['beta_paper'] / 4:g} at T = 4).")
    if fact:
        its = f", {fact['iterations']} iterations" if "iterations" in fact else ""
        names = ", ".join(methods) if methods else exp.factorize.method
        parts.append(f"Method{'s' if methods and len(methods) > 1 else ''} {names}{its}.")
    if extra:
        parts.append(extra)
    if exp.quick:
        parts.append("[--quick: reduced setup]")
    return " ".join(p for p in parts if p)


def sweep_of(cls, exp: Experiment):
    """The family's typed ``[sweep]`` (``cls``, a :class:`~lfsim.evaluation.config.Section`)."""
    where = f"{exp.path or exp.name}: [sweep] (figure family {exp.figure!r})"
    return cls.of(exp.config.get("sweep"), where=where)
