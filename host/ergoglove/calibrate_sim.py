"""A simulated person for trying ``ergoglove calibrate`` without one (``--skeleton sim``)
and for its tests, built from ``ergoglove.sim``.

:class:`SimPerson` is a worker standing in front of the camera with the glove on: it
takes a posture when told to (``adopt``). :class:`LiveSender` plays it live: the skeleton
as UDP JSON frames (the documented live feed, docs/skeleton-format.md) and both IMU
orientations to ``glove-sim --motion-udp``, so the real calibration instructs a "person"
who follows what it prints. The person is the study's simulated worker
(docs/experiment.md): its reaction delay, minimum-jerk movements and postural sway.
"""

from __future__ import annotations

import socket
import threading
import time

import numpy as np

from .sim import HANGING, Camera, CameraConfig, GloveSim, SensorSuite, Worker, person
from .sim.arm import NEUTRAL, segment_frames
from .sim.sensors import GloveConfig
from .sim.worker import MotionConfig, placement
from .skeleton_sources import encode_json_frame

POSTURES = {"reference": NEUTRAL, "hanging": HANGING}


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


__all__ = ["POSTURES", "LiveSender", "SimPerson", "free_udp_port"]
