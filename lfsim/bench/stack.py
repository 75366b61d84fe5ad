"""Benchmark: simulating two perceived views per rung of the stack model ladder.

Full run: the whole 1920×1080 prototype panel, T = 4, two eyes 75 cm away; quick: a 480×270
native-pitch crop. The TN response table is built (or loaded from the cache) once, before the
timings, and reported separately. Rungs are timed side by side in the same process; ratios are
relative to the ``ideal`` rung.
"""

from __future__ import annotations

import time

__all__ = ["run"]


def run(quick: bool) -> dict:
    import numpy as np

    from ..geometry import Display, eyes_from_head
    from ..stack import RUNGS, LCDStack, simulate, stack_tables
    from ..stack.panel import _MEMO

    panel = Display.prototype()
    disp = panel.crop(480, 270) if quick else panel
    T = 4
    rng = np.random.default_rng(0)
    H, W = disp.shape
    front = rng.uniform(0, 1, (T, H, W, 3)).astype(np.float32)
    rear = rng.uniform(0, 1, (T, H, W, 3)).astype(np.float32)
    eyes = eyes_from_head([0.0, 0.0, 0.75])
    stack = LCDStack()
    _MEMO.pop(stack.key(), None)
    t0 = time.perf_counter()
    stack_tables(stack)                       # from the disk cache if present
    t_table = time.perf_counter() - t0
    rec = {"size": [W, H], "rank": T, "views": 2, "table_seconds": t_table, "rungs": {}}
    print(f"stack table (build or cache load): {t_table:.2f} s")
    print(f"{'rung':10s} {'seconds':>9s} {'× ideal':>8s}   ({W}x{H}, T={T}, 2 views)")
    base = None
    for rung in RUNGS:
        simulate((front[:1, :8, :8], rear[:1, :8, :8]), eyes, disp.crop(8, 8), model=rung)   # warm-up
        t0 = time.perf_counter()
        simulate((front, rear), eyes, disp, model=rung)
        dt = time.perf_counter() - t0
        base = dt if base is None else base
        rec["rungs"][rung] = {"seconds": dt, "ratio_to_ideal": dt / base}
        print(f"{rung:10s} {dt:9.3f} {dt / base:8.1f}")
    return rec
