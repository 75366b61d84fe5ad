"""Live loop without stalls (issue 12): warm-up of every view count, persistent cores, same masks.

Speed-independent: compilations are counted (recordings of the frozen steps, cores built), not timed.
"""

from __future__ import annotations

import numpy as np
import pytest

import lfsim
from lfsim.driver import LiveLoop, Player, VirtualClock
from lfsim.factorization.exact import FROZEN_STEPS
from lfsim.geometry import Display
from lfsim.live_sources import PersistentSolver, PlanesSource, factorize_masks
from lfsim.tracking import HeadPath, SimulatedTracker, TrackerWarning, ViewConePolicy


class _Backend:
    vsync = False

    def __init__(self, size, bits=8):
        self.panel_size, self.bit_depth = size, bits

    def upload(self, slot, dset):
        pass

    def present(self, slot, t):
        pass


@pytest.fixture(scope="module")
def disp():
    return Display.prototype().crop(40, 24)


# --------------------------------------------------------------------------- enumeration
@pytest.mark.parametrize("kw, n_eyes, expected", [
    # hand-derived from ViewConePolicy.spec: 1 point, or 1 + min(need, M - 1) with need >= 3
    ({}, 2, (2, 8, 10, 12, 14, 16, 18)),                     # M = 9: 1, 4..9 per eye
    ({"max_points": 7}, 2, (2, 8, 10, 12, 14)),              # 1, 4..7
    ({"max_points": 4}, 1, (1, 4)),
    ({"max_points": 3}, 2, (2, 6)),                          # n = min(need >= 3, 2) = 2: 3 per eye
    ({"max_points": 2}, 2, (2, 4)),
    ({"max_points": 1}, 2, (2,)),
    ({"enabled": False}, 2, (2,)),
])
def test_view_counts_are_hand_derived_from_the_policy(kw, n_eyes, expected):
    assert ViewConePolicy(**kw).view_counts(n_eyes) == expected


def test_view_counts_cover_what_spec_produces(disp):
    # sweep required radius and distance through spec(): every produced count is enumerated
    pol = ViewConePolicy(max_points=9)
    seen = {pol.spec(r, z, disp).points_per_eye for r in np.linspace(0, 0.05, 400) for z in (0.4, 0.75, 1.5)}
    assert seen <= set(pol.points_per_eye_options())
    assert seen == set(pol.points_per_eye_options())        # and each one is reachable here


def test_view_counts_bad_input():
    with pytest.raises(ValueError, match="n_eyes"):
        ViewConePolicy().view_counts(0)


# --------------------------------------------------------------------------- the session
def _loop(disp, solver, *, fk=None, position_m=(0.0, 0.0, 0.75)):
    """Static head, tracker dropouts: the stale cone widens 2 → 8 → … points and falls back to 2."""
    clock = VirtualClock()
    trk = SimulatedTracker(HeadPath.static(position_m, duration_s=3.0), rate_hz=30.0, stale_after_s=0.05, start_s=0.0,
                           dropouts=[(0.2, 0.75), (0.9, 1.3)], clock=clock)
    player = Player(_Backend((disp.width, disp.height)), fps=144.0, clock=clock)
    cone = ViewConePolicy(hold_speed_m_s=0.1, max_points=7)
    loop = LiveLoop(trk, PlanesSource(disp), disp, player, factorize=solver, rank=2, beta=0.15, iterations=2,
                    initial_iterations=4, cone=cone, stale_refresh_s=0.02,
                    fk=dict({"backend": "llvm", "history_psnr": False}, **(fk or {})))
    return loop


def _run(loop):
    with pytest.warns(TrackerWarning):
        loop.run(1.5, threaded=False)
    return loop


@pytest.mark.filterwarnings("ignore::lfsim.tracking.TrackerWarning")
def test_warmed_session_with_varying_view_count_never_records_after_start_up(disp):
    FROZEN_STEPS.clear()
    solver = PersistentSolver()
    loop = _loop(disp, solver)
    info = loop.warm_up()
    assert info["view_counts"] == [2, 8, 10, 12, 14]          # ViewConePolicy(max_points=7), two eyes
    rec0, builds0, keys0 = FROZEN_STEPS.recordings(), solver.builds, set(FROZEN_STEPS.keys())
    assert builds0 == 5 and rec0 >= 5
    _run(loop)
    counts = {u.constrained_points for u in loop.updates}
    assert len(counts) >= 3 and 2 in counts and max(counts) > 8  # the view count did vary
    assert FROZEN_STEPS.recordings() == rec0                  # no recording (no compile) after start-up
    assert set(FROZEN_STEPS.keys()) == keys0
    assert solver.builds == builds0                            # no core built after start-up


@pytest.mark.filterwarnings("ignore::lfsim.tracking.TrackerWarning")
def test_warm_up_takes_several_eye_sets(disp):
    viewer = [[0.04 - 0.0325, -0.02, 0.45], [0.04 + 0.0325, -0.02, 0.45]]
    centred = [[-0.0325, 0.0, 0.75], [0.0325, 0.0, 0.75]]
    solver = PersistentSolver()
    loop = _loop(disp, solver)
    info = loop.warm_up([centred, viewer])
    assert info["view_counts"] == [2, 8, 10, 12, 14] and solver.builds == 5
    with pytest.raises(ValueError, match="warm_up: eyes"):
        loop.warm_up(np.zeros(3))
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        loop.warm_up(np.zeros((2, 2)))


def test_tap_counts_do_not_depend_on_the_viewer_at_160x90():
    # the recordings are keyed by N and the tables' tap counts (most view pixels a texel gathers
    # per axis); warm-up at one eye set serves every viewer only if those are constant. They are
    # from 160x90 up (front 3, rear 2 per axis; hand-derived bound of the bilinear footprint),
    # while a 40x24 crop can drop to 2 front y taps for some rings (docs/driver.md).
    from lfsim.geometry import free_cone_width
    from lfsim.raymap import build_tables
    from lfsim.tracking.cone import ConeSpec

    d = Display.prototype().crop(160, 90)
    pol = ViewConePolicy()
    for z in (0.45, 1.2):
        w = free_cone_width(d.pitch_m, z, d.spacing_m)
        for x, y in ((-0.05, -0.02), (0.05, 0.02)):
            eyes = np.array([[x - 0.0325, y, z], [x + 0.0325, y, z]])
            for p, ring in ((1, 0.0), (4, 0.5 * w), (9, 0.013), (9, 0.03)):
                t = build_tables(pol.eyes(eyes, ConeSpec(0.0, w, ring, p, False)), d)
                assert [t.inv[k][0].shape[2] for k in ("xF", "yF", "xG", "yG")] == [3, 3, 2, 2], (z, x, y, p, ring)


@pytest.mark.filterwarnings("ignore::lfsim.tracking.TrackerWarning")
def test_unwarmed_session_records_when_the_view_count_changes(disp):
    # the counter the test above relies on does see the stalls of the old behaviour
    FROZEN_STEPS.clear()
    loop = _run(_loop(disp, factorize_masks))
    counts = {u.constrained_points for u in loop.updates}
    assert FROZEN_STEPS.recordings() >= len(counts) >= 3


@pytest.mark.filterwarnings("ignore::lfsim.tracking.TrackerWarning")
def test_warmed_persistent_loop_gives_the_masks_of_the_unwarmed_loop(disp):
    FROZEN_STEPS.clear()

    def collecting(solver, out):
        def solve(*a, **kw):
            res = solver(*a, **kw)
            out.append((res.masks.front.copy(), res.masks.rear.copy()))
            return res
        return solve

    a, b = [], []
    old = _run(_loop(disp, collecting(factorize_masks, a)))
    new = _loop(disp, collecting(PersistentSolver(), b))
    new.warm_up()
    del b[:]                                                  # the warm-up's own factorizations
    _run(new)
    assert [u.constrained_points for u in new.updates] == [u.constrained_points for u in old.updates]
    assert len(a) == len(b) == len(old.updates) > 10
    for (fa, ra), (fb, rb) in zip(a, b):                      # every update, bit-identical
        assert np.array_equal(fa, fb) and np.array_equal(ra, rb)


def test_warm_up_leaves_the_loop_state_alone(disp):
    loop = _loop(disp, PersistentSolver())
    loop.warm_up()
    assert loop.masks is None and loop.updates == []
    with pytest.raises(ValueError, match="iterations"):
        loop.warm_up(iterations=0)


def test_persistent_solver_bad_input():
    with pytest.raises(ValueError, match="max_cores"):
        PersistentSolver(max_cores=0)
