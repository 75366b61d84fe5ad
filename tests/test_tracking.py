"""Tracking: pose convention, calibration, opentrack UDP over loopback, simulated tracker, cones."""

from __future__ import annotations

import math
import socket
import struct
import time
import warnings

import numpy as np
import pytest

from lfsim.geometry import Display, eyes_from_head, free_cone_width
from lfsim.tracking import (HeadPath, HeadPose, MotionEstimator, OpentrackUDP, SimulatedTracker, TrackerCalibration,
                            TrackerWarning, ViewConePolicy, encode_packet, eyes_from_pose, make_tracker, parse_packet,
                            rotation_ypr, ypr_from_rotation)
from tolerances import tol


def _rot_x(deg):
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


# ------------------------------------------------------------------ pose convention
def test_eyes_from_pose_matches_geometry_yaw_only():
    for yaw in (-35.0, 0.0, 12.5):
        got = eyes_from_pose(HeadPose((0.02, -0.01, 0.7), yaw, 0.0, 0.0), 0.064)
        np.testing.assert_allclose(got, eyes_from_head((0.02, -0.01, 0.7), 0.064, yaw_deg=yaw), atol=tol.exact64)


def test_pitch_keeps_eyes_level_and_roll_tilts_them():
    e = eyes_from_pose(HeadPose((0, 0, 0.75), 0, 30, 0), 0.06)       # pitch about the ear-to-ear axis
    np.testing.assert_allclose(e, [[-0.03, 0, 0.75], [0.03, 0, 0.75]], atol=tol.exact64)
    e = eyes_from_pose(HeadPose((0, 0, 0.75), 0, 0, 90), 0.06)       # roll right: right eye below
    np.testing.assert_allclose(e, [[0, 0.03, 0.75], [0, -0.03, 0.75]], atol=tol.exact64)
    # forward axis for positive pitch points up: -z column of R rotated toward +y
    fwd = -rotation_ypr(0, 30, 0)[:, 2]
    np.testing.assert_allclose(fwd, [0, math.sin(math.radians(30)), -math.cos(math.radians(30))], atol=tol.exact64)


def test_ypr_roundtrip_and_eye_offset():
    rng = np.random.default_rng(1)
    for y, p, r in rng.uniform(-80, 80, (20, 3)):
        R = rotation_ypr(y, p, r)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=tol.exact64)
        np.testing.assert_allclose(ypr_from_rotation(R), (y, p, r), atol=tol.float64)
    # offset of 9 cm forward (head frame -z) with 90° yaw moves the mid-eye point toward +x
    e = eyes_from_pose(HeadPose((0, 0, 0.8), 90, 0, 0), 0.06, eye_offset_m=(0, 0, -0.09))
    np.testing.assert_allclose(e.mean(0), [0.09, 0, 0.8], atol=tol.exact64)


def test_eyes_behind_display_rejected():
    with pytest.raises(ValueError, match="behind the display"):
        eyes_from_pose(HeadPose((0, 0, 0.01), 90, 0, 0), 0.065)


def test_calibration_maps_and_inverts():
    cal = TrackerCalibration.from_ypr((0.05, 0.2, 0.7), 10, -20, 5)
    pose = HeadPose((0.03, -0.04, 0.1), 15, 5, -3)
    d = cal.to_display(pose)
    np.testing.assert_allclose(d.position, cal.rotation @ pose.position + [0.05, 0.2, 0.7], atol=tol.exact64)
    np.testing.assert_allclose(d.rotation, cal.rotation @ pose.rotation, atol=tol.exact64)
    back = cal.to_tracker(d)
    np.testing.assert_allclose(back.as_array(), pose.as_array(), atol=tol.float64)
    again = TrackerCalibration.from_dict(cal.to_dict())
    np.testing.assert_allclose(again.rotation, cal.rotation)
    with pytest.raises(ValueError, match="proper rotation"):
        TrackerCalibration(np.diag([1.0, 1.0, -1.0]), (0, 0, 0.7))
    with pytest.raises(ValueError, match="translation_m"):
        TrackerCalibration.from_dict({"rotation": np.eye(3).tolist()})


def test_tracker_calibration_module_says_which_calibration():
    """The tracker→display frame transform is lfsim.tracking.tracker_calibration (not a third
    module called ``calibration``, beside the drive and stack calibrations)."""
    import importlib.util

    from lfsim.tracking import tracker_calibration

    assert tracker_calibration.TrackerCalibration is TrackerCalibration
    assert TrackerCalibration.__module__ == "lfsim.tracking.tracker_calibration"
    assert importlib.util.find_spec("lfsim.tracking.calibration") is None

def test_identity_calibration_is_the_identity_and_the_75cm_default_says_so():
    pose = HeadPose((0.03, -0.04, 0.6), 15, 5, -3)
    ident = TrackerCalibration.identity()
    assert ident.name == "identity" and ident.translation_m == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(ident.to_display(pose).as_array(), pose.as_array(), atol=tol.float64)
    # the 75 cm viewer offset has its own name and is what an uncalibrated UDP tracker uses
    dflt = TrackerCalibration.default()
    assert dflt.name == "viewer-75cm" and dflt.translation_m == (0.0, 0.0, 0.75)
    np.testing.assert_allclose(dflt.to_display(HeadPose((0, 0, 0))).position, [0, 0, 0.75])
    shifted = TrackerCalibration.translation((0.0, 0.1, 0.7))
    np.testing.assert_allclose(shifted.to_display(pose).position, [0.03, 0.06, 1.3], atol=tol.exact64)
    with OpentrackUDP(port=0) as trk:
        assert trk.calibration.name == "viewer-75cm" and trk.calibration.translation_m == (0.0, 0.0, 0.75)


# ------------------------------------------------------------------ opentrack packets
def test_packet_roundtrip_and_rejections():
    pose = parse_packet(encode_packet(1.5, -2.0, 10.0, 5.0, -3.0, 1.0))
    np.testing.assert_allclose(pose.as_array(), [0.015, -0.02, 0.1, 5.0, -3.0, 1.0])
    good = encode_packet(0, 0, 0, 0, 0, 0)
    assert len(good) == 48 and good == struct.pack("<dddddd", 0, 0, 0, 0, 0, 0)
    for data, reason in [(good[:47], "truncated"), (b"", "truncated"), (good + b"\0", "oversized"),
                         (encode_packet(math.nan, 0, 0, 0, 0, 0), "non-finite"),
                         (encode_packet(0, 0, 0, math.inf, 0, 0), "non-finite"),
                         (encode_packet(900, 0, 0, 0, 0, 0), "out-of-range")]:
        with pytest.raises(ValueError, match=f"^{reason}"):
            parse_packet(data)


def _send(port, packets):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for p in packets:
            s.sendto(p, ("127.0.0.1", port))


@pytest.mark.filterwarnings("ignore::lfsim.tracking.TrackerWarning")
def test_udp_loopback_eye_positions():
    # tracker above the display, 20 cm up and 70 cm out, tilted 10° down (pitch −10°)
    cal = TrackerCalibration.from_ypr((0.0, 0.2, 0.7), 0.0, -10.0, 0.0)
    poses = [(x, -5.0 + 0.5 * i, 3.0 - 0.2 * i, 2.0 * i - 10, 0.0, 0.0) for i, x in enumerate(np.linspace(-8, 8, 20))]
    with OpentrackUDP(port=0, host="127.0.0.1", calibration=cal, ipd_m=0.063) as trk:
        assert trk.port != 0
        _send(trk.port, [encode_packet(*p) for p in poses])
        assert trk.wait_for(len(poses), timeout_s=3.0), f"only {trk.datagrams} datagrams arrived"
        r = trk.poll()
    assert r is not None and r.new and not r.stale
    assert trk.stats.accepted == len(poses) and trk.stats.rejected_total == 0
    assert r.seq == len(poses) - 1
    # independent derivation: position in metres, rotated about x by −10°, shifted; right axis from yaw only
    x, y, z, yaw = (np.array(poses[-1][:3]) * 0.01).tolist() + [poses[-1][3]]
    Rc = _rot_x(-10.0)
    head = Rc @ np.array([x, y, z]) + [0.0, 0.2, 0.7]
    right = Rc @ np.array([math.cos(math.radians(yaw)), 0.0, math.sin(math.radians(yaw))])
    np.testing.assert_allclose(r.eyes, [head - 0.0315 * right, head + 0.0315 * right], atol=tol.float64)


def test_udp_malformed_packets_counted_not_fatal():
    good = encode_packet(1.0, 2.0, 3.0, 0, 0, 0)
    bad = [good[:20], good[:47], good + b"xx", encode_packet(math.nan, 0, 0, 0, 0, 0),
           encode_packet(0, 0, 0, 0, 1e6, 0), encode_packet(0, 0, -80.0, 90, 0, 0)]   # last: eyes behind display
    with OpentrackUDP(port=0) as trk, warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        _send(trk.port, bad + [good])
        assert trk.wait_for(len(bad) + 1, timeout_s=3.0)
        r = trk.poll()
    assert trk.stats.rejected == {"truncated": 2, "oversized": 1, "non-finite": 1, "out-of-range": 1,
                                  "eyes-behind-display": 1}
    assert trk.stats.accepted == 1
    np.testing.assert_allclose(r.pose.position, [0.01, 0.02, 0.75 + 0.03], atol=tol.exact64)


def test_silent_tracker_goes_stale_and_holds_pose():
    with OpentrackUDP(port=0, stale_after_s=0.05) as trk:
        assert trk.poll() is None                         # nothing yet
        _send(trk.port, [encode_packet(2.0, 0, 0, 0, 0, 0)])
        assert trk.wait_for(1)
        r1 = trk.poll()
        assert r1.new and not r1.stale
        time.sleep(0.12)
        with pytest.warns(TrackerWarning, match="holding the last pose"):
            r2 = trk.poll()
    assert r2.stale and not r2.new and r2.seq == r1.seq
    np.testing.assert_array_equal(r2.eyes, r1.eyes)
    assert r2.age_s > 0.05 and trk.stats.stale_episodes == 1


def test_make_tracker_specs(tmp_path):
    with pytest.raises(ValueError, match="udp"):
        make_tracker("kinect")
    with pytest.raises(ValueError, match="port must be an integer"):
        make_tracker("udp:abc")
    trk = make_tracker("udp:127.0.0.1:0")
    assert isinstance(trk, OpentrackUDP) and trk.port > 0
    trk.close()
    HeadPath.sweep(0.02, 1.0, 1.0, samples=11).save(tmp_path / "p.csv")
    sim = make_tracker(f"sim:{tmp_path / 'p.csv'}", latency_s=0.01)
    assert isinstance(sim, SimulatedTracker) and sim.latency_s == 0.01


# ------------------------------------------------------------------ head paths and the simulated tracker
def test_head_path_files(tmp_path):
    p = HeadPath.sweep(0.05, 2.0, 2.0, samples=21)
    p.save(tmp_path / "a.csv")
    q = HeadPath.load(tmp_path / "a.csv")
    np.testing.assert_allclose(q.poses, p.poses)
    (tmp_path / "b.csv").write_text("t_s,x_m,y_m,z_m\n0,0,0,0.7\n1,0.1,0,0.7\n")
    b = HeadPath.load(tmp_path / "b.csv")
    np.testing.assert_allclose(b.at(0.5), [0.05, 0, 0.7, 0, 0, 0])
    (tmp_path / "c.json").write_text('{"samples": [{"t_s": 0, "x_m": 0, "y_m": 0, "z_m": 0.7, "yaw_deg": 5}]}')
    assert HeadPath.load(tmp_path / "c.json").poses[0, 3] == 5
    (tmp_path / "bad.csv").write_text("t_s,x_m,y_m,z_m\n0,0,0,0.7\n0,0.1,0,0.7\n")
    with pytest.raises(ValueError, match="increase strictly"):
        HeadPath.load(tmp_path / "bad.csv")
    (tmp_path / "bad2.csv").write_text("t_s,x_m,z_m\n0,0,0.7\n")
    with pytest.raises(ValueError, match="'y_m'"):
        HeadPath.load(tmp_path / "bad2.csv")
    with pytest.raises(FileNotFoundError):
        HeadPath.load(tmp_path / "none.csv")


def _linear_path(v=0.2):
    return HeadPath(np.array([0.0, 10.0]), np.array([[0, 0, 0.7, 0, 0, 0], [10 * v, 0, 0.7, 0, 0, 0]]))


def test_simulated_latency_and_rate():
    trk = SimulatedTracker(_linear_path(0.2), rate_hz=100.0, latency_s=0.05, start_s=0.0)
    assert trk.poll(0.049) is None                         # first sample (τ = 0) arrives at 0.05
    r = trk.poll(1.0)
    # newest delivered capture: τ = 0.95 (captured at 0.95, delivered at 1.0)
    assert r.capture_time_s == pytest.approx(0.95) and r.arrival_time_s == pytest.approx(1.0)
    np.testing.assert_allclose(r.pose.position, [0.19, 0, 0.7], atol=tol.exact64)
    np.testing.assert_allclose(trk.true_pose(1.0).position, [0.2, 0, 0.7], atol=tol.exact64)
    assert r.seq == 95


def test_simulated_dropout_holds_pose_and_flags_stale():
    trk = SimulatedTracker(_linear_path(), rate_hz=100.0, dropouts=[(0.5, 0.8)], stale_after_s=0.1, start_s=0.0)
    r1 = trk.poll(0.55)
    assert r1.capture_time_s == pytest.approx(0.49) and not r1.stale
    with pytest.warns(TrackerWarning):
        r2 = trk.poll(0.7)
    assert r2.stale and not r2.new and r2.seq == r1.seq and r2.age_s == pytest.approx(0.21)
    r3 = trk.poll(0.9)
    assert r3.new and not r3.stale and r3.capture_time_s == pytest.approx(0.9)
    assert trk.stats.stale_episodes == 1


def test_simulated_noise_statistics_and_motion_estimate():
    sigma = 0.003
    trk = SimulatedTracker(_linear_path(0.2), rate_hz=200.0, noise_m=sigma, start_s=0.0, seed=3)
    est = MotionEstimator(window=60)
    xs = []
    for i in range(1, 1201):
        r = trk.poll(i / 200.0)
        if r.new:
            xs.append(r.pose.position - [0.2 * r.capture_time_s, 0, 0.7])
            est.update(r.capture_time_s, r.pose.position)
    xs = np.array(xs)
    assert abs(xs.std() / sigma - 1) < 0.05                # 3600 normal draws: ±5 % is > 4 σ
    assert abs(xs.mean()) < 4 * sigma / math.sqrt(xs.size)
    assert abs(est.noise_m / sigma - 1) < 0.3
    np.testing.assert_allclose(est.velocity_m_s, [0.2, 0, 0], atol=0.1)
    # random dropouts: some windows exist and are deterministic in the seed
    a = SimulatedTracker(_linear_path(), dropout_rate_hz=2.0, seed=5, start_s=0.0)
    b = SimulatedTracker(_linear_path(), dropout_rate_hz=2.0, seed=5, start_s=0.0)
    assert a.dropouts == b.dropouts and len(a.dropouts) > 5


# ------------------------------------------------------------------ view cones
def test_cone_policy_against_free_cone():
    disp = Display.prototype()
    w = free_cone_width(disp.pitch_m, 0.75, disp.spacing_m)
    assert w == pytest.approx(0.0311e-2 * 0.75 / 3.3e-2)
    pol = ViewConePolicy()
    small = pol.spec(0.4 * w, 0.75, disp)
    assert small.points_per_eye == 1 and small.complete and small.ring_radius_m == 0
    big_r = pol.required_radius(noise_m=0.002, speed_m_s=0.2, latency_s=0.05)
    assert big_r == pytest.approx(2 * 0.002 + 0.5 * 0.2 * 0.05)
    big = pol.spec(big_r, 0.75, disp)
    assert big.ring_radius_m == pytest.approx(big_r - w / 2)
    n_ring = big.points_per_eye - 1
    assert 2 * math.pi * big.ring_radius_m / n_ring <= w * (1 + 1e-9) or not big.complete
    pts = pol.eyes([[0, 0, 0.75], [0.065, 0, 0.75]], big)
    assert pts.shape == (2 * big.points_per_eye, 3)
    np.testing.assert_allclose(np.linalg.norm(pts[1:big.points_per_eye] - [0, 0, 0.75], axis=1), big.ring_radius_m)
    # stale pose widens the cone
    assert pol.required_radius(0.001, 0.0, 0.05, stale_age_s=0.1) > pol.required_radius(0.001, 0.0, 0.05)
    capped = ViewConePolicy(max_points=3).spec(0.03, 0.75, disp)
    assert capped.points_per_eye == 3 and not capped.complete
