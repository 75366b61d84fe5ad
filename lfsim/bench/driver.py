"""Benchmark section ``driver``: the live loop's achievable update rate and latency.

For a 480×270 native-pitch crop and the full 1920×1080 panel (same code, same settings), one
run of the live loop each: a simulated tracker (60 Hz, no latency of its own) feeds
:class:`lfsim.driver.LiveLoop` (analytic plane targets, ``k = 5`` warm-started ``exact``
iterations, T = 4, two eyes) driving the headless EGL backend. The virtual clock is charged
with the measured compute time of each update (``charge_compute=True``), so the reported
latency is "tracker sample → first photon" with real computation and the panel timing of a
144 Hz display. Reported per size: the parts of an update (targets, factorization, drive
conversion + submit, GL upload), the achievable update rate 1 / (their sum), the end-to-end
latency, and the headless playback rate alone (one frame = draw + finish of both panels;
Mesa llvmpipe on CPU). Ratios 1080p / 480×270 are printed side by side. On a machine with
CUDA the factorization runs on ``backend="cuda"`` (the rest is unchanged).
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["run"]


def _jit_backend() -> str:
    try:
        from ..backends import jit_backend as backend
        backend("cuda")
        return "cuda"
    except Exception:          # noqa: BLE001 - no CUDA here
        return "llvm"


def _case(width: int, height: int, *, updates: int, iterations: int, jit: str) -> dict:
    from ..driver import Player, VirtualClock
    from ..driver.gl import HeadlessBackend
    from ..driver.live import LiveLoop
    from ..geometry import Display
    from ..live_sources import PlanesSource, factorize_masks
    from ..tracking import HeadPath, SimulatedTracker, ViewConePolicy

    disp = Display.prototype()
    if (width, height) != (disp.width, disp.height):
        disp = disp.crop(width, height)
    clock = VirtualClock()
    be = HeadlessBackend((width, height), disp.bit_depth, "span")
    upload_s = []

    class _Timed:                                   # time GL uploads inside the engine
        def __init__(self, inner):
            self.inner = inner
            self.panel_size, self.bit_depth, self.vsync = inner.panel_size, inner.bit_depth, False

        def upload(self, slot, dset):
            t = time.perf_counter()
            self.inner.upload(slot, dset)
            self.inner.ctx.finish()
            upload_s.append(time.perf_counter() - t)

        def present(self, slot, t):
            self.inner.present(slot, t)

    try:
        player = Player(_Timed(be), fps=144.0, clock=clock)
        path = HeadPath.sweep(0.02, 2.0, 30.0, samples=601)
        trk = SimulatedTracker(path, rate_hz=60.0, start_s=0.0, clock=clock)
        loop = LiveLoop(trk, PlanesSource(disp), disp, player, factorize=factorize_masks, rank=4,
                        iterations=iterations, initial_iterations=iterations, cone=ViewConePolicy(enabled=False),
                        charge_compute=True, fk={"backend": jit, "history_psnr": False})
        # warm-up update (Dr.Jit kernel compilation), not counted
        loop.update()
        player.step()
        n0 = len(loop.updates)
        t_wall = time.perf_counter()
        while len([u for u in loop.updates[n0:] if u.first_photon_s is not None]) < updates:
            loop.update()
            player.step()
            if time.perf_counter() - t_wall > 600:
                break
        for _ in range(8):                          # let the last set reach the panels
            player.step()
        shown = [u for u in loop.updates[n0:] if u.first_photon_s is not None]
        up_s = upload_s[1:] or upload_s
        parts = {k: float(np.mean([getattr(u, k) for u in shown])) for k in ("targets_s", "factorize_s", "convert_s")}
        parts["upload_s"] = float(np.mean(up_s))
        compute = sum(parts.values())
        lat = np.array([u.latency_s for u in shown])
        disp_wait = np.array([u.parts()["display_s"] for u in shown])
        # playback alone: frames per second of the headless backend at this size
        frames = 24
        t = time.perf_counter()
        for i in range(frames):
            be.present(player._shown_slot, i % 4)
        be.ctx.finish()
        play_s = (time.perf_counter() - t) / frames
    finally:
        be.close()
    return {"size": [width, height], "updates": len(shown), "iterations": iterations, "jit_backend": jit,
            "parts_s": parts, "per_iteration_s": parts["factorize_s"] / iterations,
            "update_s": compute, "update_rate_hz": 1.0 / compute,
            "latency_s": {"mean": float(lat.mean()), "max": float(lat.max()),
                          "display_wait_mean": float(disp_wait.mean())},
            "headless_frame_s": play_s, "headless_fps": 1.0 / play_s}


def run(quick: bool) -> dict:
    jit = _jit_backend()
    k = 5
    small = _case(480, 270, updates=3 if quick else 10, iterations=k, jit=jit)
    full = _case(1920, 1080, updates=1 if quick else 5, iterations=k, jit=jit)
    rows = [("targets", "targets_s"), ("factorize", "factorize_s"), ("convert+submit", "convert_s"),
            ("GL upload", "upload_s")]
    print(f"live loop, T = 4, two eyes, k = {k} warm-started iterations, Dr.Jit {jit}; headless EGL backend")
    print(f"{'part':<18}{'480x270 (ms)':>14}{'1920x1080 (ms)':>16}{'ratio':>8}")
    for name, key in rows:
        a, b = small["parts_s"][key], full["parts_s"][key]
        print(f"{name:<18}{1e3 * a:>14.1f}{1e3 * b:>16.1f}{b / a:>8.1f}")
    print(f"{'update (sum)':<18}{1e3 * small['update_s']:>14.1f}{1e3 * full['update_s']:>16.1f}"
          f"{full['update_s'] / small['update_s']:>8.1f}")
    print(f"{'update rate (Hz)':<18}{small['update_rate_hz']:>14.2f}{full['update_rate_hz']:>16.2f}")
    print(f"{'latency mean (ms)':<18}{1e3 * small['latency_s']['mean']:>14.1f}{1e3 * full['latency_s']['mean']:>16.1f}"
          f"{full['latency_s']['mean'] / small['latency_s']['mean']:>8.1f}")
    print(f"{'playback (fps)':<18}{small['headless_fps']:>14.1f}{full['headless_fps']:>16.1f}"
          f"{small['headless_fps'] / full['headless_fps']:>8.1f}  (llvmpipe; a GPU presents at the panel rate)")
    return {"section": "driver", "cases": [small, full],
            "ratios_full_over_crop": {"update_s": full["update_s"] / small["update_s"],
                                      "factorize_s": full["parts_s"]["factorize_s"] / small["parts_s"]["factorize_s"],
                                      "latency_s": full["latency_s"]["mean"] / small["latency_s"]["mean"]}}
