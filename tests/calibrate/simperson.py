"""A simulated person for the calibration tests, built from ``ergoglove.sim``.

``SimPerson`` is a worker standing in front of the camera with the glove on: it takes a
posture when told to (``adopt``) and yields what the camera and the glove see. Used two
ways:

* ``SimInputs``: the calibration's :class:`~ergoglove.calibrate.Inputs` on a fake clock
  (``SensorSuite.block`` produces exactly the data of the elapsed time);
* ``LiveSender``: a thread that sends the skeleton as UDP JSON frames (the documented
  live feed) and both IMU orientations to ``glove-sim --motion-udp``, so the real CLI
  calibrates a "person" who follows its printed instructions.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Mapping

import numpy as np

from ergoglove.calibrate import GloveFrame
from ergoglove.ergonomics.skeleton import Skeleton
from ergoglove.sim import HANGING, Camera, CameraConfig, GloveSim, SensorSuite, Worker, person
from ergoglove.sim.arm import NEUTRAL, segment_frames
from ergoglove.sim.sensors import GloveConfig
from ergoglove.sim.worker import MotionConfig, placement
from ergoglove.skeleton_sources import encode_json_frame
from ergoglove.stream.types import Calibration

POSTURES = {"reference": NEUTRAL, "hanging": HANGING}


class FakeClock:
    def __init__(self, t0: float = 0.0) -> None:
        self.t = t0
        self.sleeps = 0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.sleeps += 1
        self.t += max(seconds, 0.0)


class SimPerson:
    """A worker, the camera on them and the glove on their arm (seeded)."""

    def __init__(self, seed: int = 1, *, arm: str = "right", height_m: float = 1.75,
                 sway_scale: float = 1.0, camera: CameraConfig | None = None,
                 mounting_max_deg: float = 180.0) -> None:
        rng = np.random.default_rng(seed)
        self.person = person(height_m, "male", arm)  # type: ignore[arg-type]
        t_wb = placement(0.0, [0.0, 0.0, self.person.shoulder_height_m])
        base = MotionConfig()
        motion = MotionConfig(sway_deg=tuple(s * sway_scale for s in base.sway_deg))
        self.worker = Worker(self.person, t_wb, np.random.default_rng([seed, 1]), motion=motion)
        self.camera = Camera(self.person, t_wb, 0.0, np.random.default_rng([seed, 2]),
                             camera or CameraConfig())
        self.glove = GloveSim(self.person, t_wb, rng,
                              GloveConfig(mounting_max_deg=mounting_max_deg))
        self.suite = SensorSuite(self.worker, self.camera, self.glove)
        self.offset: np.ndarray | None = None  # added to every posture (deliberately off)

    def adopt(self, t: float, stage: str) -> None:
        q = np.array(POSTURES[stage], dtype=float)
        if self.offset is not None:
            q = q + self.offset
        self.worker.adopt(t, q, still=True)

    def glove_quats(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact hand/forearm IMU quaternions (w, x, y, z) for postures (N, 7)."""
        frames = segment_frames(self.worker.geometry, np.atleast_2d(q))
        return self.glove.orientations(frames[4], frames[5])


class SimInputs:
    """The calibration's inputs from a :class:`SimPerson` on a :class:`FakeClock`."""

    skeleton_spec = "sim-person"

    def __init__(self, who: SimPerson, clock: FakeClock,
                 calib: Mapping[str, Calibration | None] | None = None) -> None:
        self.who = who
        self.clock = clock
        self._t = clock.now()
        self.calib = calib
        self.skeleton_ended = False
        self.silent_camera = False

    def poll(self) -> tuple[list[Skeleton], list[GloveFrame]]:
        sk_all: list[Skeleton] = []
        gl_all: list[GloveFrame] = []
        t1 = self.clock.now()
        block = self.who.worker.motion.reaction_delay_s  # SensorSuite's causality limit
        while self._t < t1 - 1e-12:
            te = min(self._t + block, t1)
            sk, readings, _, _ = self.who.suite.block(self._t, te)
            self.who.worker.fold(self._t)
            sk_all += sk
            gl_all += [GloveFrame(r.t, tuple(r.q_hand), tuple(r.q_forearm))  # type: ignore[arg-type]
                       for r in readings]
            self._t = te
        return ([] if self.silent_camera else sk_all), gl_all

    def bno_status(self) -> Mapping[str, Calibration | None]:
        return self.calib or {}


class LiveSender:
    """Plays a :class:`SimPerson` live: skeleton frames to ``skeleton_addr`` (UDP JSON, at
    the camera's rate) and orientations to glove-sim's ``--motion-udp`` port (100 Hz).
    ``stage`` selects the posture; ``None`` holds the arm where it is."""

    def __init__(self, who: SimPerson, skeleton_addr: tuple[str, int],
                 motion_port: int | None) -> None:
        self.who = who
        self.skeleton_addr = skeleton_addr
        self.motion_port = motion_port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.stage: str | None = None
        self._adopted: str | None = None
        self._stop = threading.Event()
        self.frames_sent = 0
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> LiveSender:
        self._thread.start()
        return self

    def _run(self) -> None:
        w, cam = self.who.worker, self.who.camera
        t0 = time.monotonic()
        dt = 0.01
        k = 0
        next_frame = 0.0
        while not self._stop.is_set():
            t = k * dt
            stage = self.stage
            if stage is not None and stage != self._adopted:
                # Instructions are followed at once; the worker's own reaction delay and
                # minimum-jerk movement still apply.
                self.who.adopt(t, stage)
                self._adopted = stage
            q = w.postures(np.array([t]))
            w.fold(t)
            qh, qf = self.who.glove_quats(q)
            if self.motion_port is not None:
                text = " ".join(f"{v:.6f}" for v in (*qh[0], *qf[0]))
                self.sock.sendto(text.encode(), ("127.0.0.1", self.motion_port))
            if t >= next_frame - 1e-9:
                elbow, wrist = segment_frames(w.geometry, q)[:2]
                for sk in cam.capture(np.array([t]), elbow, wrist):
                    self.sock.sendto(encode_json_frame(sk).encode(), self.skeleton_addr)
                    self.frames_sent += 1
                next_frame += 1.0 / cam.config.rate_hz
            k += 1
            delay = t0 + k * dt - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def sim_levels(t: float) -> dict[str, Calibration]:
    """CALIB_STAT as glove-sim raises it while fusing: gyro per 0.5 s, mag per 1 s, acc
    per 2 s, sys the lowest."""
    g, m, a = (min(3, math.floor(t / p)) for p in (0.5, 1.0, 2.0))
    c = Calibration(min(g, m, a), g, a, m)
    return {"hand": c, "forearm": c}
