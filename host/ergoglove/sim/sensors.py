"""The simulated sensors: the skeleton camera and the glove, seen through the real code.

Camera: the 15 OpenNI joints of the worker as an RGB-D tracker publishes them (ROS
openni_tracker's frame names and axes: x away from the camera, y to its left, z up,
camera at the origin), at 30 Hz, with per-coordinate Gaussian noise of about a centimetre
(larger at the hand), whole frames occasionally lost (tracker hiccups) and the hand joint
lost in short bursts (occlusion). Every frame goes through ``ergonomics.sources.from_openni``
- the adapter a real tracker's data would go through - including its handedness check.

Glove: the two IMU orientations at 100 Hz as BNO055 fusion outputs them: sensor -> IMU
world, z up, an arbitrary heading (magnetic north), each IMU mounted on its segment with a
random rotation (the wrist calibration must not care), Gaussian orientation noise,
quantised to the 1/16384 fixed point of the quaternion registers. Each sample is encoded
as a real SAMPLE frame (``protocol.encode_message``) and decoded by the host's
``protocol.Receiver``, so the loop consumes exactly what the wire would deliver.

``UdpGloveLink`` is the live alternative: it sends the same orientations to the
``glove-sim`` firmware build (``--motion-udp``) and reads the glove's serial stream from its
pty through ``transport.SerialTransport`` and ``stream.GloveStream``.
"""

from __future__ import annotations

import collections
import math
import select
import socket
import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..ergonomics import quat
from ..ergonomics.skeleton import Skeleton
from ..ergonomics.sources import OPENNI_FRAMES, from_openni
from ..protocol import QUAT_ONE, Flag, MsgType, Receiver, Sample, encode_wire
from ..protocol.messages import SAMPLE_LAYOUT
from ..skeleton_sources.base import HandednessPolicy, SkeletonSource
from .anthropometry import Person
from .arm import segment_frames
from .worker import Worker

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "SENSOR_NAMES",
    "BodyModel",
    "Camera",
    "CameraConfig",
    "GloveConfig",
    "GloveReading",
    "GloveReceiver",
    "GloveSim",
    "SensorSuite",
    "TrackerSource",
    "UdpGloveLink",
    "random_rotation",
]


def random_rotation(rng: np.random.Generator, max_deg: float = 180.0) -> FloatArray:
    """A rotation quaternion about a uniformly random axis by an angle drawn uniformly
    from [0, max_deg] (180: any mounting at all)."""
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    ang = math.radians(float(rng.uniform(0.0, max_deg)))
    return quat.from_axis_angle(axis, ang)


# --------------------------------------------------------------------------- body


@dataclass(frozen=True)
class BodyModel:
    """Fixed joints of the standing worker (body frame) plus the moving working arm.

    The trunk is upright and still (the study's instruction); the other arm hangs
    relaxed with the elbow slightly bent."""

    person: Person

    def fixed_joints(self) -> dict[str, FloatArray]:
        p = self.person
        s = 1 if p.arm == "right" else -1
        other = "left" if p.arm == "right" else "right"
        w = p.biacromial_m - 0.04  # acromion breadth -> shoulder joint centres
        mid = -s * w / 2.0
        sh = p.shoulder_height_m

        def at(x: float, y: float, height: float) -> FloatArray:
            return np.array([x, y, height - sh])

        j = {
            "head": at(mid, 0.02, p.head_height_m),
            "neck": at(mid, 0.0, p.neck_height_m),
            "torso": at(mid, 0.0, p.torso_height_m),
            f"{p.arm}_shoulder": np.zeros(3),
            f"{other}_shoulder": at(-s * w, 0.0, sh),
            f"{other}_elbow": at(-s * w, 0.01, sh - p.upper_arm_m),
            f"{other}_hand": at(-s * w * 1.0, 0.05, sh - p.upper_arm_m - p.forearm_m),
        }
        for side, sx in (("left", -1.0), ("right", 1.0)):
            hx = mid + sx * p.hip_width_m / 2.0
            j[f"{side}_hip"] = at(hx, 0.0, p.hip_height_m)
            j[f"{side}_knee"] = at(hx, 0.01, p.knee_height_m)
            j[f"{side}_foot"] = at(hx, 0.0, p.ankle_height_m)
        return j


# --------------------------------------------------------------------------- camera


@dataclass(frozen=True)
class CameraConfig:
    rate_hz: float = 30.0
    noise_m: float = 0.008  # per coordinate, trunk and arm joints
    hand_noise_m: float = 0.012  # the hand joint is the noisiest
    frame_drop_p: float = 0.005  # a whole frame not published
    hand_drop_start_p: float = 0.003  # per frame: the hand joint starts being lost
    hand_drop_mean_frames: float = 3.0  # mean length of a loss
    distance_m: float = 2.6  # from the worker's shoulder, horizontally
    azimuth_deg: float = 25.0  # off the worker's anterior axis, towards the working side
    height_m: float = 1.2  # above the floor

    def __post_init__(self) -> None:
        if not (1.0 <= self.rate_hz <= 120.0):
            raise ValueError("camera rate must be 1..120 Hz")
        for name in ("noise_m", "hand_noise_m", "frame_drop_p", "hand_drop_start_p"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")
        if self.frame_drop_p >= 1 or self.hand_drop_start_p >= 1 or self.hand_drop_mean_frames < 1:
            raise ValueError("drop probabilities must be < 1 and mean loss >= 1 frame")


class Camera:
    """The skeleton tracker looking at one worker."""

    def __init__(self, person: Person, T_world_body: FloatArray, floor_z: float,
                 rng: np.random.Generator, config: CameraConfig | None = None) -> None:
        self.config = c = config or CameraConfig()
        self.person = person
        self.rng = rng
        s = 1.0 if person.arm == "right" else -1.0
        rb = np.asarray(T_world_body, float)[:3, :3]
        o = np.asarray(T_world_body, float)[:3, 3]
        az = math.radians(c.azimuth_deg)
        offset_body = np.array([s * c.distance_m * math.sin(az), c.distance_m * math.cos(az), 0.0])
        cam = o + rb @ offset_body
        cam[2] = floor_z + c.height_m
        self.position_world = cam
        look = o - cam
        look[2] = 0.0
        fx = look / np.linalg.norm(look)
        fz = np.array([0.0, 0.0, 1.0])
        fy = np.cross(fz, fx)
        self.R_cam_world = np.stack([fx, fy, fz])  # rows: camera axes in world
        fixed = BodyModel(person).fixed_joints()
        self._T_world_body = np.asarray(T_world_body, float).copy()
        self._names = OPENNI_FRAMES
        self._fixed_cam = {k: self._world_to_cam(self._body_to_world(v)) for k, v in fixed.items()}
        # publish's rows: the fixed joints where they are (the arm's two rows are set
        # per frame), and where the arm's elbow and hand go
        arm = person.arm
        self._i_elbow = self._names.index(f"{arm}_elbow")
        self._i_hand = self._names.index(f"{arm}_hand")
        self._fixed_rows = np.array([np.zeros(3) if i in (self._i_elbow, self._i_hand)
                                     else self._fixed_cam[k]
                                     for i, k in enumerate(self._names)])
        self._hand_lost = 0
        self.period_s = 1.0 / c.rate_hz
        self.frames_made = 0
        self.frames_dropped = 0
        self.hand_losses = 0
        self._source: TrackerSource | None = None

    def _body_to_world(self, p: FloatArray) -> FloatArray:
        t = self._T_world_body
        return p @ t[:3, :3].T + t[:3, 3]

    def _world_to_cam(self, p: FloatArray) -> FloatArray:
        return (p - self.position_world) @ self.R_cam_world.T

    def frame_times(self, t0: float, t1: float) -> FloatArray:
        """Frame instants in [t0, t1): multiples of the period."""
        k0 = math.ceil(t0 * self.config.rate_hz - 1e-9)
        k1 = math.ceil(t1 * self.config.rate_hz - 1e-9)
        return np.arange(k0, k1, dtype=float) / self.config.rate_hz

    def publish(self, times: FloatArray, elbow_body: FloatArray, wrist_body: FloatArray
                ) -> list[tuple[float, dict[str, FloatArray]]]:
        """What the tracker publishes at ``times`` for the arm's elbow/wrist (body frame,
        (N, 3)): per frame its time and openni_tracker's TF translations {frame name:
        (x, y, z) m, camera frame}; dropped frames are left out, a lost hand joint is
        NaN. The messages a live tracker sends; :class:`TrackerSource` reads them."""
        n = times.shape[0]
        if n == 0:
            return []
        c, rng = self.config, self.rng
        elbow_c = self._world_to_cam(self._body_to_world(elbow_body))
        wrist_c = self._world_to_cam(self._body_to_world(wrist_body))
        noise = rng.standard_normal((n, len(self._names), 3)) * c.noise_m
        drop = rng.random(n) < c.frame_drop_p
        starts = rng.random(n) < c.hand_drop_start_p
        lengths = rng.geometric(1.0 / c.hand_drop_mean_frames, n)
        # Every joint of every frame in one (n, joints, 3) array: the fixed joints'
        # positions, the arm's, plus the noise (the same sums as joint by joint).
        noise[:, self._i_hand] *= c.hand_noise_m / max(c.noise_m, 1e-12)
        pos = np.empty_like(noise)
        pos[:] = self._fixed_rows
        pos[:, self._i_elbow] = elbow_c
        pos[:, self._i_hand] = wrist_c
        pos += noise
        hand = pos[:, self._i_hand]
        for i in range(n):
            if self._hand_lost == 0 and starts[i]:
                self._hand_lost = int(lengths[i])
                self.hand_losses += 1
            if self._hand_lost > 0:
                hand[i] = np.nan
                self._hand_lost -= 1
        self.frames_made += n
        self.frames_dropped += int(drop.sum())
        names = self._names
        return [(t, dict(zip(names, pos[i], strict=True)))
                for i, t in zip(np.flatnonzero(~drop).tolist(), times[~drop].tolist(),
                                strict=True)]

    def capture(self, times: FloatArray, elbow_body: FloatArray, wrist_body: FloatArray
                ) -> list[Skeleton]:
        """Skeleton frames at ``times`` (see :meth:`publish`), read through a
        :class:`TrackerSource` as from a live tracker."""
        src = self.source()
        src.publish(self.publish(times, elbow_body, wrist_body))
        return src.drain()

    def source(self) -> TrackerSource:
        """This camera's skeleton source (one per camera, opened on first use)."""
        if self._source is None:
            self._source = TrackerSource()
            self._source.open()
        return self._source


class TrackerSource(SkeletonSource):
    """The simulated tracker's frames as a live skeleton source: each published frame
    (openni_tracker's TF translations) goes through ``from_openni`` - the adapter of a
    real openni_tracker - and the source interface every live camera goes through
    (handedness policy, world up, counters: ``SkeletonSource``). Not paced: the
    simulation publishes a block's frames and reads them back at once (:meth:`drain`)."""

    live = True

    def __init__(self, *, handedness: HandednessPolicy = "raise") -> None:
        super().__init__("sim-camera", handedness=handedness)
        self._q: collections.deque[tuple[float, dict[str, FloatArray]]] = collections.deque()

    def publish(self, frames: Sequence[tuple[float, dict[str, FloatArray]]]) -> None:
        self._q.extend(frames)

    def drain(self) -> list[Skeleton]:
        """Every frame published so far, in order."""
        out: list[Skeleton] = []
        while self._q:
            sk = self.recv(timeout=0.0)
            if sk is not None:
                out.append(sk)
        return out

    def _open(self) -> None:
        pass

    def _close(self) -> None:
        self._q.clear()

    def _recv(self, timeout: float | None) -> tuple[Skeleton, str] | None:
        if not self._q:
            return None
        t, tf = self._q.popleft()
        # The source's policy applies the handedness check, as for every live source.
        return from_openni(tf, timestamp=t, handedness="off"), "openni_tracker"


# --------------------------------------------------------------------------- glove


@dataclass(frozen=True)
class GloveConfig:
    rate_hz: float = 100.0
    noise_deg: float = 0.3  # per axis, white
    mounting_max_deg: float = 180.0  # how the IMUs sit on hand and forearm: anything
    calib_stat: int = 0xFF  # fully calibrated (sys, gyr, acc, mag all 3)
    # The glove's microsecond clock runs off its MCU's crystal: a tolerance of a few tens
    # of ppm (STM32F405's HSE crystal, ESP32's 40 MHz crystal: +-10..+-50 ppm), drawn
    # per glove within +-drift_ppm, so the host must fit offset *and* rate.
    drift_ppm: float = 40.0
    # Sample -> host arrival: USB full-speed CDC polls every 1 ms and the host's serial
    # stack adds a little (measured by bench_latency: about 1-3 ms), uniform in
    # [link_min_s, link_max_s].
    link_min_s: float = 0.001
    link_max_s: float = 0.004

    def __post_init__(self) -> None:
        if not (1.0 <= self.rate_hz <= 1000.0):
            raise ValueError("glove rate must be 1..1000 Hz")
        if self.noise_deg < 0 or not (0 <= self.mounting_max_deg <= 180):
            raise ValueError("noise must be >= 0 and mounting 0..180 deg")
        if not (0.0 <= self.drift_ppm <= 500.0):
            raise ValueError("drift_ppm must be 0..500")
        if not (0.0 <= self.link_min_s <= self.link_max_s <= 0.1):
            raise ValueError("need 0 <= link_min_s <= link_max_s <= 0.1 s")


@dataclass(frozen=True, slots=True)
class GloveReading:
    """One decoded glove sample: host time (s, loop clock) and both orientations."""

    t: float
    q_hand: FloatArray
    q_forearm: FloatArray
    seq: int


class GloveSim:
    """The glove on one worker's arm: segment orientations -> encoded SAMPLE frames."""

    def __init__(self, person: Person, T_world_body: FloatArray, rng: np.random.Generator,
                 config: GloveConfig | None = None, *, boot_offset_s: float | None = None
                 ) -> None:
        self.config = c = config or GloveConfig()
        self.rng = rng
        self.mount_forearm = random_rotation(rng, c.mounting_max_deg)
        self.mount_hand = random_rotation(rng, c.mounting_max_deg)
        heading = float(rng.uniform(-math.pi, math.pi))
        q_heading = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), heading)
        q_wb = quat.from_matrix(np.asarray(T_world_body, float)[:3, :3])
        self.q_imu_body = quat.qmul(q_heading, q_wb)  # body frame -> IMU world
        # The glove's own clock started some time before the loop's (it was plugged in).
        self.boot_offset_s = (float(rng.uniform(1.0, 60.0)) if boot_offset_s is None
                              else float(boot_offset_s))
        # The device clock's rate error (its crystal), drawn after the mounting so a
        # seed's mounting stays what it was.
        self.drift = float(rng.uniform(-c.drift_ppm, c.drift_ppm)) * 1e-6
        self.period_s = 1.0 / c.rate_hz
        self.seq = 0
        self.corrupt_every = 0  # >0: flip a byte in every n-th frame (tests)
        self._stalls: list[tuple[float, float]] = []
        self.samples_made = 0
        _ = person  # the glove fits anyone; kept for symmetry with Camera

    def stall(self, t_from: float, t_to: float = math.inf) -> None:
        """No samples in [t_from, t_to) (the link or the firmware stops)."""
        self._stalls.append((float(t_from), float(t_to)))

    def sample_times(self, t0: float, t1: float) -> FloatArray:
        k0 = math.ceil(t0 * self.config.rate_hz - 1e-9)
        k1 = math.ceil(t1 * self.config.rate_hz - 1e-9)
        ts = np.arange(k0, k1, dtype=float) / self.config.rate_hz
        for a, b in self._stalls:
            ts = ts[(ts < a) | (ts >= b)]
        return ts

    def orientations(self, r_forearm: FloatArray, r_hand: FloatArray
                     ) -> tuple[FloatArray, FloatArray]:
        """Exact sensor -> IMU-world quaternions (N, 4) for segment frames (N, 3, 3)."""
        q = self._orientations(r_forearm, r_hand)
        n = r_hand.shape[0]
        return q[:n], q[n:]

    def _orientations(self, r_forearm: FloatArray, r_hand: FloatArray) -> FloatArray:
        """:meth:`orientations` as one (2N, 4) array, hand rows then forearm rows: both
        sensors in one pass of each (row-wise) quaternion function - the same values as
        two passes at half the numpy calls."""
        n = r_hand.shape[0]
        mounts = np.empty((2 * n, 4))
        mounts[:n] = self.mount_hand
        mounts[n:] = self.mount_forearm
        q = quat.from_matrix(np.concatenate([r_hand, r_forearm]))
        return quat.qmul(quat.qmul(self.q_imu_body, q), mounts)

    def device_us(self, times: FloatArray) -> npt.NDArray[np.int64]:
        """The glove's own clock at loop times ``times``: its boot offset, its crystal's
        rate error, wrapped at 2^32 us as the SAMPLE field is."""
        dev = (times + self.boot_offset_s) * (1.0 + self.drift)
        return np.round(dev * 1e6).astype(np.int64) & 0xFFFFFFFF

    def frames(self, times: FloatArray, r_forearm: FloatArray, r_hand: FloatArray
               ) -> list[bytes]:
        """One SAMPLE frame's wire bytes per instant (see :meth:`encode`)."""
        return self._encode(times, r_forearm, r_hand)

    def encode(self, times: FloatArray, r_forearm: FloatArray, r_hand: FloatArray) -> bytes:
        """Wire bytes of the SAMPLE frames at ``times`` (noise and quantisation applied)."""
        return b"".join(self._encode(times, r_forearm, r_hand))

    def _encode(self, times: FloatArray, r_forearm: FloatArray, r_hand: FloatArray
                ) -> list[bytes]:
        n = times.shape[0]
        if n == 0:
            return []
        q = self._orientations(r_forearm, r_hand)  # hand rows, then forearm rows
        sd = math.radians(self.config.noise_deg)
        if sd > 0:
            # (2, N, 3): the hand's noise, then the forearm's - the rows of ``q``
            nz = self.rng.standard_normal((2, n, 3)) * sd
            q = quat.qmul(_small_rotation(nz.reshape(2 * n, 3)), q)
        iq = _quantise(q).tolist()  # Python ints, as the fields are
        t_us = self.device_us(times).tolist()
        ih_l, if_l = iq[:n], iq[n:]
        out: list[bytes] = []
        cs, fl = self.config.calib_stat, int(Flag.VALID)
        pack, kind = _SAMPLE_BODY.pack, MsgType.SAMPLE
        for i in range(n):
            # the SAMPLE body packed from the protocol's layout (encode_message's bytes
            # without building the message objects, half a frame's cost)
            body = pack(self.seq & 0xFFFF, t_us[i], *ih_l[i], cs, fl, *if_l[i], cs, fl)
            frame = encode_wire(kind, body)
            if self.corrupt_every and self.seq % self.corrupt_every == 0:
                b = bytearray(frame)
                b[len(b) // 2] ^= 0x40  # a flipped bit on the line: the CRC must catch it
                frame = bytes(b)
            out.append(frame)
            self.seq += 1
        self.samples_made += n
        return out

    def arrivals(self, times: FloatArray) -> FloatArray:
        """When each sample reaches the host (loop clock): after the link's delay."""
        c = self.config
        return times + self.rng.uniform(c.link_min_s, c.link_max_s, times.shape[0])


_SAMPLE_BODY = struct.Struct("<" + "".join(code for _, code in SAMPLE_LAYOUT))


def _small_rotation(v: FloatArray) -> FloatArray:
    ang = np.linalg.norm(v, axis=-1)
    half = 0.5 * ang
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(ang > 1e-12, np.sin(half) / ang, 0.5)
    return np.concatenate([np.cos(half)[:, None], v * k[:, None]], axis=-1)


def _quantise(q: FloatArray) -> npt.NDArray[np.int64]:
    q = np.where(q[:, :1] < 0, -q, q)  # one sign, as the BNO055 reports mostly
    return np.clip(np.round(q * QUAT_ONE), -32768, 32767).astype(np.int64)


class GloveReceiver:
    """The host side: wire bytes -> decoded readings on the loop's clock.

    Decoding is ``protocol.Receiver``'s; samples whose sensors are not both VALID are
    dropped (the scorer must not see them). The device clock is unwrapped past 2^32 us
    and mapped to the loop clock by the boot offset and the drift, known exactly: the
    old in-process path (``LoopConfig(wire=False)``). The default wire path fits them
    from the arrival times instead, as a real host does (``pipeline.GloveClock``)."""

    def __init__(self, boot_offset_s: float, drift: float = 0.0) -> None:
        self.receiver = Receiver()
        self.boot_offset_s = boot_offset_s
        self.drift = drift
        self._wraps = 0
        self._last_us: int | None = None
        self.invalid = 0
        self.received = 0

    def feed(self, data: bytes) -> list[GloveReading]:
        out: list[GloveReading] = []
        for msg in self.receiver.feed(data):
            if not isinstance(msg, Sample):
                continue
            self.received += 1
            if self._last_us is not None and msg.t_us < self._last_us - (1 << 31):
                self._wraps += 1
            self._last_us = msg.t_us
            h, f = msg.hand, msg.forearm
            if not (h.flags & Flag.VALID and f.flags & Flag.VALID):
                self.invalid += 1
                continue
            t = (msg.t_us + (self._wraps << 32)) * 1e-6 / (1.0 + self.drift) - self.boot_offset_s
            qh = np.asarray(h.quat, dtype=float) / QUAT_ONE
            qf = np.asarray(f.quat, dtype=float) / QUAT_ONE
            out.append(GloveReading(t, qh / np.linalg.norm(qh), qf / np.linalg.norm(qf),
                                    msg.seq))
        return out


# --------------------------------------------------------------------------- both together

SENSOR_NAMES = ("camera", "glove")


class SensorSuite:
    """Camera and glove on one worker, simulated a block of time at a time.

    ``block(t0, t1)`` evaluates the worker's posture at every frame and sample instant in
    [t0, t1) (one vectorised forward kinematics), captures the skeleton frames, encodes the
    glove samples and decodes them with the host receiver. Valid while t1 - t0 does not
    exceed the worker's reaction delay (see ``worker.py``)."""

    def __init__(self, worker: Worker, camera: Camera, glove: GloveSim) -> None:
        self.worker = worker
        self.camera = camera
        self.glove = glove
        self.receiver = GloveReceiver(glove.boot_offset_s, glove.drift)
        self.bytes_sent = 0

    def _sample(self, t0: float, t1: float) -> tuple[FloatArray, FloatArray, list[Skeleton],
                                                     FloatArray, FloatArray, FloatArray] | None:
        """The worker's postures at every camera and glove instant of [t0, t1): (instants,
        postures, skeleton frames, glove times, forearm and hand rotations at them)."""
        ct = self.camera.frame_times(t0, t1)
        gt = self.glove.sample_times(t0, t1)
        times = np.union1d(ct, gt)
        if times.size == 0:
            return None
        q = self.worker.postures(times)
        elbow, wrist, _tip, _ru, r_fa, r_hand = segment_frames(self.worker.geometry, q)
        ic = np.searchsorted(times, ct)
        ig = np.searchsorted(times, gt)
        skeletons = self.camera.capture(ct, elbow[ic], wrist[ic])
        return times, q, skeletons, gt, r_fa[ig], r_hand[ig]

    def block(self, t0: float, t1: float) -> tuple[list[Skeleton], list[GloveReading],
                                                    FloatArray, FloatArray]:
        """(skeleton frames, glove readings, all instants, postures at them)."""
        got = self._sample(t0, t1)
        if got is None:
            return [], [], np.zeros(0), np.zeros((0, 7))
        times, q, skeletons, gt, r_fa, r_hand = got
        wire_bytes = self.glove.encode(gt, r_fa, r_hand)
        self.bytes_sent += len(wire_bytes)
        readings = self.receiver.feed(wire_bytes)
        return skeletons, readings, times, q

    def block_raw(self, t0: float, t1: float
                  ) -> tuple[list[Skeleton], list[tuple[float, bytes]], FloatArray, FloatArray]:
        """As :meth:`block`, but the glove as a real host receives it: each SAMPLE
        frame's bytes with its arrival time on the loop clock (after the link's delay;
        arrivals past ``t1`` belong to the block too - the caller orders by time). The
        device times inside are the glove's own clock (unknown offset, drifting); the
        host must decode and fit them (``recording.Session`` -> ``Pipeline``)."""
        got = self._sample(t0, t1)
        if got is None:
            return [], [], np.zeros(0), np.zeros((0, 7))
        times, q, skeletons, gt, r_fa, r_hand = got
        frames = self.glove.frames(gt, r_fa, r_hand)
        arrive = self.glove.arrivals(gt)
        self.bytes_sent += sum(len(f) for f in frames)
        return skeletons, list(zip(arrive.tolist(), frames, strict=True)), times, q


# --------------------------------------------------------------------------- live glove


@dataclass
class UdpGloveLink:
    """Drive ``glove-sim --pty --motion-udp 0`` with the worker's orientations and read
    its serial stream back (the live demo's glove path).

    ``send(q_hand, q_forearm)`` sets both sensors' orientation (the firmware samples and
    frames them at its own 100 Hz). ``drain()`` hands over the raw bytes received since
    the last call, each chunk with ``time.monotonic()`` at its arrival: raw bytes, not
    decoded samples, because the loop feeds them to a ``recording.Session`` - the path a
    recording stores and a replay re-decodes, so a replay reproduces the live run.

    A reader thread stamps the chunks on arrival (so the loop's sleeping between
    instants does not shift receive times); ``close()`` (or leaving a ``with`` block)
    stops it and the simulator, whatever happened before.
    """

    binary: str | None = None
    extra_args: Sequence[str] = ()
    startup_timeout_s: float = 5.0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __post_init__(self) -> None:
        from ..transport.serial import SerialTransport
        from .glove_sim import SimGlove

        self.sim = SimGlove(["--motion-udp", "0", *self.extra_args], binary=self.binary)
        self._chunks: list[tuple[float, bytes]] = []
        self._stop = threading.Event()
        self.bytes_received = 0
        self.error: str = ""
        try:
            self.udp_port = self._read_udp_port()
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.transport = SerialTransport(self.sim.pty)
            self.transport.open()
            self._thread = threading.Thread(target=self._read_loop, name="glove-sim-link",
                                            daemon=True)
            self._thread.start()
        except BaseException:
            self.sim.stop()
            raise

    @property
    def port(self) -> str:
        return self.sim.port

    def _read_udp_port(self) -> int:
        proc = self.sim.proc
        assert proc.stdout is not None
        fd = proc.stdout.fileno()
        line = b""
        deadline = time.monotonic() + self.startup_timeout_s
        while not line.endswith(b"\n"):
            r, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0.0))
            if not r:
                raise TimeoutError("glove-sim printed no motion udp port")
            import os

            chunk = os.read(fd, 1)
            if not chunk:
                raise RuntimeError("glove-sim exited before printing its udp port")
            line += chunk
        return int(line.decode().split()[-1])

    def _read_loop(self) -> None:
        try:
            while not self._stop.is_set():
                data = self.transport.read(0.05)
                if data:
                    now = time.monotonic()
                    with self._lock:
                        self._chunks.append((now, data))
                        self.bytes_received += len(data)
        except Exception as e:  # reported by the loop's watchdog / the demo's summary
            self.error = f"{type(e).__name__}: {e}"

    def drain(self) -> list[tuple[float, bytes]]:
        """The chunks received since the last call: (monotonic arrival time, bytes)."""
        with self._lock:
            out, self._chunks = self._chunks, []
        return out

    def alive(self) -> bool:
        return self.sim.alive() and not self.error

    def send(self, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike) -> None:
        h = np.asarray(q_hand, float)
        f = np.asarray(q_forearm, float)
        text = " ".join(f"{v:.6f}" for v in (*h, *f))
        self.sock.sendto(text.encode(), ("127.0.0.1", self.udp_port))

    def close(self) -> None:
        self._stop.set()
        try:
            self._thread.join(timeout=1.0)
            self.transport.close()
        finally:
            self.sock.close()
            self.sim.stop()

    def __enter__(self) -> UdpGloveLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
