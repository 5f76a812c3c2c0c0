"""Minimum-jerk motion, the worker's timing, and the simulated sensors' statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ergoglove.ergonomics import quat
from ergoglove.sim.anthropometry import person
from ergoglove.sim.arm import NEUTRAL, segment_frames
from ergoglove.sim.sensors import Camera, CameraConfig, GloveConfig, GloveReceiver, GloveSim
from ergoglove.sim.worker import MotionConfig, Worker, min_jerk, min_jerk_velocity, placement

FLOOR = -0.93


def test_min_jerk_profile() -> None:
    tau = np.linspace(0, 1, 1001)
    s = min_jerk(tau)
    assert s[0] == 0 and s[-1] == 1 and s[500] == pytest.approx(0.5)
    assert np.all(np.diff(s) >= 0)  # monotone
    assert np.allclose(s + s[::-1], 1.0)  # point-symmetric about the middle
    v = min_jerk_velocity(tau)
    assert v[0] == 0 and v[-1] == 0
    assert v.max() == pytest.approx(1.875)  # peak velocity 15/8 of the mean, at tau = 0.5
    assert np.trapezoid(v, tau) == pytest.approx(1.0, abs=1e-6)
    acc = np.gradient(v, tau)
    assert abs(acc[0]) < 0.05 and abs(acc[-1]) < 0.05  # zero acceleration at both ends
    assert min_jerk(-0.5) == 0 and min_jerk(1.5) == 1


def make_worker(seed: int = 0, **motion: float) -> Worker:
    p = person(1.79)
    t = placement(math.pi / 2, (1.54, 0.15, FLOOR + p.shoulder_height_m))
    return Worker(p, t, np.random.default_rng(seed), MotionConfig(sway_deg=(0.0,) * 7, **motion))


def test_reaction_delay_then_min_jerk_to_the_goal() -> None:
    w = make_worker()
    target = w.to_world([0.05, 0.50, -0.45])
    normal = w.T_world_body[:3, :3] @ np.array([0.0, -1.0, 0.0])
    res = w.reach(10.0, "x", target, normal)
    assert res.reached
    end = w.moving_until()
    q = w.intended(np.array([10.0, 10.24, 10.26, end, end + 1]))
    assert np.allclose(q[0], NEUTRAL) and np.allclose(q[1], NEUTRAL)  # not before 0.25 s
    assert not np.allclose(q[2], NEUTRAL)
    assert np.allclose(q[3], res.q) and np.allclose(q[4], res.q)
    assert w.settled(end) and not w.settled(end - 0.01)
    assert np.linalg.norm(w.tip_world(q[3]) - target) < 1e-4


def test_following_superposes_and_ends_on_the_latest_goal() -> None:
    w = make_worker()
    normal = w.T_world_body[:3, :3] @ np.array([0.0, -1.0, 0.0])
    p0 = w.to_world([0.0, 0.54, -0.40])
    w.reach(0.0, "x", p0, normal)
    plans = w.plans
    for k in range(1, 11):  # the workpiece rises 1 cm every 0.1 s
        w.observe(0.1 * k, p0 + [0, 0, 0.01 * k], normal)
    assert w.plans == plans + 10
    q = w.intended(np.linspace(0, w.moving_until(), 400))
    assert np.max(np.abs(np.diff(q, 2, axis=0))) < 1e-3  # smooth, no jumps
    assert np.linalg.norm(w.tip_world(q[-1]) - (p0 + [0, 0, 0.10])) < 1e-4
    w.observe(5.0, p0 + [0, 0, 0.10], normal)  # not moved: no new plan
    assert w.plans == plans + 10


def test_camera_rate_noise_and_dropouts() -> None:
    w = make_worker()
    cfg = CameraConfig(frame_drop_p=0.05, hand_drop_start_p=0.02)
    cam = Camera(w.person, w.T_world_body, FLOOR, np.random.default_rng(1), cfg)
    times = cam.frame_times(0.0, 100.0)
    assert times.shape == (3000,) and np.allclose(np.diff(times), 1 / 30)
    e, wr, *_ = segment_frames(w.geometry, np.broadcast_to(NEUTRAL, (3000, 7)))
    sks = cam.capture(times, e, wr)
    dropped = 1 - len(sks) / 3000
    assert 0.035 < dropped < 0.065
    pos = np.stack([s.positions for s in sks])
    assert all(s.mirrored is False for s in sks[:5])  # the handedness check passes
    from ergoglove.ergonomics.skeleton import JOINT_INDEX

    neck = pos[:, JOINT_INDEX["neck"]]
    assert np.std(neck, axis=0) == pytest.approx([cfg.noise_m] * 3, rel=0.1)
    hand = pos[:, JOINT_INDEX["right_wrist"]]
    lost = np.mean(np.isnan(hand[:, 0]))
    # start prob 2 % per frame, mean loss 3 frames -> about 5-6 % of frames
    assert 0.03 < lost < 0.09
    assert np.nanstd(hand, axis=0) == pytest.approx([cfg.hand_noise_m] * 3, rel=0.15)
    # skeleton geometry: upper arm length survives the camera transform
    upper = np.linalg.norm(
        pos[:, JOINT_INDEX["right_elbow"]] - pos[:, JOINT_INDEX["right_shoulder"]], axis=1)
    assert np.median(upper) == pytest.approx(w.person.upper_arm_m, abs=0.01)


def test_glove_frames_decode_back_within_quantisation() -> None:
    w = make_worker()
    g = GloveSim(w.person, w.T_world_body, np.random.default_rng(2), GloveConfig(noise_deg=0.0))
    rx = GloveReceiver(g.boot_offset_s, g.drift)
    times = g.sample_times(0.0, 3.0)
    assert times.shape == (300,)
    q = w.postures(times) + np.random.default_rng(3).normal(0, 0.3, (300, 7))
    _, _, _, _, rf, rh = segment_frames(w.geometry, q)
    data = g.encode(times, rf, rh)
    got = rx.feed(data)
    # A host joining a stream is unsynchronised: the first frame goes to finding a
    # delimiter (SPEC 1.3), exactly as on the wire.
    assert len(got) == 299 and rx.receiver.counters.frames == 299
    qh, qf = g.orientations(rf, rh)
    qh, qf, times = qh[1:], qf[1:], times[1:]
    ang_h = np.degrees(quat.angle_between(np.stack([r.q_hand for r in got]), qh))
    ang_f = np.degrees(quat.angle_between(np.stack([r.q_forearm for r in got]), qf))
    # 1/16384 per component: well under 0.02 deg
    assert ang_h.max() < 0.02 and ang_f.max() < 0.02
    assert np.allclose([r.t for r in got], times, atol=1e-6)
    assert [r.seq for r in got] == list(range(1, 300))


def test_glove_stall_and_noise() -> None:
    w = make_worker()
    g = GloveSim(w.person, w.T_world_body, np.random.default_rng(2), GloveConfig(noise_deg=0.5))
    g.stall(1.0, 2.0)
    times = g.sample_times(0.0, 3.0)
    assert times.shape == (200,) and not np.any((times >= 1.0) & (times < 2.0))
    rx = GloveReceiver(g.boot_offset_s, g.drift)
    _, _, _, _, rf, rh = segment_frames(w.geometry, np.broadcast_to(NEUTRAL, (200, 7)))
    got = rx.feed(g.encode(times, rf, rh))
    qh, _ = g.orientations(rf, rh)
    ang = np.degrees(quat.angle_between(np.stack([r.q_hand for r in got]), qh[1:]))
    # 3-D Gaussian of 0.5 deg per axis: mean angle 0.5 * sqrt(8/pi) ~ 0.8 deg
    assert 0.6 < ang.mean() < 1.0
