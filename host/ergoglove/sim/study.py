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

import dataclasses
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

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
    "TASK_SETS",
    "Scene",
    "Task",
    "TaskSet",
    "SessionSpec",
    "StudyConfig",
    "StudyLayout",
    "build_scene",
    "full_tasks",
    "load_tasks",
    "paper_tasks",
    "reach_tasks",
    "task_set",
    "participants",
    "session_specs",
]

MODES: tuple[str, ...] = ("human_only", "robot_assisted")
TARGETS: tuple[str, ...] = ("1", "2", "3", "4", "5", "6")


ToolHold = Literal["soft", "exact"]


@dataclass(frozen=True)
class Task:
    """One target on the box: a point and the outward normal of the face it is on, in
    the box frame (m, from the box's centre; x towards the worker, y to the worker's
    right, z up, edges along Baxter's base axes at the hold pose).

    ``tool``: how square the tool must sit on the face. "soft" (a welding gun: a few
    degrees of work angle are tolerated rather than break the wrist) or "exact" (a drill
    or a screwdriver: the bit must go in along the normal, so the wrist takes what the
    arm cannot)."""

    name: str
    point: tuple[float, float, float]
    normal: tuple[float, float, float] = (1.0, 0.0, 0.0)
    tool: ToolHold = "soft"
    side: str = ""  # a short description for tables ("lower", "out to the side", ...)
    # The part this target is on, when it is not the task set's box: its size (m, box
    # frame; as deep as the box, its face where the box's face is, centred on the same
    # grip), presented alone (``TaskSet.present_each``). None: the task set's box.
    part: tuple[float, float, float] | None = None
    # Where the robot presents this target's part (``TaskSet.present_each``): the gripper
    # this far from the layout's hold position (m, base axes, which are the box's at the
    # hold pose). A cell is laid out so that the robot has travel where the responses
    # to the target go: see ``_REACH_TASKS``.
    hold_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.name or len(self.name) > 16 or not self.name.replace("-", "").isalnum():
            raise ValueError(f"task name {self.name!r}: 1..16 letters, digits or '-'")
        if len(self.point) != 3 or len(self.normal) != 3:
            raise ValueError(f"task {self.name}: point and normal need 3 values")
        vals = [*self.point, *self.normal]
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in vals):
            raise ValueError(f"task {self.name}: point and normal must be finite numbers")
        if not all(abs(v) <= 1.0 for v in self.point):
            raise ValueError(f"task {self.name}: the point must be within 1 m of the box centre")
        if math.hypot(*self.normal) < 1e-6:
            raise ValueError(f"task {self.name}: the normal must not be zero")
        if self.tool not in ("soft", "exact"):
            raise ValueError(f"task {self.name}: tool must be soft or exact, not {self.tool!r}")
        if self.part is not None and (len(self.part) != 3 or not all(
                isinstance(v, int | float) and 0.05 <= v <= 1.0 for v in self.part)):
            raise ValueError(f"task {self.name}: part sides must be 0.05..1.0 m")
        sh = self.hold_shift
        if len(sh) != 3 or not all(isinstance(v, int | float) and math.isfinite(v)
                                   and abs(v) <= 0.5 for v in sh):
            raise ValueError(f"task {self.name}: hold_shift needs 3 numbers within 0.5 m")


@dataclass(frozen=True)
class TaskSet:
    """The box and the targets the worker reaches in turn (in this order).

    ``present_each``: between two targets the worker lowers the tool to the working
    posture and, robot-assisted, the robot brings the box back to its hold pose before
    the next one is shown (each target a new part), instead of leaving it where the last
    target's responses put it (the paper's protocol, one box for six targets)."""

    name: str
    box_size: tuple[float, float, float]
    tasks: tuple[Task, ...]
    present_each: bool = False
    # The holding arm's configuration at the hold pose, as an IK seed (rad, s0..w2; None:
    # Baxter's neutral pose, which leaves w1 6 deg from its -1.5708 limit).
    hold_seed: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not self.tasks:
            raise ValueError(f"task set {self.name}: no tasks")
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"task set {self.name}: task names must be unique")
        if len(self.box_size) != 3 or not all(0.05 <= v <= 1.0 for v in self.box_size):
            raise ValueError(f"task set {self.name}: box sides must be 0.05..1.0 m")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tasks)

    def centred(self) -> TaskSet:
        """The same targets on one box at the layout's hold pose, not presented each (a
        session that leaves the box where its responses put it, as the demo): every
        ``hold_shift`` folded into its target's point, so each target is where it is
        when its own part is presented."""
        tasks = tuple(dataclasses.replace(
            t, point=tuple(p + d for p, d in zip(t.point, t.hold_shift, strict=True)),
            hold_shift=(0.0, 0.0, 0.0)) for t in self.tasks)
        return dataclasses.replace(self, tasks=tasks, present_each=False)

    def task(self, name: str) -> Task:
        for t in self.tasks:
            if t.name == name:
                return t
        raise KeyError(name)


def _face_normal(turn_deg: float = 0.0, tilt_deg: float = 0.0) -> tuple[float, float, float]:
    """The worker-side face's normal (+x) turned about the vertical by ``turn_deg``
    (positive: towards the worker's right) and tilted up by ``tilt_deg``."""
    t, u = math.radians(turn_deg), math.radians(tilt_deg)
    return (math.cos(u) * math.cos(t), math.cos(u) * math.sin(t), math.sin(u))


def _paper_tasks(sx: float, dy: float, dz: float) -> tuple[Task, ...]:
    out: list[Task] = []
    for k, y in enumerate((-dy, 0.0, dy)):
        out.append(Task(str(2 * k + 1), (sx / 2.0, y, -dz), side="lower"))
        out.append(Task(str(2 * k + 2), (sx / 2.0, y, dz), side="upper"))
    return tuple(out)


def paper_tasks() -> TaskSet:
    """The paper's six targets (Figure 9): odd ones low, even ones high, on the face."""
    return TaskSet("paper", (0.30, 0.40, 0.30), _paper_tasks(0.30, 0.06, 0.11))


# The other sets use a wider box (0.80 m: a car door panel rather than a crate) so that a
# target can sit beside the shoulder or across the body. Where each target sits was
# chosen from the worker model's own least-discomfort reaches (sim/reach.py) over the
# study's heights (1.68..1.90 m): see docs/experiment.md for the angles they lead to.
_WIDE = (0.30, 0.80, 0.30)
# The side and cross-body parts are presented off-centre (``hold_shift``), each target
# where it was on the centred box (base y 0.45 and -0.15, 0.30 m right and left of the
# shoulder): their responses move the box towards the midline and the opposite way by
# 0.2-0.4 m, and the centred 0.80 m box has 0.20 m of the workspace's 1.20 m each side.
_SIDE_SHIFT = 0.19  # 0.39 m of travel towards the worker's midline, 0.01 m beyond
_REACH_TASKS = (
    # Beside the working shoulder: the arm goes out to the side (abduction, cause 2).
    Task("side", (0.15, 0.30 - _SIDE_SHIFT, 0.0), side="out to the side",
         hold_shift=(0.0, _SIDE_SHIFT, 0.0)),
    # Across the body: the forearm crosses the midline (the worksheet's +1; cause 4).
    Task("across", (0.15, -0.30 + _SIDE_SHIFT, 0.11), side="across the body",
         hold_shift=(0.0, -_SIDE_SHIFT, 0.0)),
    # Low and close: the forearm drops, the elbow opens below 60 deg (cause 3).
    Task("low", (0.15, 0.0, -0.13), side="low"),
    # A recess 10 cm into the face: the upper arm reaches forward past 20 deg (cause 1).
    Task("pocket", (0.05, 0.0, -0.05), side="recess"),
)
# The wrist targets' parts: a 0.30 m cube on a fixture, gripped where the box is (its
# face where the box's face is, so every participant reaches the same point and normal).
# Turned about the target, the 0.80 m box's far corner swept 0.26 m per 30 deg (bounded
# to 0.15 m per command, and into the workspace's base x <= 1.20 m): the cube's 0.17 m.
_FIXTURE = (0.30, 0.30, 0.30)
# The full set's arm configuration at the hold: the wrist flipped (w0 - pi, w1 negated,
# w2 - pi from the neutral-seeded solution), the same gripper pose with every joint >= 30
# deg from its limits, where the neutral-seeded one has w1 6 deg from -1.5708 and a
# 30 deg turn puts it on the limit (every later step of that part then fails its IK).
_WRIST_FLIPPED = (-0.04, 0.37, -0.90, 1.91, -2.46, 1.45, -2.01)
_WRIST_TASKS = (
    # A face turned 30 deg to the worker's left, drilled square: the wrist extends in the
    # grip to keep the bit on the normal (cause 5). Turned 20 deg, the two tallest
    # participants' response chain over-turned it (their "flexion" is partly the tool's
    # pitch, held with a pronated forearm) and ended worse than human-only (2.98 vs 2.00
    # at 1.845 m); at 30 deg no participant ends worse (docs/experiment.md).
    Task("twist", (0.15, 0.0, 0.11), _face_normal(turn_deg=-30.0), tool="exact",
         side="turned face", part=_FIXTURE),
    # A chamfer tilted 15 deg up at mid-height, drilled square: the wrist deviates
    # (ulnar, cause 6) for the shorter participants, 28/20/13 deg at 1.68/1.735/1.79 m;
    # the taller reach it inside the window. Tilted 30 deg, the deviation the shortest
    # needed passed the ulnar range and they pronated instead (read as cause 5 first).
    Task("bend", (0.15, 0.0, 0.05), _face_normal(tilt_deg=15.0), tool="exact",
         side="tilted face", part=_FIXTURE),
)


def reach_tasks() -> TaskSet:
    """Targets beside, across, below and into the box: the arm's causes (1-4)."""
    return TaskSet("reach", _WIDE, _REACH_TASKS, present_each=True)


def full_tasks() -> TaskSet:
    """The paper's six on the wide box, then every cause's own target."""
    return TaskSet("full", _WIDE, (*_paper_tasks(0.30, 0.06, 0.11), *_REACH_TASKS,
                                   *_WRIST_TASKS), present_each=True,
                   hold_seed=_WRIST_FLIPPED)


TASK_SETS: dict[str, Callable[[], TaskSet]] = {
    "paper": paper_tasks, "reach": reach_tasks, "full": full_tasks}


def load_tasks(path: str | os.PathLike[str]) -> TaskSet:
    """A task file (JSON): ``{"name": ..., "box_size": [x, y, z], "tasks": [{"name": ...,
    "point": [x, y, z], "normal": [x, y, z], "tool": "soft"|"exact", "side": ...}]}``.
    Any mistake is one ValueError line naming the file."""
    try:
        with open(path, encoding="utf-8") as f:
            d = json.load(f)
        if not isinstance(d, dict) or not isinstance(d.get("tasks"), list):
            raise ValueError("needs an object with a list 'tasks'")
        known = {"name", "point", "normal", "tool", "side"}
        tasks = []
        for i, t in enumerate(d["tasks"]):
            if not isinstance(t, dict) or set(t) - known or "name" not in t or "point" not in t:
                raise ValueError(f"task {i + 1}: needs name and point (and only {sorted(known)})")
            tasks.append(Task(str(t["name"]), tuple(t["point"]),
                              tuple(t.get("normal", (1.0, 0.0, 0.0))),
                              t.get("tool", "soft"), str(t.get("side", ""))))
        return TaskSet(str(d.get("name", os.path.basename(os.fspath(path)))),
                       tuple(d.get("box_size", _WIDE)), tuple(tasks))
    except (OSError, ValueError, TypeError) as e:
        raise ValueError(f"task file {os.fspath(path)}: {e}") from None


def task_set(spec: str) -> TaskSet:
    """``paper``, ``reach``, ``full`` or the path of a task file."""
    if spec in TASK_SETS:
        return TASK_SETS[spec]()
    if spec.endswith(".json") or os.path.sep in spec:
        return load_tasks(spec)
    raise ValueError(f"task {spec!r}: one of {', '.join(TASK_SETS)} or a .json task file")


@dataclass(frozen=True)
class StudyLayout:
    """Where things are, in Baxter's base frame (m). The worker faces the robot across
    the box: body y (anterior) = base -x."""

    floor_z: float = -0.93  # Baxter's base frame sits ~0.93 m above the floor
    hold_xyz: tuple[float, float, float] = (0.70, 0.15, 0.07)  # gripper, as DEFAULT_HOLD_POSE
    box_depth_m: float = 0.30  # every task set's box: the floor mark is from its face
    reach_m: float = 0.54  # floor mark: shoulder this far from the face (comfortable reach
    # of the average participant: forearm + grip + tool)

    def hold_pose(self, task: Task | None = None) -> FloatArray:
        """The gripper's pose holding the box (for ``task``'s part: ``Task.hold_shift``)."""
        t = DEFAULT_HOLD_POSE.copy()
        t[:3, 3] = self.hold_xyz
        if task is not None:
            t[:3, 3] += task.hold_shift
        return t

    def workpiece(self, tasks: TaskSet | None = None, task: str | None = None) -> Workpiece:
        """The box rigid in the gripper: edges along the base axes at the hold pose, its
        robot-side face at the gripper, the targets of ``tasks`` (default: the paper's).
        ``task``: what the robot holds while that target is presented - its own part
        (``Task.part``: that size, that target only) if it has one, else the box."""
        ts = tasks if tasks is not None else paper_tasks()
        size, tasks_on = ts.box_size, ts.tasks
        if task is not None and ts.task(task).part is not None:
            size, tasks_on = ts.task(task).part, (ts.task(task),)  # type: ignore[assignment]
        hold = self.hold_pose()
        sx = size[0]
        if abs(sx - self.box_depth_m) > 1e-9:
            raise ValueError(f"task set {ts.name}: the box must be {self.box_depth_m} m deep "
                             "(the floor mark is measured from its face)")
        centre = hold[:3, 3] + np.array([sx / 2.0, 0.0, 0.0])
        t_base_box = np.eye(4)
        t_base_box[:3, 3] = centre
        t_gripper_box = np.linalg.inv(hold) @ t_base_box
        targets = {t.name: (t.point, t.normal) for t in tasks_on}
        return Workpiece.from_box_frame(size, t_gripper_box, targets)

    def shoulder_base(self, p: Person) -> FloatArray:
        """The working shoulder of a participant standing on the mark."""
        face_x = self.hold_xyz[0] + self.box_depth_m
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
    targets: tuple[str, ...] = ()  # () = every target of the task set, in its order
    modes: tuple[str, ...] = MODES
    layout: StudyLayout = field(default_factory=StudyLayout)
    tool: Tool = field(default_factory=Tool)
    motion: MotionConfig = field(default_factory=MotionConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    glove: GloveConfig = field(default_factory=GloveConfig)
    score_at: str = "camera"
    window_hold_s: float = 1.0  # "in the window" = below the threshold this long
    tasks: TaskSet = field(default_factory=paper_tasks)
    hysteresis_deg: float | None = None  # the assistant's (None: its default)
    # Settings given explicitly (ergoglove config: file, ERGOGLOVE_*, --set) that the study
    # honours, as (dotted key, value): assistant.* and scoring.* (experiment.STUDY_SETTINGS)
    settings: tuple[tuple[str, Any], ...] = ()
    score: bool = True  # False: sensors, wire and robot only (the benchmark's baseline)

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
        if not self.targets:
            object.__setattr__(self, "targets", self.tasks.names)
        if not set(self.targets) <= set(self.tasks.names):
            raise ValueError(f"targets must be among {', '.join(self.tasks.names)}")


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
    tasks: TaskSet = field(default_factory=paper_tasks)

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
        self.worker.reach(t, name, p, n, tool_normal=self.tasks.task(name).tool)


def build_scene(spec: SessionSpec, cfg: StudyConfig) -> Scene:
    """The session's world, seeded from ``(seed, participant, mode, trial)``; the robot
    holds the part of the session's first target (``Task.hold_shift``)."""
    lay = cfg.layout
    who = person(spec.height_m, spec.sex, cfg.handedness,  # type: ignore[arg-type]
                 name=f"p{spec.participant + 1:02d}", tool=cfg.tool)
    shoulder = lay.shoulder_base(who)
    yaw = math.pi / 2.0
    t_wb = placement(yaw, shoulder)
    # The robot's human-to-robot transform: the floor mark and this person's shoulder.
    robot = BaxterRobot(BaxterConfig(T_base_body=body_to_base(yaw, shoulder),
                                     hold_pose=lay.hold_pose(cfg.tasks.task(cfg.targets[0])),
                                     hold_seed=cfg.tasks.hold_seed,
                                     workpiece=lay.workpiece(cfg.tasks)))
    mode_i = MODES.index(spec.mode)
    rng_session = np.random.default_rng([cfg.seed, spec.participant, mode_i, spec.trial, 1])
    rng_person = np.random.default_rng([cfg.seed, spec.participant, 2])
    worker = Worker(who, t_wb, np.random.default_rng([cfg.seed, spec.participant, mode_i,
                                                      spec.trial, 3]), motion=cfg.motion)
    camera = Camera(who, t_wb, lay.floor_z, rng_session, cfg.camera)
    glove = GloveSim(who, t_wb, rng_person, cfg.glove)  # mounting: one per person
    glove.rng = np.random.default_rng([cfg.seed, spec.participant, mode_i, spec.trial, 4])
    return Scene(who, robot, SensorSuite(worker, camera, glove), cfg.tasks)
