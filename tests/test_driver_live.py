"""Live loop, recordings and replay: latency accounting, cone scaling, PSNR drop beyond the cone."""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import lfsim
from lfsim.driver import LiveLoop, NullBackend, Player, Recorder, VirtualClock
from lfsim.driver.recording import load_recording
from lfsim.evaluation.replay import replay
from lfsim.factorization._common import random_init
from lfsim.factorization.reference import reconstruct_reference, reference_factorize
from lfsim.geometry import Display, eyes_from_head
from lfsim.live_sources import PlanesSource, ViewsLookup
from lfsim.masks import Masks
from lfsim.tracking import (HeadPath, OpentrackUDP, SimulatedTracker, TrackerCalibration, TrackerWarning,
                            ViewConePolicy, encode_packet)
from tolerances import tol


def ref_factorize(views, eyes, display, *, rank, beta, iterations, method="exact", init=None, seed=0):
    """The float64 scipy reference core behind the factorize() signature (fast at test sizes)."""
    if init is None:
        f0, r0 = random_init(rank, display.shape, seed)
    else:
        f0, r0 = init.front, init.rear
    F, G, hist, _ = reference_factorize(views, eyes, display, front=f0, rear=r0, beta=beta, iterations=iterations)
    m = Masks(front=np.clip(F, 0, 1), rear=np.clip(G, 0, 1), display=display, eyes=eyes, beta=beta,
              method="reference", iterations=iterations)
    return SimpleNamespace(masks=m, history=hist)


BETA = 0.15


def ideal(masks, eyes, display):
    return reconstruct_reference(masks.front, masks.rear, eyes, display)


@pytest.fixture(scope="module")
def disp():
    return Display.prototype().crop(48, 32)


def _session(tmp, disp, tracker, source, clock, *, cone=None, iterations=4, record=True):
    player = Player(NullBackend((disp.width, disp.height)), fps=144.0, clock=clock)
    rec = None
    if record:
        rec = Recorder(tmp, {"display": disp.to_dict(), "source": source.describe(), "tracker": tracker.describe(),
                             "ipd_m": tracker.ipd_m, "rank": 2, "fps": 144.0})
    loop = LiveLoop(tracker, source, disp, player, rank=2, beta=BETA, iterations=iterations, initial_iterations=40,
                    factorize=ref_factorize, cone=cone or ViewConePolicy(enabled=False), recorder=rec)
    return loop, rec


def test_latency_parts_with_a_known_tracker_latency(tmp_path, disp):
    clock = VirtualClock()
    trk = SimulatedTracker(HeadPath.static(), rate_hz=24.0, latency_s=0.040, start_s=0.0, clock=clock)
    loop, rec = _session(tmp_path / "r", disp, trk, PlanesSource(disp), clock, record=False)
    loop.run(0.5, threaded=False)
    shown = [u for u in loop.updates if u.first_photon_s is not None]
    assert len(shown) >= 8
    T, period = 2, 1 / 144.0
    for u in shown:
        parts = u.parts()
        assert parts["tracker_s"] == pytest.approx(0.040)
        assert 0 <= parts["queue_s"] <= period + 1e-9                 # polled every frame
        # submitted → first photon: at most one cycle to the boundary plus the frame itself
        # (the very first frame is presented at once: its set waits 0)
        assert (0 < parts["display_s"] or u.index == 0) and parts["display_s"] <= T * period + period + 1e-9
        assert parts["total_s"] == pytest.approx(u.first_photon_s - u.capture_s)
        assert parts["targets_s"] > 0 and parts["factorize_s"] > 0
    summ = loop.latency_summary()
    assert summ["update_rate_hz"] == pytest.approx(24.0, rel=0.1)
    assert loop.player.stats.missed == 0


def test_stale_tracker_widens_the_cone(disp):
    clock = VirtualClock()
    trk = SimulatedTracker(HeadPath.static(), rate_hz=30.0, dropouts=[(0.3, 10.0)], stale_after_s=0.05,
                           start_s=0.0, clock=clock)
    cone = ViewConePolicy(hold_speed_m_s=0.1, max_points=7)
    loop, _ = _session(None, disp, trk, PlanesSource(disp), clock, cone=cone, record=False, iterations=1)
    with pytest.warns(TrackerWarning):
        loop.run(0.6, threaded=False)
    fresh = [u for u in loop.updates if not u.stale]
    stale = [u for u in loop.updates if u.stale]
    assert fresh and stale and all(u.constrained_points == 2 for u in fresh)
    assert stale[-1].constrained_points > 2                            # widened to a ring of points
    assert stale[-1].cone["required_m"] > stale[0].cone["required_m"]  # and keeps widening
    # refresh while stale is rate-limited to stale_refresh_s (0.1 s) over the 0.25 s of staleness
    assert len(stale) <= 4


def _replay_psnr(tmp, disp, *, noise_m, latency_s, cone=None):
    clock = VirtualClock()
    path = HeadPath.sweep(amplitude_m=0.02, period_s=2.0, duration_s=1.0)   # up to 6.3 cm/s
    trk = SimulatedTracker(path, rate_hz=48.0, latency_s=latency_s, noise_m=noise_m, start_s=0.0, seed=1, clock=clock)
    src = PlanesSource(disp, depths_m=(-0.04, 0.0, 0.03))
    loop, rec = _session(tmp, disp, trk, src, clock, cone=cone)
    loop.run(0.8, threaded=False)
    rec.close({"end_s": clock()}, loop.updates)
    rep = replay(tmp, simulator=ideal, rate_hz=36.0)
    return rep, loop


@pytest.mark.filterwarnings("ignore::lfsim.tracking.TrackerWarning")
def test_replay_psnr_drop_beyond_the_cone_and_recovery_with_scaled_cones(tmp_path, disp):
    free = disp.free_cone_width(0.75)                                   # 7.1 mm at 75 cm
    good, _ = _replay_psnr(tmp_path / "good", disp, noise_m=0.0002, latency_s=0.0)
    bad, _ = _replay_psnr(tmp_path / "bad", disp, noise_m=0.003, latency_s=0.2)
    gs, bs = good.summary(), bad.summary()
    assert gs["truth"] == "simulated-path" and gs["frames"] >= 20 and bs["frames"] >= 15
    g_ok, b_ok = good.update_index >= 0, bad.update_index >= 0
    # the accurate tracker keeps the true eyes inside the free cone; the noisy, late one does not
    assert good.eye_error_m[g_ok].max() < 0.5 * free
    assert bs["eye_error_m_mean"] > free
    # ... and the viewer sees the difference: a clear PSNR drop (measured ≈ 15 dB at this setup)
    assert gs["psnr_db_mean"] - bs["psnr_db_mean"] > 8.0, (gs, bs)
    assert gs["psnr_db_min"] > 25.0
    # within the bad run, frames far outside the cone are worse than the accurate run's worst
    far = bad.psnr_db[b_ok][bad.eye_error_m[b_ok] > 2 * free]
    assert far.size >= 5 and far.mean() < gs["psnr_db_min"]
    # brightness stays at β; flicker grows with the tracking error
    assert gs["brightness_mean"] == pytest.approx(BETA, rel=0.05)
    assert bs["flicker_rms_mean"] > 2 * gs["flicker_rms_mean"]
    # the recorded end-to-end latency includes the tracker's 200 ms
    lat = [u["latency"]["total_s"] for u in load_recording(tmp_path / "bad")["updates"] if u["latency"]["total_s"]]
    assert min(lat) >= 0.2
    # scaling the cone to the measured noise and latency (paper §3.3) recovers much of the loss
    # (measured: 20.0 → 27.0 dB, flicker / 3) at the price of 9 constrained points per eye
    coned, loop = _replay_psnr(tmp_path / "cone", disp, noise_m=0.003, latency_s=0.2, cone=ViewConePolicy())
    cs = coned.summary()
    assert max(u.constrained_points for u in loop.updates) > 2
    assert cs["psnr_db_mean"] > bs["psnr_db_mean"] + 3.0, (cs, bs)
    assert cs["flicker_rms_mean"] < bs["flicker_rms_mean"]


def test_recording_format(tmp_path, disp):
    clock = VirtualClock()
    trk = SimulatedTracker(HeadPath.static(), rate_hz=20.0, start_s=0.0, clock=clock)
    loop, rec = _session(tmp_path / "rec", disp, trk, PlanesSource(disp), clock, iterations=1)
    loop.run(0.3, threaded=False)
    rec.close({"end_s": clock()}, loop.updates)
    r = load_recording(tmp_path / "rec")
    assert r["session"]["format"] == "lfsim-recording" and r["session"]["version"] == 1
    assert len(r["tracker"]) == trk.stats.accepted
    assert [s["live_update"] for s in r["swaps"]] == [u["index"] for u in r["updates"]]
    for u in r["updates"]:
        m = lfsim.load_masks(tmp_path / "rec" / u["masks_file"])
        assert m.rank == 2 and m.extra["live_update"] == u["index"]
    with pytest.raises(ValueError, match="not empty"):
        Recorder(tmp_path / "rec", {})
    # a recording without mask files cannot be replayed, and says so
    clock2 = VirtualClock()
    trk2 = SimulatedTracker(HeadPath.static(), rate_hz=20.0, start_s=0.0, clock=clock2)
    player2 = Player(NullBackend((disp.width, disp.height)), clock=clock2)
    rec2 = Recorder(tmp_path / "nomasks", {"display": disp.to_dict(), "source": PlanesSource(disp).describe(),
                                           "tracker": trk2.describe(), "rank": 2}, masks_every=0)
    loop2 = LiveLoop(trk2, PlanesSource(disp), disp, player2, rank=2, iterations=1, initial_iterations=2,
                     factorize=ref_factorize, recorder=rec2, cone=ViewConePolicy(enabled=False))
    loop2.run(0.15, threaded=False)
    rec2.close({"end_s": clock2()}, loop2.updates)
    assert not list((tmp_path / "nomasks" / "masks").iterdir())
    with pytest.raises(ValueError, match="no mask files"):
        replay(tmp_path / "nomasks")
    s = json.loads((tmp_path / "rec" / "session.json").read_text())
    s["version"] = 7
    (tmp_path / "rec" / "session.json").write_text(json.dumps(s))
    with pytest.raises(ValueError, match="version' = 7"):
        replay(tmp_path / "rec")


def test_replay_shows_progress_per_frame(tmp_path, disp, capsys):
    clock = VirtualClock()
    trk = SimulatedTracker(HeadPath.static(), rate_hz=20.0, start_s=0.0, clock=clock)
    loop, rec = _session(tmp_path / "rec", disp, trk, PlanesSource(disp), clock, iterations=1)
    loop.run(0.2, threaded=False)
    rec.close({"end_s": clock()}, loop.updates)
    capsys.readouterr()
    rep = replay(tmp_path / "rec", simulator=ideal, max_frames=7, progress=True)
    err = capsys.readouterr().err
    assert rep.times_s.size == 7
    assert "replay rec" in err and "7/7" in err and "frame" in err
    replay(tmp_path / "rec", simulator=ideal, max_frames=7, progress=False)
    assert "replay rec" not in capsys.readouterr().err


def test_views_lookup(disp):
    eyes = np.array([[x, 0.0, 0.75] for x in np.linspace(-0.1, 0.1, 9)])
    views = PlanesSource(disp).targets(eyes)
    lut = ViewsLookup(views, eyes, disp)
    np.testing.assert_array_equal(lut.targets(eyes[[2, 5]] + [0.004, 0, 0]), views[[2, 5]])
    blend = ViewsLookup(views, eyes, disp, mode="blend", k=2)
    mid = blend.targets([[-0.1 + 0.0125, 0, 0.75]])                    # halfway between views 0 and 1
    np.testing.assert_allclose(mid[0], 0.5 * (views[0] + views[1]), atol=1e-5)
    with pytest.raises(ValueError, match="do not match"):
        ViewsLookup(views[:3], eyes, disp)


@pytest.mark.filterwarnings("ignore::lfsim.tracking.TrackerWarning")
def test_threaded_live_loop_with_udp_tracker(disp):
    """Real time: UDP packets over loopback drive updates that the engine swaps in.

    Independent of the machine's speed: the sender streams until told to stop, and the loop
    runs until it has shown 3 updates and presented 30 frames (``should_stop``), within a
    generous bound; the assertions are on counts and values, not on rates in a time window.
    """
    cal = TrackerCalibration.default()                   # tracker origin 75 cm out
    with OpentrackUDP(port=0, calibration=cal) as trk:
        player = Player(NullBackend((disp.width, disp.height)), fps=144.0)
        loop = LiveLoop(trk, PlanesSource(disp), disp, player, rank=2, beta=0.4, iterations=2, initial_iterations=5,
                        factorize=ref_factorize, cone=ViewConePolicy(enabled=False))
        stop = threading.Event()

        def sender():
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                i = 0
                while not stop.wait(1 / 60):             # ~60 Hz until the loop is done
                    s.sendto(encode_packet(2.0 * np.sin(i / 10), 0.0, 0.0, 0, 0, 0), ("127.0.0.1", trk.port))
                    i += 1

        def enough():
            shown = sum(u.first_photon_s is not None for u in list(loop.updates))
            return shown >= 3 and player.stats.presented > 30

        th = threading.Thread(target=sender)
        th.start()
        try:
            summary = loop.run(120.0, threaded=True, should_stop=enough, startup_timeout_s=120.0,
                               tracker_timeout_s=120.0)
        finally:
            stop.set()
            th.join()
    assert enough(), summary                              # stopped by the condition, not the 120 s bound
    shown = [u for u in loop.updates if u.first_photon_s is not None]
    last = shown[-1]
    np.testing.assert_allclose(np.asarray(last.eyes_m)[:, 2], 0.75, atol=tol.exact64)
    assert abs(np.mean(np.asarray(last.eyes_m)[:, 0])) <= 0.02 + 1e-12
    assert all(u.latency_s > 0 and u.parts()["tracker_s"] == 0 for u in shown)


def test_render_source_is_a_low_spp_render_views(disp):
    pytest.importorskip("mitsuba")
    from lfsim.live_sources import RenderSource, target_source
    from lfsim.render import render_views
    small = disp.crop(16, 12)
    src = target_source("plane", small, spp=2)
    assert isinstance(src, RenderSource) and src.describe()["spp"] == 2
    eyes = eyes_from_head([0.01, 0.0, 0.7])
    got = src.targets(eyes)
    ref = render_views("plane", eyes, small, spp=2, cache=False)
    assert got.shape == (2, 12, 16, 3) and got.dtype == np.float32
    np.testing.assert_array_equal(got, ref)                     # same seed, same settings: identical


_DRIVER_ALONE = r"""
import sys
from types import SimpleNamespace
import numpy as np
import lfsim
from lfsim.driver import LiveLoop, NullBackend, Player, VirtualClock
from lfsim.driver.interfaces import MaskSolver, TargetSource
from lfsim.geometry import Display
from lfsim.masks import Masks
from lfsim.tracking import HeadPath, SimulatedTracker, ViewConePolicy

class Grey:                                     # a duck-typed target source: uniform 0.25 views
    def targets(self, eyes):
        return np.full((len(eyes), 12, 16, 3), 0.25, np.float32)
    def describe(self):
        return {"kind": "grey"}

def solver(views, eyes, display, *, rank, beta, iterations, method, init, seed, **kw):
    half = np.full((rank, display.height, display.width, 3), 0.5, np.float32)
    return SimpleNamespace(masks=Masks(front=half, rear=half.copy(), display=display, eyes=eyes, beta=beta),
                           history=[{"psnr_db": 42.0}])

class Null:
    vsync = False
    def __init__(self, size, bits=8): self.panel_size, self.bit_depth = size, bits
    def upload(self, slot, dset): pass
    def present(self, slot, t): pass

disp = Display.prototype().crop(16, 12)
clock = VirtualClock()
trk = SimulatedTracker(HeadPath.static(), rate_hz=30.0, start_s=0.0, clock=clock)
player = Player(Null((16, 12)), fps=144.0, clock=clock)
assert isinstance(Grey(), TargetSource) and isinstance(solver, MaskSolver)
loop = LiveLoop(trk, Grey(), disp, player, factorize=solver, rank=2, cone=ViewConePolicy(enabled=False))
loop.run(0.2, threaded=False)
shown = [u for u in loop.updates if u.first_photon_s is not None]
assert len(shown) >= 4 and all(u.psnr_db == 42.0 for u in shown), loop.updates
heavy = sorted(m for m in sys.modules if m.split(".")[:2] in (["lfsim", "render"], ["lfsim", "factorization"],
               ["lfsim", "stack"], ["lfsim", "evaluation"], ["lfsim", "live_sources"]) or m in ("mitsuba", "drjit"))
print("HEAVY", heavy)
"""


def test_live_loop_runs_with_injected_source_and_solver_and_loads_no_renderer_or_core():
    """Through its narrow interface the driver runs a live session (tracker → targets → solver →
    swaps) with duck-typed parts, and loads neither the renderer, the factorization core, the
    stack, evaluation nor Mitsuba/Dr.Jit (checked in a fresh interpreter)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(Path(__file__).resolve().parents[1]),
                                                                    os.environ.get("PYTHONPATH")])))
    out = subprocess.run([sys.executable, "-c", _DRIVER_ALONE], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "HEAVY []" in out.stdout, out.stdout


def test_replay_lives_with_evaluation_not_in_the_driver():
    """Replay is simulation: lfsim.replay is lfsim.evaluation.replay.replay; the driver package
    offers the recorder and the format reader (from the ground floor), no replay."""
    import lfsim.driver
    import lfsim.driver.recording as recording
    import lfsim.evaluation.replay as ev
    import lfsim.recording_format as fmt

    assert lfsim.replay is ev.replay and ev.load_recording is fmt.load_recording
    assert recording.load_recording is fmt.load_recording and lfsim.driver.load_recording is fmt.load_recording
    for name in ("replay", "ReplayReport", "RenderSource", "PlanesSource", "ViewsLookup", "target_source"):
        assert not hasattr(lfsim.driver, name) and not hasattr(recording, name), name
