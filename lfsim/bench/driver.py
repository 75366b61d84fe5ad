"""Benchmark section ``driver``: the live loop's achievable update rate and latency.

For a 480×270 native-pitch crop and the full 1920×1080 panel, runs of the live loop: a
simulated tracker (60 Hz, no latency of its own) feeds :class:`lfsim.driver.LiveLoop` (``k = 5``
warm-started ``exact`` iterations, T = 4, two eyes) driving the headless EGL backend. The
virtual clock is charged with the measured compute time of each update
(``charge_compute=True``), so the reported latency is "tracker sample → first photon" with
real computation and the panel timing of a 144 Hz display. Reported per run: the parts of an
update (targets, factorization, drive conversion + submit, GL upload), the achievable update
rate 1 / (their sum), the end-to-end latency, and the headless playback rate alone (one frame
= draw + finish of both panels; Mesa llvmpipe on CPU).

Two code paths side by side in one run, at 480×270 (issue 12):

* ``old``: a new core per update (:func:`lfsim.live_sources.factorize_masks`) and fresh analytic
  ray-cast targets (:class:`lfsim.live_sources.PlanesSource`), no warm-up;
* ``new``: persistent cores (:class:`lfsim.live_sources.PersistentSolver`), the loop's warm-up
  of every view count (:meth:`lfsim.driver.live.LiveLoop.warm_up`) and targets looked up in a
  grid of views pre-rendered at start-up (:class:`lfsim.live_sources.ViewsLookup`, nearest; the
  grid's PSNR against the fresh ray-cast targets is reported).

And a *varying-view-count session* per path: a static head with tracker dropouts, so the
stale cone widens through several view counts (2 → … → 2·max_points) and back; reported: the
maximum and median update compute time, the view counts seen and the frozen-step recordings
(one per compile) made after start-up. 1920×1080 runs the new path only, with ray-cast targets
(a pre-rendered grid there would need 25 MB per view). On a machine with
CUDA the factorization runs on ``backend="cuda"`` (the rest is unchanged).
"""

from __future__ import annotations

import os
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


def _grid_source(disp, path_amplitude_m: float, ipd_m: float, spacing_m: float):
    """ViewsLookup over a 1-D row of eyes pre-rendered (PlanesSource) along the sweep; build time."""
    from ..geometry import DEFAULT_VIEW_DISTANCE_M
    from ..live_sources import PlanesSource, ViewsLookup

    half = path_amplitude_m + 0.5 * ipd_m + spacing_m
    x = np.arange(-half, half + 0.5 * spacing_m, spacing_m)
    eyes = np.stack([x, np.zeros_like(x), np.full_like(x, DEFAULT_VIEW_DISTANCE_M)], axis=1)
    t = time.perf_counter()
    views = PlanesSource(disp).targets(eyes)
    return ViewsLookup(views, eyes, disp, mode="nearest"), time.perf_counter() - t


def _grid_psnr(disp, grid, path) -> float:
    """Mean PSNR (dB, linear, peak 1) of grid-lookup targets against fresh ray-cast ones along ``path``."""
    from ..live_sources import PlanesSource

    exact = PlanesSource(disp)
    vals = []
    for t in np.linspace(0.0, path.duration_s, 7):
        x = path.at(t)[:3]
        e = np.array([[x[0] - 0.0325, x[1], x[2]], [x[0] + 0.0325, x[1], x[2]]])
        mse = float(np.mean((grid.targets(e).astype(np.float64) - exact.targets(e)) ** 2))
        vals.append(10.0 * np.log10(1.0 / max(mse, 1e-20)))
    return float(np.mean(vals))


def _loop(disp, clock, backend, trk, source, solver, *, iterations, jit, cone, stale_refresh_s=0.1, charge=True):
    from ..driver import Player
    from ..driver.live import LiveLoop

    player = Player(backend, fps=144.0, clock=clock)
    return LiveLoop(trk, source, disp, player, factorize=solver, rank=4, iterations=iterations,
                    initial_iterations=iterations, cone=cone, charge_compute=charge, stale_refresh_s=stale_refresh_s,
                    fk={"backend": jit, "history_psnr": False})


class _Timed:                                   # time GL uploads inside the engine
    def __init__(self, inner, upload_s):
        self.inner, self.upload_s = inner, upload_s
        self.panel_size, self.bit_depth, self.vsync = inner.panel_size, inner.bit_depth, False

    def upload(self, slot, dset):
        t = time.perf_counter()
        self.inner.upload(slot, dset)
        self.inner.ctx.finish()
        self.upload_s.append(time.perf_counter() - t)

    def present(self, slot, t):
        self.inner.present(slot, t)


def _case(width: int, height: int, *, updates: int, iterations: int, jit: str, path_name: str,
          grid: bool = True) -> dict:
    from ..driver import VirtualClock
    from ..driver.gl import HeadlessBackend
    from ..geometry import Display
    from ..live_sources import PersistentSolver, PlanesSource, factorize_masks
    from ..tracking import HeadPath, SimulatedTracker, ViewConePolicy

    disp = Display.prototype()
    if (width, height) != (disp.width, disp.height):
        disp = disp.crop(width, height)
    clock = VirtualClock()
    be = HeadlessBackend((width, height), disp.bit_depth, "span")
    upload_s: list = []
    extra = {}
    try:
        path = HeadPath.sweep(0.02, 2.0, 30.0, samples=601)
        trk = SimulatedTracker(path, rate_hz=60.0, start_s=0.0, clock=clock)
        if path_name == "old":
            source, solver = PlanesSource(disp), factorize_masks
        elif not grid:
            source, solver = PlanesSource(disp), PersistentSolver()
        else:
            source, extra["grid_build_s"] = _grid_source(disp, 0.02, trk.ipd_m, 0.002)
            extra["grid_views"] = int(source.eyes.shape[0])
            extra["grid_psnr_vs_raycast_db"] = _grid_psnr(disp, source, path)
            solver = PersistentSolver()
        loop = _loop(disp, clock, _Timed(be, upload_s), trk, source, solver, iterations=iterations, jit=jit,
                     cone=ViewConePolicy(enabled=False))
        player = loop.player
        if path_name != "old":
            extra["warm_up_s"] = loop.warm_up()["total_s"]
        # first update (compiles the kernels on the old path), not counted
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
    return {"path": path_name, "size": [width, height], "updates": len(shown), "iterations": iterations,
            "jit_backend": jit, "parts_s": parts, "per_iteration_s": parts["factorize_s"] / iterations,
            "update_s": compute, "update_rate_hz": 1.0 / compute,
            "latency_s": {"mean": float(lat.mean()), "max": float(lat.max()),
                          "display_wait_mean": float(disp_wait.mean())},
            "headless_frame_s": play_s, "headless_fps": 1.0 / play_s, **extra}


class _NullBackend:
    vsync = False

    def __init__(self, size, bits):
        self.panel_size, self.bit_depth = size, bits

    def upload(self, slot, dset):
        pass

    def present(self, slot, t):
        pass


def _varying(width: int, height: int, *, path_name: str, iterations: int, jit: str, max_points: int,
             duration_s: float) -> dict:
    """A session whose view count varies (stale cone widening); max update time, recordings after start-up."""
    from ..driver import VirtualClock
    from ..factorization.exact import FROZEN_STEPS
    from ..geometry import Display
    from ..live_sources import PersistentSolver, PlanesSource, factorize_masks
    from ..tracking import HeadPath, SimulatedTracker, ViewConePolicy
    import warnings

    disp = Display.prototype().crop(width, height)
    clock = VirtualClock()
    trk = SimulatedTracker(HeadPath.static(duration_s=60.0), rate_hz=30.0, stale_after_s=0.05, start_s=0.0,
                           dropouts=[(0.15, 0.5)], clock=clock)
    # the stale cone widens by 2.5 mm per refresh: N = 2, 8, 10, 14, 18 for max_points = 9
    cone = ViewConePolicy(hold_speed_m_s=0.05, max_points=max_points)
    solver = factorize_masks if path_name == "old" else PersistentSolver()
    FROZEN_STEPS.clear()                        # both paths start without recordings
    loop = _loop(disp, clock, _NullBackend((width, height), disp.bit_depth), trk, PlanesSource(disp), solver,
                 iterations=iterations, jit=jit, cone=cone, stale_refresh_s=0.05, charge=False)
    warm_s = loop.warm_up()["total_s"] if path_name != "old" else 0.0
    rec0 = FROZEN_STEPS.recordings()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop.run(duration_s, threaded=False)
    ups = loop.updates
    tot = np.array([u.targets_s + u.factorize_s + u.convert_s for u in ups])
    worst = int(np.argmax(tot))
    return {"path": path_name, "size": [width, height], "updates": len(ups), "max_points": max_points,
            "view_count_sequence": [u.constrained_points for u in ups], "update_s_sequence": tot.tolist(),
            "view_counts_seen": sorted({u.constrained_points for u in ups}),
            "warm_up_s": warm_s, "recordings_after_start_up": FROZEN_STEPS.recordings() - rec0,
            "update_s": {"max": float(tot.max()), "median": float(np.median(tot)),
                         "max_at_view_count": ups[worst].constrained_points},
            # factorize time per view count (what padding every N to the maximum would cost each update)
            "factorize_s_median_by_view_count": {
                str(n): float(np.median([u.factorize_s for u in ups if u.constrained_points == n]))
                for n in sorted({u.constrained_points for u in ups})}}


def _load() -> float:
    try:
        return float(os.getloadavg()[0])
    except OSError:
        return float("nan")


def run(quick: bool) -> dict:
    jit = _jit_backend()
    k = 5
    load0 = _load()
    n = 3 if quick else 10
    # old and new alternate (two rounds unless quick): the shared machine's load drifts between runs
    rounds = []
    for _ in range(1 if quick else 2):
        rounds.append((_case(480, 270, updates=n, iterations=k, jit=jit, path_name="old"),
                       _case(480, 270, updates=n, iterations=k, jit=jit, path_name="new")))
    old, new = rounds[-1]
    full = _case(1920, 1080, updates=1 if quick else 5, iterations=k, jit=jit, path_name="new", grid=False)
    vw, vh, mp, dur = (160, 90, 4, 0.6) if quick else (480, 270, 9, 0.7)
    var_old = _varying(vw, vh, path_name="old", iterations=k, jit=jit, max_points=mp, duration_s=dur)
    var_new = _varying(vw, vh, path_name="new", iterations=k, jit=jit, max_points=mp, duration_s=dur)
    load1 = _load()
    rows = [("targets", "targets_s"), ("factorize", "factorize_s"), ("convert+submit", "convert_s"),
            ("GL upload", "upload_s")]
    print(f"live loop, T = 4, two eyes, k = {k} warm-started iterations, Dr.Jit {jit}; headless EGL backend; "
          f"load average {load0:.2f} → {load1:.2f} ({os.cpu_count()} CPUs)")
    print(f"{'part':<18}{'480 old (ms)':>14}{'480 new (ms)':>14}{'old/new':>9}{'1080 new (ms)':>15}")
    for name, key in rows:
        a, b, c = old["parts_s"][key], new["parts_s"][key], full["parts_s"][key]
        print(f"{name:<18}{1e3 * a:>14.1f}{1e3 * b:>14.1f}{a / b:>9.2f}{1e3 * c:>15.1f}")
    print(f"{'update (sum)':<18}{1e3 * old['update_s']:>14.1f}{1e3 * new['update_s']:>14.1f}"
          f"{old['update_s'] / new['update_s']:>9.2f}{1e3 * full['update_s']:>15.1f}")
    print(f"{'update rate (Hz)':<18}{old['update_rate_hz']:>14.2f}{new['update_rate_hz']:>14.2f}"
          f"{new['update_rate_hz'] / old['update_rate_hz']:>9.2f}{full['update_rate_hz']:>15.2f}")
    print(f"{'latency mean (ms)':<18}{1e3 * old['latency_s']['mean']:>14.1f}{1e3 * new['latency_s']['mean']:>14.1f}"
          f"{old['latency_s']['mean'] / new['latency_s']['mean']:>9.2f}{1e3 * full['latency_s']['mean']:>15.1f}")
    print(f"{'playback (fps)':<18}{old['headless_fps']:>14.1f}{new['headless_fps']:>14.1f}{'':>9}"
          f"{full['headless_fps']:>15.1f}  (llvmpipe)")
    print(f"new targets: nearest of {new['grid_views']} pre-rendered views (2 mm apart, built in "
          f"{new['grid_build_s']:.1f} s), {new['grid_psnr_vs_raycast_db']:.1f} dB against the fresh ray-cast; "
          f"warm-up {new['warm_up_s']:.1f} s")
    print(f"varying view count ({vw}x{vh}, max_points {mp}, counts {var_new['view_counts_seen']}):")
    for r in (var_old, var_new):
        print(f"  {r['path']}: {r['updates']} updates, max update {1e3 * r['update_s']['max']:.0f} ms "
              f"(at N = {r['update_s']['max_at_view_count']}), median {1e3 * r['update_s']['median']:.0f} ms, "
              f"recordings after start-up {r['recordings_after_start_up']}, warm-up {r['warm_up_s']:.1f} s")
    if var_old["view_count_sequence"] == var_new["view_count_sequence"]:
        # same poses, same view counts, update by update: the old path's excess is its compile stall
        stall = np.array(var_old["update_s_sequence"]) - np.array(var_new["update_s_sequence"])
        i = int(np.argmax(stall))
        print(f"  compile stall of the old path (old − new, same update): max {1e3 * stall[i]:.0f} ms at update {i} "
              f"(N = {var_old['view_count_sequence'][i]}), {int(np.sum(stall > 0.5))} updates over 0.5 s")
        var_old["stall_max_s"] = float(stall[i])
    print("  update rate ratio new/old at 480x270 per round: "
          + ", ".join(f"{b['update_rate_hz'] / a['update_rate_hz']:.2f} ({a['update_rate_hz']:.2f} → "
                      f"{b['update_rate_hz']:.2f} Hz)" for a, b in rounds))
    by_n = var_new["factorize_s_median_by_view_count"]
    print("  factorize (new, median) by view count: " + ", ".join(f"N = {n}: {1e3 * v:.0f} ms" for n, v in by_n.items()))
    return {"section": "driver", "load_average": [load0, load1], "cpus": os.cpu_count(),
            "cases": [old, new, full], "varying_view_count": [var_old, var_new],
            "rounds_480": [{"old_hz": a["update_rate_hz"], "new_hz": b["update_rate_hz"]} for a, b in rounds],
            "ratios_new_over_old_480": {"update_rate": new["update_rate_hz"] / old["update_rate_hz"],
                                        "factorize_s": new["parts_s"]["factorize_s"] / old["parts_s"]["factorize_s"],
                                        "targets_s": new["parts_s"]["targets_s"] / old["parts_s"]["targets_s"]},
            "max_update_s_varying": {"old": var_old["update_s"]["max"], "new": var_new["update_s"]["max"]}}
