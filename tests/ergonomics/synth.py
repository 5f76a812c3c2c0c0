"""Synthetic worker for the tests: skeletons from chosen angles, glove quaternions from
chosen wrist angles, with arbitrary camera placement and IMU mountings."""

from __future__ import annotations

import numpy as np

from ergoglove.ergonomics import quat
from ergoglove.ergonomics.skeleton import JOINTS, Skeleton
from ergoglove.ergonomics.wrist import jcs_rotation

A_LEN = 0.30
B_LEN = 0.26


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def rot_z(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_x(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def upper_arm_dir(flexion: float, abduction: float, s: int) -> np.ndarray:
    """Body-frame unit vector with the given sagittal projection and out-of-plane angle."""
    f, a = np.radians(flexion), np.radians(abduction)
    return np.array([s * np.sin(a), np.cos(a) * np.sin(f), -np.cos(a) * np.cos(f)])


def forearm_dir(u: np.ndarray, elbow: float, yaw: float, s: int) -> np.ndarray:
    """Rotate u by `elbow` towards the anterior direction turned by `yaw` (out to the side
    for yaw > 0)."""
    fwd = np.array([s * np.sin(np.radians(yaw)), np.cos(np.radians(yaw)), 0.0])
    p = fwd - np.dot(fwd, u) * u
    if np.linalg.norm(p) < 1e-9:
        p = np.array([0.0, 0.0, 1.0]) - u[2] * u
    p = unit(p)
    e = np.radians(elbow)
    return np.cos(e) * u + np.sin(e) * p


def body_points(
    arm: str = "right",
    flexion: float = 0.0,
    abduction: float = 0.0,
    elbow: float = 90.0,
    yaw: float = 0.0,
    other_elbow: float = 10.0,
    other_abduction: float = 0.0,
    neck_flexion: float = 0.0,
    trunk_flexion: float = 0.0,
    head_turn: float = 0.0,
    shoulder_raise: float = 0.0,
    a: float = A_LEN,
    b: float = B_LEN,
) -> dict[str, np.ndarray]:
    """Joints in a world frame aligned with the body (x right, y anterior, z up).

    The trunk leans forward by `trunk_flexion` about the hips; everything above them is
    built in the trunk frame and then tilted.
    """
    pts: dict[str, np.ndarray] = {}
    hip_c = np.array([0.0, 0.0, 1.0])
    pts["pelvis"] = hip_c
    for side, sx in (("left", -1), ("right", 1)):
        pts[f"{side}_hip"] = hip_c + [0.1 * sx, 0, 0]
        pts[f"{side}_knee"] = hip_c + [0.1 * sx, 0, -0.45]
        pts[f"{side}_ankle"] = hip_c + [0.1 * sx, 0, -0.9]
        pts[f"{side}_toe"] = hip_c + [0.1 * sx, 0.15, -0.95]
    trunk: dict[str, np.ndarray] = {}
    trunk["torso"] = np.array([0.0, 0.0, 0.25])
    trunk["neck"] = np.array([0.0, 0.0, 0.5])
    h = rot_z(head_turn) @ rot_x(-neck_flexion) @ np.array([0.0, 0.0, 0.2])
    trunk["head"] = trunk["neck"] + h
    hr = rot_z(head_turn) @ rot_x(-neck_flexion)
    trunk["nose"] = trunk["neck"] + hr @ np.array([0.0, 0.1, 0.2])
    trunk["left_ear"] = trunk["neck"] + hr @ np.array([-0.08, 0.0, 0.2])
    trunk["right_ear"] = trunk["neck"] + hr @ np.array([0.08, 0.0, 0.2])
    for side, sx in (("left", -1), ("right", 1)):
        raise_ = shoulder_raise if side == arm else 0.0
        r = np.radians(raise_)
        sh = trunk["neck"] + 0.19 * np.array([sx * np.cos(r), 0.0, np.sin(r)])
        trunk[f"{side}_shoulder"] = sh
        # Azure Kinect's CLAVICLE joint: on the girdle line, 4 cm out from the neck
        trunk[f"{side}_clavicle"] = trunk["neck"] + 0.04 * np.array([sx * np.cos(r), 0.0,
                                                                     np.sin(r)])
        if side == arm:
            u = upper_arm_dir(flexion, abduction, sx)
            f = forearm_dir(u, elbow, yaw, sx)
        else:
            u = upper_arm_dir(0.0, other_abduction, sx)
            f = forearm_dir(u, other_elbow, 0.0, sx)
        trunk[f"{side}_elbow"] = sh + a * u
        trunk[f"{side}_wrist"] = trunk[f"{side}_elbow"] + b * f
    tilt = rot_x(-trunk_flexion)  # leaning forward turns +z towards +y
    for k, v in trunk.items():
        pts[k] = hip_c + tilt @ v
    return pts


def skeleton(
    rotation: np.ndarray | None = None,
    translation: np.ndarray | None = None,
    timestamp: float = 0.0,
    drop: tuple[str, ...] = (),
    **pose: float | str,
) -> Skeleton:
    """A Skeleton in a camera frame: world point p -> rotation @ p + translation.

    The camera stands 2.5 m in front of the person, looking at them.
    """
    r = np.eye(3) if rotation is None else rotation
    tr = np.zeros(3) if translation is None else translation
    pts = body_points(**pose)  # type: ignore[arg-type]
    pos = np.full((len(JOINTS), 3), np.nan)
    for k, v in pts.items():
        if k not in drop:
            pos[JOINTS.index(k)] = r @ v + tr
    cam_world = np.array([0.0, 2.5, 1.4])
    return Skeleton(pos, timestamp=timestamp, up=r @ np.array([0.0, 0.0, 1.0]),
                    camera=r @ cam_world + tr, source="synthetic")


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return quat.to_matrix(q / np.linalg.norm(q))


def random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def forearm_segment(f_dir: np.ndarray, s: int, thumb_hint: np.ndarray | None = None) -> np.ndarray:
    """Forearm segment frame (world) as a quaternion: Y proximal (-f), Z = s * thumb side
    made perpendicular, X = Y x Z (palmar)."""
    y = -unit(f_dir)
    t = np.array([0.0, 0.0, 1.0]) if thumb_hint is None else thumb_hint
    if abs(np.dot(unit(t), y)) > 0.95:
        t = np.array([0.0, 1.0, 0.0])
    z = s * unit(t - np.dot(t, y) * y)
    x = np.cross(y, z)
    return quat.from_matrix(np.stack([x, y, z], axis=1))


class Glove:
    """Two IMUs with fixed random mountings; world frame = body frame turned by `heading`."""

    def __init__(self, rng: np.random.Generator, arm: str = "right", heading: float = 37.0,
                 mount_f: np.ndarray | None = None, mount_h: np.ndarray | None = None) -> None:
        self.s = 1 if arm == "right" else -1
        self.m_f = random_quat(rng) if mount_f is None else mount_f
        self.m_h = random_quat(rng) if mount_h is None else mount_h
        self.world = quat.from_matrix(rot_z(heading))

    def sample(self, q_forearm_segment: np.ndarray, flexion: float = 0.0,
               deviation: float = 0.0, twist: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(q_hand, q_forearm) for a forearm segment orientation (body frame) and ISB wrist
        angles (flexion +, ulnar +, pronation +)."""
        s = self.s
        a_q = quat.from_matrix(jcs_rotation(flexion, s * deviation, s * twist))
        q_f_seg = quat.qmul(self.world, q_forearm_segment)
        q_f = quat.qmul(q_f_seg, self.m_f)
        q_h = quat.qmul(quat.qmul(q_f_seg, a_q), self.m_h)
        return q_h, q_f

    def reference_sample(self, **wrist: float) -> tuple[np.ndarray, np.ndarray]:
        """Calibration posture: forearm forward, thumb up."""
        return self.sample(forearm_segment(np.array([0.0, 1.0, 0.0]), self.s), **wrist)

    def hanging_sample(self) -> tuple[np.ndarray, np.ndarray]:
        return self.sample(forearm_segment(np.array([0.0, 0.0, -1.0]), self.s,
                                           thumb_hint=np.array([0.0, 1.0, 0.0])))

    def for_pose(self, pts: dict[str, np.ndarray], arm: str, **wrist: float
                 ) -> tuple[np.ndarray, np.ndarray]:
        f = pts[f"{arm}_wrist"] - pts[f"{arm}_elbow"]
        return self.sample(forearm_segment(f, self.s), **wrist)


def feed_stage(proc: object, glove: Glove, stage: str, arm: str, rng: np.random.Generator,
               *, t0: float = 0.0, duration: float = 2.5, noise_m: float = 0.003,
               rotation: np.ndarray | None = None, pose: dict | None = None,
               drift_m_per_s: float = 0.0) -> float:
    """Feed one calibration stage: skeleton at 30 Hz, glove at 100 Hz. Returns end time."""
    if pose is None:
        pose = ({"elbow": 90.0} if stage == "reference" else {"elbow": 5.0})
    if stage == "reference":
        qh, qf = glove.reference_sample()
    else:
        qh, qf = glove.hanging_sample()
    for i in range(int(duration * 30)):
        t = t0 + i / 30.0
        sk = skeleton(rotation=rotation, timestamp=t, arm=arm, **pose)
        jitter = rng.normal(scale=noise_m, size=sk.positions.shape)
        drift = np.zeros(3)
        drift[1] = drift_m_per_s * (t - t0)
        p = sk.positions + jitter
        p[JOINTS.index(f"{arm}_wrist")] += drift
        proc.add_skeleton(Skeleton(p, timestamp=t, up=sk.up, camera=sk.camera))  # type: ignore[attr-defined]
    for i in range(int(duration * 100)):
        proc.add_glove(t0 + i / 100.0, qh, qf)  # type: ignore[attr-defined]
    return t0 + duration


def calibrate(arm: str = "right", seed: int = 0, person: str = "p01",
              rotation: np.ndarray | None = None) -> tuple[object, Glove]:
    """A calibration from synthetic data, and the glove it was made with."""
    from ergoglove.ergonomics.calibration import CalibrationProcedure

    rng = np.random.default_rng(seed)
    glove = Glove(rng, arm)
    proc = CalibrationProcedure(person, arm)  # type: ignore[arg-type]
    t = feed_stage(proc, glove, "reference", arm, rng, rotation=rotation)
    r1 = proc.finish_stage()
    assert r1.accepted, r1.reason
    feed_stage(proc, glove, "hanging", arm, rng, t0=t + 1.0, rotation=rotation)
    r2 = proc.finish_stage()
    assert r2.accepted, r2.reason
    return proc.result(), glove


def worker_events(glove: Glove, arm: str, pose_at, duration: float, *,  # type: ignore[no-untyped-def]
                  t0: float = 0.0, skel_hz: float = 30.0, glove_hz: float = 100.0,
                  noise_m: float = 0.0, rng: np.random.Generator | None = None,
                  drop_at=None):  # type: ignore[no-untyped-def]
    """Time-ordered events of a synthetic worker.

    pose_at(t) -> (body pose kwargs, wrist kwargs).  drop_at(t) -> tuple of joints the
    camera does not see at t.  Yields ("skeleton", t, Skeleton) and
    ("glove", t, q_hand, q_forearm); the glove's forearm matches the skeleton's.
    """
    rng = rng or np.random.default_rng(0)
    events = []
    for i in range(int(duration * skel_hz)):
        t = t0 + i / skel_hz
        pose, _ = pose_at(t)
        drop = drop_at(t) if drop_at else ()
        sk = skeleton(timestamp=t, arm=arm, drop=drop, **pose)
        if noise_m:
            sk = Skeleton(sk.positions + rng.normal(scale=noise_m, size=sk.positions.shape),
                          timestamp=t, up=sk.up, camera=sk.camera)
        events.append((t, 0, ("skeleton", t, sk)))
    for i in range(int(duration * glove_hz)):
        t = t0 + i / glove_hz + 0.001  # the glove clock is offset from the camera's
        pose, wrist = pose_at(t)
        pts = body_points(arm=arm, **pose)
        qh, qf = glove.for_pose(pts, arm, **wrist)
        events.append((t, 1, ("glove", t, qh, qf)))
    events.sort(key=lambda e: (e[0], e[1]))
    return [e[2] for e in events]


def run_stream(scorer, events):  # type: ignore[no-untyped-def]
    frames = []
    for ev in events:
        if ev[0] == "skeleton":
            frames.append(scorer.push_skeleton(ev[2]))
        else:
            frames.append(scorer.push_glove(ev[1], ev[2], ev[3]))
    return frames


def recording_arrays(events):  # type: ignore[no-untyped-def]
    sk = [e[2] for e in events if e[0] == "skeleton"]
    gl = [e for e in events if e[0] == "glove"]
    batch = Skeleton(np.stack([s.positions for s in sk]),
                     timestamp=np.array([float(s.timestamp) for s in sk]),
                     up=sk[0].up, camera=sk[0].camera)
    return (batch, np.array([g[1] for g in gl]), np.stack([g[2] for g in gl]),
            np.stack([g[3] for g in gl]))
