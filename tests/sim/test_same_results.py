"""The study's hot paths compute what they computed before they were made cheaper, bit for
bit (issue 14 point 5: the study faster, its results unchanged). Each reference below is
the former implementation, kept here as the specification of the values; the fast path
must give the same bytes on varied inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ergoglove.ergonomics import quat
from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message
from ergoglove.sim.anthropometry import person
from ergoglove.sim.sensors import GloveSim, _quantise, _small_rotation
from ergoglove.sim.worker import MotionConfig, Worker, placement


def _rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.standard_normal((n, 4))
    return quat.to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))


def _encode_reference(g: GloveSim, times: np.ndarray, r_forearm: np.ndarray,
                      r_hand: np.ndarray) -> list[bytes]:
    """GloveSim._encode as it was: each sensor through the quaternion functions on its
    own, then one Sample object per frame through encode_message."""
    n = times.shape[0]
    qf = quat.qmul(quat.qmul(g.q_imu_body, quat.from_matrix(r_forearm)), g.mount_forearm)
    qh = quat.qmul(quat.qmul(g.q_imu_body, quat.from_matrix(r_hand)), g.mount_hand)
    sd = math.radians(g.config.noise_deg)
    if sd > 0:
        nz = g.rng.standard_normal((2, n, 3)) * sd
        qh = quat.qmul(_small_rotation(nz[0]), qh)
        qf = quat.qmul(_small_rotation(nz[1]), qf)
    ih, iff = _quantise(qh).tolist(), _quantise(qf).tolist()
    t_us = g.device_us(times).tolist()
    out = []
    for i in range(n):
        msg = Sample(g.seq & 0xFFFF, t_us[i],
                     (SampleSensor(tuple(ih[i]), g.config.calib_stat, int(Flag.VALID)),
                      SampleSensor(tuple(iff[i]), g.config.calib_stat, int(Flag.VALID))))
        out.append(encode_message(msg))
        g.seq += 1
    return out


@pytest.mark.parametrize("n", [1, 2, 7, 20, 21])
def test_glove_frames_are_the_former_bytes(n: int) -> None:
    rng = np.random.default_rng(n)
    a = GloveSim(person(1.79), np.eye(4), np.random.default_rng(7))
    b = GloveSim(person(1.79), np.eye(4), np.random.default_rng(7))
    t0 = 0.0
    for _ in range(3):  # the rng and the sequence number carry over between blocks
        times = t0 + np.arange(n) / 100.0
        rf, rh = _rotations(rng, n), _rotations(rng, n)
        assert a.frames(times, rf, rh) == _encode_reference(b, times, rf, rh)
        t0 += n / 100.0
    qh, qf = a.orientations(rf, rh)
    assert qh.tobytes() == quat.qmul(quat.qmul(a.q_imu_body, quat.from_matrix(rh)),
                                     a.mount_hand).tobytes()
    assert qf.tobytes() == quat.qmul(quat.qmul(a.q_imu_body, quat.from_matrix(rf)),
                                     a.mount_forearm).tobytes()


def _sway_reference(w: Worker, times: np.ndarray) -> np.ndarray:
    """Worker.sway as it was: the OU recursion on numpy 7-vectors."""
    ts = np.atleast_1d(np.asarray(times, dtype=float))
    out = np.empty((ts.shape[0], 7))
    sd = w._sway_sd * (w.motion.still_sway_scale if w.still else 1.0)
    noise = w.rng.standard_normal((ts.shape[0], 7))
    x, t_prev, tau = w._sway, w._sway_t, w.motion.sway_tau_s
    lo, hi = -3 * sd - 1e-12, 3 * sd + 1e-12
    for i, t in enumerate(ts.tolist()):
        dt = max(t - t_prev, 0.0)
        if dt > 0:
            a = math.exp(-dt / tau)
            x = np.minimum(np.maximum(a * x + sd * math.sqrt(1.0 - a * a) * noise[i], lo), hi)
            t_prev = t
        out[i] = x
    w._sway, w._sway_t = x, t_prev
    return out


def test_sway_is_the_former_recursion() -> None:
    p = person(1.79)
    t = placement(0.3, (1.5, 0.1, 0.5))
    # large sway, so that the 3-sd clip is met too
    cfg = MotionConfig(sway_deg=(9.0, 8.0, 1.5, 0.0, 15.0, 1.0, 30.0), sway_tau_s=0.05)
    a = Worker(p, t, np.random.default_rng(3), cfg)
    b = Worker(p, t, np.random.default_rng(3), cfg)
    rng = np.random.default_rng(0)
    t0 = 0.0
    clipped = 0
    for k in range(40):
        a.still = b.still = k % 5 == 0
        # the study's grid (camera and glove instants), repeated instants included
        ts = np.union1d(np.arange(t0, t0 + 0.2, 1 / 30), np.arange(t0, t0 + 0.2, 1 / 100))
        if k % 7 == 3:
            ts = np.concatenate([ts[:2], ts[1:]])
        ts = ts + rng.uniform(0, 1e-3)
        got, want = a.sway(ts), _sway_reference(b, ts)
        assert got.tobytes() == want.tobytes()
        assert a._sway.tobytes() == b._sway.tobytes() and a._sway_t == b._sway_t
        sd = a._sway_sd * (cfg.still_sway_scale if a.still else 1.0)
        clipped += int(np.sum(np.isclose(np.abs(got), 3 * sd + 1e-12, rtol=0, atol=1e-15)
                              & (sd > 0)))
        t0 += 0.2
    assert clipped > 0
    assert a.sway(np.zeros(0)).shape == (0, 7)


def _publish_reference(cam, times: np.ndarray, elbow_body: np.ndarray,
                       wrist_body: np.ndarray) -> list:
    """Camera.publish as it was: joint by joint, one array per joint."""
    n = times.shape[0]
    c, rng = cam.config, cam.rng
    elbow_c = cam._world_to_cam(cam._body_to_world(elbow_body))
    wrist_c = cam._world_to_cam(cam._body_to_world(wrist_body))
    noise = rng.standard_normal((n, len(cam._names), 3)) * c.noise_m
    drop = rng.random(n) < c.frame_drop_p
    starts = rng.random(n) < c.hand_drop_start_p
    lengths = rng.geometric(1.0 / c.hand_drop_mean_frames, n)
    arm = cam.person.arm
    frames = {}
    for k, name in enumerate(cam._names):
        if name == f"{arm}_elbow":
            base = elbow_c
        elif name == f"{arm}_hand":
            base = wrist_c
            noise[:, k] *= c.hand_noise_m / max(c.noise_m, 1e-12)
        else:
            base = np.broadcast_to(cam._fixed_cam[name], (n, 3))
        frames[name] = base + noise[:, k]
    hand = frames[f"{arm}_hand"]
    for i in range(n):
        if cam._hand_lost == 0 and starts[i]:
            cam._hand_lost = int(lengths[i])
            cam.hand_losses += 1
        if cam._hand_lost > 0:
            hand[i] = np.nan
            cam._hand_lost -= 1
    return [(float(times[i]), {k: v[i] for k, v in frames.items()})
            for i in np.flatnonzero(~drop)]


@pytest.mark.parametrize("arm", ["right", "left"])
def test_camera_frames_are_the_former_frames(arm: str) -> None:
    from ergoglove.ergonomics.sources import from_openni
    from ergoglove.sim.sensors import Camera, CameraConfig

    p = person(1.72, handedness=arm)  # type: ignore[arg-type]
    t = placement(0.4, (1.5, 0.2, 0.5))
    cfg = CameraConfig(frame_drop_p=0.2, hand_drop_start_p=0.3)  # drops and losses seen
    a = Camera(p, t, -0.9, np.random.default_rng(5), cfg)
    b = Camera(p, t, -0.9, np.random.default_rng(5), cfg)
    rng = np.random.default_rng(1)
    lost = 0
    for k in range(12):
        times = k * 0.2 + np.arange(6) / 30.0
        el, wr = rng.normal(0, 0.3, (6, 3)), rng.normal(0, 0.5, (6, 3))
        got, want = a.publish(times, el, wr), _publish_reference(b, times, el, wr)
        assert [t for t, _ in got] == [t for t, _ in want]
        for (_, fa), (_, fb) in zip(got, want, strict=True):
            assert list(fa) == list(fb)
            assert all(fa[j].tobytes() == fb[j].tobytes() for j in fa)
            # the adapter: one frame's fast path gives the rows of the general one
            one = from_openni(fa, handedness="off").positions
            batch = from_openni({j: v[None] for j, v in fa.items()}, handedness="off")
            assert one.tobytes() == batch.positions[0].tobytes()
            lost += int(np.isnan(one).any(axis=-1).sum())
        assert a._hand_lost == b._hand_lost
    assert a.hand_losses == b.hand_losses > 0 and lost > 0


def _forward_reference(geom, q):
    """arm.forward as it was (nested-list rotations, np.stack)."""
    from ergoglove.sim.arm import _R0

    def rx(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])

    def ry(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    def rz(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    f, ab, rot, el, pr, wf, wd = (float(v) for v in np.asarray(q, dtype=np.float64))
    s = geom.s
    r1 = rx(f)
    r2r0 = r1 @ ry(-s * ab) @ _R0
    r_hum = r2r0 @ ry(s * rot)
    r_pre = r_hum @ rz(el)
    r_fa = r_pre @ ry(s * (pr + math.pi / 2.0))
    r_h1 = r_fa @ rz(wf)
    r_hand = r_h1 @ rx(s * wd)
    zero = np.zeros(3)
    elbow = -geom.upper_arm * r_hum[:, 1]
    wrist = elbow - geom.forearm * r_fa[:, 1]
    axis = -r_hand[:, 1]
    tip = wrist + geom.wrist_to_tip * axis
    axes = np.stack([np.array([1.0, 0.0, 0.0]), -s * r1[:, 1], s * r2r0[:, 1], r_hum[:, 2],
                     s * r_pre[:, 1], r_fa[:, 2], s * r_h1[:, 0]])
    centres = np.stack([zero, zero, zero, elbow, elbow, wrist, wrist])
    return elbow, wrist, tip, axis, r_hum, r_fa, r_hand, axes, centres


@pytest.mark.parametrize("arm", ["right", "left"])
def test_forward_kinematics_is_the_former(arm: str) -> None:
    from ergoglove.sim.arm import LOWER_LIMITS, UPPER_LIMITS, ArmGeometry, forward

    geom = ArmGeometry(arm, 0.31, 0.26, 0.21)  # type: ignore[arg-type]
    rng = np.random.default_rng(2)
    for _ in range(300):
        q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS)
        got = forward(geom, q)
        want = _forward_reference(geom, q)
        have = (got.elbow, got.wrist, got.tip, got.tool_axis, got.R_upper, got.R_forearm,
                got.R_hand, got.axes, got.centres)
        assert all(a.tobytes() == b.tobytes() for a, b in zip(have, want, strict=True))
        assert got.q.tobytes() == q.tobytes()


def test_reach_scores_the_posture_it_returns() -> None:
    """The solver evaluates each posture once (stages start where the last ended, the
    result is scored from the last evaluation): its cost is the discomfort computed
    afresh at the returned posture, bit for bit, and every evaluation is a new posture."""
    from ergoglove.sim import reach
    from ergoglove.sim.arm import NEUTRAL, ArmGeometry

    geom = ArmGeometry("right", 0.31, 0.26, 0.21)
    calls: list[bytes] = []
    real = reach.forward

    def counted(g, q):
        calls.append(np.asarray(q, dtype=float).tobytes())
        return real(g, q)

    solver = reach.ReachSolver(geom)
    n = np.array([0.0, -1.0, 0.0])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reach, "forward", counted)
        for target, warm in (((0.05, 0.45, -0.35), False), ((0.06, 0.45, -0.34), True),
                             ((0.3, 0.2, 0.1), False)):
            calls.clear()
            res = solver.solve(np.array(target), n, seeds=(NEUTRAL, NEUTRAL + 0.2), warm=warm)
            assert len(calls) == len(set(calls))  # no posture evaluated twice
            assert res.cost == reach.discomfort(geom, res.q, n)
            assert res.pose.tip.tobytes() == real(geom, res.q).tip.tobytes()
