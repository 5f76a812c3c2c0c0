"""The study's world: the participants, the box the robot holds, the targets on it and
the session's simulated worker, camera, glove and robot (the paper's study, Shafti et al.
2019, section III, Figure 9).

This is the layout the worker model lives in, so it sits beside it: the skeleton source
``sim`` (``sim/source.py``) and the study (``experiment.py``, which adds the closed loop
and the scoring) both build their sessions here. Nothing here knows about the loop, the
assistant or the CLI.

The study layout (``StudyLayout``) is our reading of the paper's Figure 9, which gives it
only as a photograph: the targets are on the worker-facing side of the box, odd ones on
its lower half, even ones on its upper half, in three pairs across its width; the worker
points the tool (a welding gun: axis along the hand) into that face. A vertical face is
what the paper's wrist response needs (turning the box about the vertical straightens a
wrist bent in the welding grip); see docs/experiment.md for why the box's top and bottom
faces (``robot.workpiece.study_box``) were not used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..robot.baxter_robot import DEFAULT_HOLD_POSE, BaxterConfig, BaxterRobot
from ..robot.interface import body_to_base
from ..robot.workpiece import Workpiece
from .anthropometry import Person, Sex, Tool, person
from .sensors import Camera, CameraConfig, GloveConfig, GloveSim, SensorSuite
from .worker import MotionConfig, Worker, placement

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "MODES",
    "TARGETS",
    "Scene",
    "SessionSpec",
    "StudyConfig",
    "StudyLayout",
    "build_scene",
    "participants",
    "session_specs",
]

MODES: tuple[str, ...] = ("human_only", "robot_assisted")
TARGETS: tuple[str, ...] = ("1", "2", "3", "4", "5", "6")


@dataclass(frozen=True)
class StudyLayout:
    """Where things are, in Baxter's base frame (m). The worker faces the robot across
    the box: body y (anterior) = base -x."""

    floor_z: float = -0.93  # Baxter's base frame sits ~0.93 m above the floor
    hold_xyz: tuple[float, float, float] = (0.70, 0.15, 0.07)  # gripper, as DEFAULT_HOLD_POSE
    box_size: tuple[float, float, float] = (0.30, 0.40, 0.30)  # depth (x), width (y), height
    target_dz: float = 0.11  # rows at the face centre -/+ this: odd low, even high
    target_dy: float = 0.06  # pairs at -dy (worker's left), 0, +dy
    reach_m: float = 0.54  # floor mark: shoulder this far from the face (comfortable reach
    # of the average participant: forearm + grip + tool)

    def hold_pose(self) -> FloatArray:
        t = DEFAULT_HOLD_POSE.copy()
        t[:3, 3] = self.hold_xyz
        return t

    def workpiece(self) -> Workpiece:
        """The box rigid in the gripper: edges along the base axes at the hold pose, its
        robot-side face at the gripper, targets on its worker-side face."""
        hold = self.hold_pose()
        sx, _sy, _sz = self.box_size
        centre = hold[:3, 3] + np.array([sx / 2.0, 0.0, 0.0])
        t_base_box = np.eye(4)
        t_base_box[:3, 3] = centre
        t_gripper_box = np.linalg.inv(hold) @ t_base_box
        targets: dict[str, tuple[npt.ArrayLike, npt.ArrayLike]] = {}
        for k, y in enumerate((-self.target_dy, 0.0, self.target_dy)):
            targets[str(2 * k + 1)] = ((sx / 2.0, y, -self.target_dz), (1.0, 0.0, 0.0))
            targets[str(2 * k + 2)] = ((sx / 2.0, y, self.target_dz), (1.0, 0.0, 0.0))
        return Workpiece.from_box_frame(self.box_size, t_gripper_box, targets)

    def shoulder_base(self, p: Person) -> FloatArray:
        """The working shoulder of a participant standing on the mark."""
        face_x = self.hold_xyz[0] + self.box_size[0]
        return np.array([face_x + self.reach_m, self.hold_xyz[1],
                         self.floor_z + p.shoulder_height_m])


@dataclass(frozen=True)
class StudyConfig:
    participants: int = 5
    trials: int = 3
    seed: int = 0
    hold_s: float = 20.0
    height_range_m: tuple[float, float] = (1.68, 1.90)
    handedness: str = "right"
    settle_s: float = 2.0  # robot and worker quiet this long -> the response is complete
    max_adjust_s: float = 40.0  # the hold starts after this at the latest
    targets: tuple[str, ...] = TARGETS
    modes: tuple[str, ...] = MODES
    layout: StudyLayout = field(default_factory=StudyLayout)
    tool: Tool = field(default_factory=Tool)
    motion: MotionConfig = field(default_factory=MotionConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    glove: GloveConfig = field(default_factory=GloveConfig)
    score_at: str = "camera"
    window_hold_s: float = 1.0  # "in the window" = below the threshold this long

    def __post_init__(self) -> None:
        if not (1 <= self.participants <= 100):
            raise ValueError(f"participants must be 1..100, got {self.participants}")
        if not (1 <= self.trials <= 50):
            raise ValueError(f"trials must be 1..50, got {self.trials}")
        if not (0.5 <= self.hold_s <= 600.0):
            raise ValueError(f"hold must be 0.5..600 s, got {self.hold_s}")
        if self.seed < 0:
            raise ValueError("seed must be >= 0")
        lo, hi = self.height_range_m
        if not (1.40 <= lo <= hi <= 2.10):
            raise ValueError("height range must be within 1.40..2.10 m")
        if not set(self.modes) <= set(MODES) or not self.modes:
            raise ValueError(f"modes must be among {MODES}")
        if not set(self.targets) <= set(TARGETS) or not self.targets:
            raise ValueError(f"targets must be among {TARGETS}")


@dataclass(frozen=True)
class SessionSpec:
    index: int
    participant: int
    mode: str
    trial: int
    height_m: float
    sex: Sex


def participants(cfg: StudyConfig) -> list[tuple[float, Sex]]:
    """Heights spread evenly over the range (so their mean is its middle); sex drawn
    from the seed (the paper does not report it)."""
    lo, hi = cfg.height_range_m
    n = cfg.participants
    heights = [0.5 * (lo + hi)] if n == 1 else list(np.linspace(lo, hi, n))
    rng = np.random.default_rng([cfg.seed, 7919])
    sexes: list[Sex] = ["female" if rng.random() < 0.5 else "male" for _ in range(n)]
    return [(round(float(h), 4), s) for h, s in zip(heights, sexes, strict=True)]


def session_specs(cfg: StudyConfig) -> list[SessionSpec]:
    out: list[SessionSpec] = []
    for p, (h, sex) in enumerate(participants(cfg)):
        for mode in cfg.modes:
            for trial in range(cfg.trials):
                out.append(SessionSpec(len(out), p, mode, trial, h, sex))
    return out


@dataclass
class Scene:
    """One session's world: the participant on the floor mark, the robot holding the box,
    and the sensors on the participant (``sensors.worker`` is the worker model)."""

    person: Person
    robot: BaxterRobot
    sensors: SensorSuite

    @property
    def worker(self) -> Worker:
        return self.sensors.worker

    def target_world(self, name: str) -> tuple[FloatArray, FloatArray]:
        """A target's point and face normal where the robot holds the box now."""
        tg = self.robot.workpiece_pose().targets_base[name]
        return tg.point, tg.normal

    def show_target(self, t: float, name: str) -> None:
        """Show the worker a target at time ``t`` (they reach after their reaction delay)."""
        p, n = self.target_world(name)
        self.worker.reach(t, name, p, n)


def build_scene(spec: SessionSpec, cfg: StudyConfig) -> Scene:
    """The session's world, seeded from ``(seed, participant, mode, trial)``."""
    lay = cfg.layout
    who = person(spec.height_m, spec.sex, cfg.handedness,  # type: ignore[arg-type]
                 name=f"p{spec.participant + 1:02d}", tool=cfg.tool)
    shoulder = lay.shoulder_base(who)
    yaw = math.pi / 2.0
    t_wb = placement(yaw, shoulder)
    # The robot's human-to-robot transform: the floor mark and this person's shoulder.
    robot = BaxterRobot(BaxterConfig(T_base_body=body_to_base(yaw, shoulder),
                                     hold_pose=lay.hold_pose(), workpiece=lay.workpiece()))
    mode_i = MODES.index(spec.mode)
    rng_session = np.random.default_rng([cfg.seed, spec.participant, mode_i, spec.trial, 1])
    rng_person = np.random.default_rng([cfg.seed, spec.participant, 2])
    worker = Worker(who, t_wb, np.random.default_rng([cfg.seed, spec.participant, mode_i,
                                                      spec.trial, 3]), motion=cfg.motion)
    camera = Camera(who, t_wb, lay.floor_z, rng_session, cfg.camera)
    glove = GloveSim(who, t_wb, rng_person, cfg.glove)  # mounting: one per person
    glove.rng = np.random.default_rng([cfg.seed, spec.participant, mode_i, spec.trial, 4])
    return Scene(who, robot, SensorSuite(worker, camera, glove))
