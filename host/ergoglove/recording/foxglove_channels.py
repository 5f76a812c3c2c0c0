"""The session as Foxglove's standard messages, beside the exact ``ergoglove.*`` channels.

The exact channels (``schema.py``) are what replay reproduces; Foxglove can only list
them. This module turns the same session calls (``raw``, ``sample``, ``skeleton``,
``step``, ``robot``) into ``foxglove.messages`` types, so Foxglove's 3D, image, plot and
log panels show the worker, the glove, the robot and the box. One :class:`FoxgloveView`
serves both the recording (``RecordingWriter`` writes its output into the same MCAP
file, protobuf-encoded) and the live WebSocket server (``foxglove_live.py``).

Frames (parent -> child), all from the session's own data:

- ``base``: Baxter's base frame, the root.
- ``base -> body``: the configured human-to-robot transform ``T_base_body`` (the
  robot's own, or ``DEFAULT_T_BASE_BODY`` when no robot is attached).
- ``body -> camera``: the inverse of the body frame the scorer builds from the skeleton
  (``ergonomics.bodyframe``): the skeleton's joints are drawn in ``camera``, exactly as
  the source gave them.
- ``camera -> forearm_imu``: placed on the skeleton's forearm, 3/4 of the way from the
  elbow to the wrist, x along the forearm, z towards the trunk's up. The BNO055 reports
  its orientation in its own earth frame, whose heading the camera does not know, so
  the forearm IMU is located by the skeleton, not by its quaternion.
- ``forearm_imu -> hand_imu``: the measured relative rotation ``q_forearm^-1 q_hand``
  (the quantity the wrist angles come from), 8 cm beyond the wrist joint.
- ``base -> <side>_arm_mount -> <side>_upper_shoulder -> ... -> <side>_gripper``: every
  Baxter link from the exact FK (``robot.baxter_kinematics``) of the robot's joint
  angles; ``<side>_gripper -> box``: the workpiece.

Topics: ``/tf`` (FrameTransforms), ``/scene/skeleton``, ``/scene/workpiece``,
``/scene/robot``, ``/scene/window`` (SceneUpdate), ``/robot/screen`` (CompressedImage,
the 1024x600 head-screen card, when it changes), ``/log`` (Log: decisions, refusals,
faults) and ``/scores`` (flat JSON numbers for the plot panel).
"""

from __future__ import annotations

import atexit
import io
import json
import math
import queue
import threading
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from foxglove import messages as fm

from ..ergonomics.bodyframe import body_frame
from ..ergonomics.calibration import PersonCalibration
from ..ergonomics.skeleton import JOINT_INDEX, JOINTS, Skeleton
from ..pipeline import Step
from ..robot.baxter_kinematics import ArmKinematics
from ..robot.baxter_robot import DEFAULT_T_BASE_BODY
from ..robot.screen import (
    DEFAULT_TRIGGER_SCORE,
    check_score,
    colour_rgb,
    render_score_card,
)
from ..robot.transforms import invert, make_transform, quaternion_from_matrix
from ..stream.types import GloveSample

FloatArray = npt.NDArray[np.float64]

T_TF = "/tf"
T_SCENE_SKELETON = "/scene/skeleton"
T_SCENE_WORKPIECE = "/scene/workpiece"
T_SCENE_ROBOT = "/scene/robot"
T_SCENE_WINDOW = "/scene/window"
T_SCREEN = "/robot/screen"
T_LOG = "/log"
T_SCORES = "/scores"
FOXGLOVE_TOPICS = (T_TF, T_SCENE_SKELETON, T_SCENE_WORKPIECE, T_SCENE_ROBOT,
                   T_SCENE_WINDOW, T_SCREEN, T_LOG, T_SCORES)
# The foxglove.messages type of each topic (None: plain JSON, SCORES_SCHEMA)
FOXGLOVE_TYPES: dict[str, Any] = {
    T_TF: fm.FrameTransforms, T_SCENE_SKELETON: fm.SceneUpdate,
    T_SCENE_WORKPIECE: fm.SceneUpdate, T_SCENE_ROBOT: fm.SceneUpdate,
    T_SCENE_WINDOW: fm.SceneUpdate, T_SCREEN: fm.CompressedImage, T_LOG: fm.Log,
    T_SCORES: None}

# URDF link names of baxter_description: the link each joint moves, in chain order.
LINK_NAMES = ("upper_shoulder", "lower_shoulder", "upper_elbow", "lower_elbow",
              "upper_forearm", "lower_forearm", "wrist")
BONES = (("head", "neck"), ("neck", "torso"), ("torso", "pelvis"),
         ("neck", "left_shoulder"), ("neck", "right_shoulder"),
         ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
         ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"),
         ("pelvis", "left_hip"), ("pelvis", "right_hip"), ("left_hip", "left_knee"),
         ("right_hip", "right_knee"), ("left_knee", "left_ankle"),
         ("right_knee", "right_ankle"))

SCORES_SCHEMA: dict[str, Any] = {
    "type": "object", "title": "ergoglove.Scores: the RULA scores as plain numbers",
    "properties": {k: {"type": ["number", "null"]} for k in (
        "t", "grand_score", "action_level", "arm_wrist_score", "upper_arm", "lower_arm",
        "wrist", "wrist_twist", "valid")},
}

FOREARM_IMU_AT = 0.75  # of the way from the elbow to the wrist: where a forearm strap sits
HAND_IMU_BEYOND_WRIST = 0.08  # m, the back of the hand
ROBOT_PERIOD_S = 0.05  # robot frames and scene at most 20 Hz of session time
GLOVE_PERIOD_S = 0.02  # IMU frames at most 50 Hz
CARD_PERIOD_S = 0.2  # the card is re-encoded at most 5 times a second
STATIC_PERIOD_S = 1.0  # static scenes repeated so a seek in Foxglove finds them
LINK_RADIUS_M = 0.06  # Baxter's arm links are ~12 cm across (baxter_description meshes)
_GREY = (0.6, 0.6, 0.6)

Out = list[tuple[str, float, Any]]  # (topic, session time, foxglove message or dict)


def step_colour(score: int) -> tuple[float, float, float]:
    """A RULA step score as a colour: 0 (not scored) grey, then the card's colours
    1 green, 2 yellow, 3 orange, 4+ red."""
    if score <= 0:
        return _GREY
    r, g, b = colour_rgb(min(int(score), 4))
    return r / 255.0, g / 255.0, b / 255.0


def _colour(rgb: tuple[float, float, float], a: float = 1.0) -> fm.Color:
    return fm.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _vec(v: Any) -> fm.Vector3:
    return fm.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _pt(v: Any) -> fm.Point3:
    return fm.Point3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat_xyzw(q: Any) -> fm.Quaternion:
    return fm.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _pose(t: FloatArray) -> fm.Pose:
    return fm.Pose(position=_vec(t[:3, 3]),
                   orientation=_quat_xyzw(quaternion_from_matrix(t[:3, :3])))


def _rot_wxyz(q: Any) -> FloatArray:
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def frame_transform(stamp: fm.Timestamp, parent: str, child: str,
                    t: FloatArray) -> fm.FrameTransform:
    """``t`` maps ``child`` coordinates into ``parent`` (the ``T_parent_child`` of
    ``robot.transforms``), as Foxglove's FrameTransform means it."""
    return fm.FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                             translation=_vec(t[:3, 3]),
                             rotation=_quat_xyzw(quaternion_from_matrix(t[:3, :3])))


def camera_in_body(sk: Skeleton, arm: str) -> FloatArray | None:
    """``T_body_camera`` from the scorer's body frame, or None if the trunk is not seen."""
    bf = body_frame(sk, arm)  # type: ignore[arg-type]
    if not (np.all(np.isfinite(bf.axes)) and np.all(np.isfinite(bf.origin))):
        return None
    return invert(make_transform(bf.axes.T, bf.origin))  # axes rows: body x,y,z in camera


def forearm_imu_in_camera(sk: Skeleton, arm: str) -> FloatArray | None:
    """Where the forearm IMU sits on the skeleton (see the module doc), or None."""
    e, w = sk.joint(f"{arm}_elbow"), sk.joint(f"{arm}_wrist")
    up = sk.joint("neck") - sk.joint("torso")
    x = w - e
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(up))) or np.linalg.norm(x) < 1e-6:
        return None
    x = x / np.linalg.norm(x)
    z = up - (up @ x) * x
    if np.linalg.norm(z) < 1e-6:  # forearm along the trunk: any perpendicular will do
        z = np.cross(x, [1.0, 0.0, 0.0]) if abs(x[0]) < 0.9 else np.cross(x, [0.0, 1.0, 0.0])
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    return make_transform(np.column_stack([x, y, z]), e + FOREARM_IMU_AT * (w - e))


def hand_imu_in_forearm_imu(q_hand: Any, q_forearm: Any, forearm_imu_to_wrist: float
                            ) -> FloatArray:
    """The measured relative rotation of the two IMUs, beyond the wrist along the forearm."""
    r = _rot_wxyz(q_forearm).T @ _rot_wxyz(q_hand)
    return make_transform(r, (forearm_imu_to_wrist + HAND_IMU_BEYOND_WRIST, 0.0, 0.0))


def baxter_link_transforms(side: str, q: Any) -> list[tuple[str, str, FloatArray]]:
    """(parent, child, T_parent_child) for every link of one arm, from the exact FK."""
    kin = ArmKinematics(side)  # type: ignore[arg-type]
    frames = kin.joint_frames(q)
    out = [("base", f"{side}_arm_mount", kin.T_base_mount)]
    prev, t_prev = f"{side}_arm_mount", kin.T_base_mount
    for name, t in zip(LINK_NAMES, frames[:-1], strict=True):
        child = f"{side}_{name}"
        out.append((prev, child, invert(t_prev) @ t))
        prev, t_prev = child, t
    out.append((prev, f"{side}_gripper", invert(t_prev) @ frames[-1]))
    return out


def _cylinder_between(p0: FloatArray, p1: FloatArray, radius: float,
                      colour: fm.Color) -> fm.CylinderPrimitive | None:
    d = p1 - p0
    n = float(np.linalg.norm(d))
    if n < 1e-4:
        return None
    z = d / n
    x = np.cross(z, [0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    pose = make_transform(np.column_stack([x, np.cross(z, x), z]), (p0 + p1) / 2.0)
    return fm.CylinderPrimitive(pose=_pose(pose), size=fm.Vector3(x=2 * radius, y=2 * radius, z=n),
                                bottom_scale=1.0, top_scale=1.0, color=colour)


def png_bytes(img: npt.NDArray[np.uint8]) -> bytes:
    from matplotlib.image import imsave
    buf = io.BytesIO()
    imsave(buf, img, format="png")
    return buf.getvalue()


class FoxgloveView:
    """Session calls in, ``(topic, t, message)`` out (``t`` on the session clock).

    ``to_ns``: session time -> Unix nanoseconds (the MCAP log time). ``robot``: a
    ``BaxterRobot`` (anything with ``holding_side``, ``limb.q``, ``idle_limb.q``,
    ``workpiece`` and ``T_base_body``) whose state is read on each step; None: no robot
    or box is drawn.
    """

    def __init__(self, calibration: PersonCalibration, to_ns: Callable[[float], int], *,
                 robot: Any = None, threshold: int = DEFAULT_TRIGGER_SCORE) -> None:
        self.calibration = calibration
        # the card agrees with the assistant's trigger score (robot/screen.py)
        self.threshold = check_score(threshold, "threshold")
        self.arm = calibration.arm
        self.to_ns = to_ns
        self.robot_model = robot
        self.T_base_body = (np.asarray(robot.T_base_body, float) if robot is not None
                            else DEFAULT_T_BASE_BODY.copy())
        self._skeleton: Skeleton | None = None
        self._skeleton_drawn = True
        self._forearm: FloatArray | None = None  # T_camera_forearmimu
        self._forearm_to_wrist = 0.0
        self._scores: Mapping[str, int] = {}
        self._last_glove_t = -math.inf
        self._last_robot_t = -math.inf
        self._last_static_t = -math.inf
        self._last_card_t = -math.inf
        self._card_key: Any = object()  # the score the last card showed
        self._valid: bool | None = None
        self._said_no_robot = False

    def stamp(self, t: float) -> fm.Timestamp:
        ns = self.to_ns(t)
        return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    def log(self, t: float, level: fm.LogLevel, text: str, name: str = "ergoglove"
            ) -> tuple[str, float, fm.Log]:
        return (T_LOG, t, fm.Log(timestamp=self.stamp(t), level=level, message=text, name=name))

    # ------------------------------------------------------------------ inputs
    def raw(self, t: float, data: bytes, event: str = "data") -> Out:
        if event == "connect":
            return [self.log(t, fm.LogLevel.Info, "glove link connected", "glove")]
        if event == "disconnect":
            return [self.log(t, fm.LogLevel.Error, "glove link lost", "glove")]
        return []

    def sample(self, s: GloveSample, t: float | None) -> Out:
        out: Out = []
        tt = s.host_time if t is None else t
        if s.gap:
            out.append(self.log(tt, fm.LogLevel.Warning,
                                f"glove: {s.gap} sample(s) lost before #{s.index}", "glove"))
        if t is None or not (s.hand.valid and s.forearm.valid) or self._forearm is None:
            return out
        if t - self._last_glove_t < GLOVE_PERIOD_S:
            return out
        self._last_glove_t = t
        st = self.stamp(t)
        hand = hand_imu_in_forearm_imu(s.hand.quat, s.forearm.quat, self._forearm_to_wrist)
        out.append((T_TF, t, fm.FrameTransforms(transforms=[
            frame_transform(st, "camera", "forearm_imu", self._forearm),
            frame_transform(st, "forearm_imu", "hand_imu", hand)])))
        return out

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> Out:
        out: Out = []
        if not self._skeleton_drawn and self._skeleton is not None:
            out.extend(self._draw_skeleton(self._skeleton, scored=False))
        self._skeleton = sk
        self._skeleton_drawn = False
        t = float(sk.timestamp)
        st = self.stamp(t)
        tfs = [frame_transform(st, "base", "body", self.T_base_body)]
        cam = camera_in_body(sk, self.arm)
        if cam is not None:
            tfs.append(frame_transform(st, "body", "camera", cam))
        fa = forearm_imu_in_camera(sk, self.arm)
        if fa is not None:
            self._forearm = fa
            w = sk.joint(f"{self.arm}_wrist")
            self._forearm_to_wrist = float(np.linalg.norm(w - fa[:3, 3]))
        out.append((T_TF, t, fm.FrameTransforms(transforms=tfs)))
        return out

    def step(self, step: Step) -> Out:
        out: Out = []
        f = step.frame
        s = f.scores
        t = step.t
        self._scores = {"upper_arm": s.upper_arm, "lower_arm": s.lower_arm, "wrist": s.wrist}
        if step.kind == "skeleton" and self._skeleton is not None and not self._skeleton_drawn:
            out.extend(self._draw_skeleton(self._skeleton, scored=True))
        valid = f.valid
        out.append((T_SCORES, t, {
            "t": t, "valid": 1 if valid else 0,
            "grand_score": int(s.final) if valid and s.final else None,
            "action_level": int(s.action_level) if valid and s.action_level else None,
            "arm_wrist_score": int(s.posture_a) if valid else None,
            "upper_arm": int(s.upper_arm) or None, "lower_arm": int(s.lower_arm) or None,
            "wrist": int(s.wrist) or None, "wrist_twist": int(s.wrist_twist) or None}))
        if valid != self._valid:
            if not valid:
                from ..ergonomics.scoring import describe
                out.append(self.log(t, fm.LogLevel.Warning, "not scored: "
                                    + ", ".join(describe(int(f.problems))), "scoring"))
            elif self._valid is not None:
                out.append(self.log(t, fm.LogLevel.Info, "scoring again", "scoring"))
            self._valid = valid
        d = step.decision
        if d is not None:
            w = d.why
            r = d.response
            resp = (f"move the box by {[round(v, 3) for v in r.translation_m]} m (body frame)"
                    if r.translation_m is not None else
                    f"rotate the box {r.rotation_deg:.1f} deg about {r.rotation_axis}")
            out.append(self.log(t, fm.LogLevel.Info, f"decision {d.id}: {d.cause.name} - "
                                f"{w.text()}; {resp}", "assistant"))
        out.extend(self._static(t))
        out.extend(self._robot_state(t))
        out.extend(self._card(t, f.arm_score if valid else None))
        return out

    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> Out:
        sim = " (simulated)" if simulated else ""
        if kind == "result" and result is not None:
            accepted = bool(getattr(result, "accepted", True))
            issues = getattr(result, "issues", ()) or getattr(result, "reasons", ())
            text = "; ".join(str(i) for i in issues)
            if accepted:
                return [self.log(t, fm.LogLevel.Info, f"robot accepted decision "
                                 f"{decision_id}{sim}" + (f": {text}" if text else ""), "robot")]
            return [self.log(t, fm.LogLevel.Warning, f"robot refused decision {decision_id}"
                             f"{sim}: {text}", "robot")]
        if kind == "command":
            return [self.log(t, fm.LogLevel.Debug, f"command for decision {decision_id} sent"
                             f"{sim}", "robot")]
        if kind in ("done", "cancel"):
            word = "done" if kind == "done" else "cancelled"
            lvl = fm.LogLevel.Info if kind == "done" else fm.LogLevel.Warning
            return [self.log(t, lvl, f"decision {decision_id} {word}{sim}", "robot")]
        return []

    # ------------------------------------------------------------------ drawing
    def _draw_skeleton(self, sk: Skeleton, scored: bool) -> Out:
        """Joints as spheres and bones as lines in ``camera``; the working arm's upper
        arm, lower arm and wrist coloured by their RULA step scores."""
        t = float(sk.timestamp)
        st = self.stamp(t)
        self._skeleton_drawn = True
        sc = self._scores if scored else {}
        a = self.arm
        joint_colour = {f"{a}_elbow": step_colour(sc.get("upper_arm", 0)),
                        f"{a}_wrist": step_colour(sc.get("wrist", 0))}
        bone_colour = {(f"{a}_shoulder", f"{a}_elbow"): step_colour(sc.get("upper_arm", 0)),
                       (f"{a}_elbow", f"{a}_wrist"): step_colour(sc.get("lower_arm", 0))}
        pos = np.asarray(sk.positions, float)
        spheres = []
        for name in JOINTS:
            p = pos[JOINT_INDEX[name]]
            if not np.all(np.isfinite(p)):
                continue
            spheres.append(fm.SpherePrimitive(
                pose=fm.Pose(position=_vec(p), orientation=fm.Quaternion(x=0, y=0, z=0, w=1)),
                size=fm.Vector3(x=0.05, y=0.05, z=0.05),
                color=_colour(joint_colour.get(name, _GREY))))
        lines = []
        for j0, j1 in BONES:
            p0, p1 = pos[JOINT_INDEX[j0]], pos[JOINT_INDEX[j1]]
            if np.all(np.isfinite(p0)) and np.all(np.isfinite(p1)):
                lines.append(fm.LinePrimitive(
                    type=fm.LinePrimitiveLineType.LineList, thickness=0.025,
                    points=[_pt(p0), _pt(p1)],
                    color=_colour(bone_colour.get((j0, j1), _GREY))))
        ent = fm.SceneEntity(timestamp=st, frame_id="camera", id="skeleton",
                             frame_locked=False, spheres=spheres, lines=lines,
                             metadata=[fm.KeyValuePair(key="joints", value=",".join(
                                 n for n in JOINTS if np.all(np.isfinite(pos[JOINT_INDEX[n]]))))])
        return [(T_SCENE_SKELETON, t, fm.SceneUpdate(entities=[ent]))]

    def _static(self, t: float) -> Out:
        """The ergonomic window, in ``body``: the upper arm's sagittal band (within 20 deg
        of hanging) and the lower arm's (60-100 deg at the elbow) as fans of length a, b."""
        if t - self._last_static_t < STATIC_PERIOD_S:
            return []
        self._last_static_t = t
        st = self.stamp(t)
        a, b = self.calibration.upper_arm_length, self.calibration.lower_arm_length
        green = _colour((0.18, 0.62, 0.27), 0.8)
        up = [np.array([0.0, a * math.sin(math.radians(d)), -a * math.cos(math.radians(d))])
              for d in range(-20, 21, 5)]
        elbow = np.array([0.0, 0.0, -a])
        low = [elbow + b * np.array([0.0, math.sin(math.radians(d)), math.cos(math.radians(d))])
               for d in range(60, 101, 5)]
        lines = [fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineLoop, thickness=0.01,
                                  points=[_pt(np.zeros(3))] + [_pt(p) for p in up], color=green),
                 fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineLoop, thickness=0.01,
                                  points=[_pt(elbow)] + [_pt(p) for p in low], color=green)]
        texts = [fm.TextPrimitive(pose=_pose(make_transform(np.eye(3), elbow + [0, 0.05, 0])),
                                  billboard=True, font_size=0.04, scale_invariant=False,
                                  color=green, text="ergonomic window")]
        ent = fm.SceneEntity(timestamp=st, frame_id="body", id="window", frame_locked=True,
                             lines=lines, texts=texts)
        out: Out = [(T_SCENE_WINDOW, t, fm.SceneUpdate(entities=[ent]))]
        if self.robot_model is None and not self._said_no_robot:
            self._said_no_robot = True
            out.append(self.log(t, fm.LogLevel.Info, "no robot attached: the robot and the "
                                "workpiece are not drawn", "robot"))
        elif self.robot_model is not None:
            out.append((T_SCENE_WORKPIECE, t, self._workpiece_scene(st)))
        return out

    def _workpiece_scene(self, st: fm.Timestamp) -> fm.SceneUpdate:
        wp = self.robot_model.workpiece
        t_box_g = invert(np.asarray(wp.T_gripper_box, float))
        cube = fm.CubePrimitive(pose=_pose(np.eye(4)), size=_vec(wp.size),
                                color=_colour((0.55, 0.40, 0.25), 0.6))
        spheres, texts = [], []
        for name, tg in wp.targets.items():
            p = t_box_g[:3, :3] @ tg.point + t_box_g[:3, 3]
            spheres.append(fm.SpherePrimitive(pose=_pose(make_transform(np.eye(3), p)),
                                              size=fm.Vector3(x=0.03, y=0.03, z=0.03),
                                              color=_colour((0.1, 0.3, 0.9))))
            texts.append(fm.TextPrimitive(pose=_pose(make_transform(np.eye(3), p + [0, 0, 0.03])),
                                          billboard=True, font_size=0.04, color=_colour((1, 1, 1)),
                                          text=name))
        ent = fm.SceneEntity(timestamp=st, frame_id="box", id="workpiece", frame_locked=True,
                             cubes=[cube], spheres=spheres, texts=texts)
        return fm.SceneUpdate(entities=[ent])

    def _robot_state(self, t: float) -> Out:
        r = self.robot_model
        if r is None or t - self._last_robot_t < ROBOT_PERIOD_S:
            return []
        self._last_robot_t = t
        st = self.stamp(t)
        side = r.holding_side
        other = "right" if side == "left" else "left"
        tfs = []
        cylinders = []
        grey = _colour((0.75, 0.1, 0.1), 0.9)
        for s, q in ((side, r.limb.q), (other, r.idle_limb.q)):
            kin = ArmKinematics(s)
            frames = [kin.T_base_mount] + kin.joint_frames(q)
            for p0, p1 in zip(frames[:-1], frames[1:], strict=True):
                c = _cylinder_between(p0[:3, 3], p1[:3, 3], LINK_RADIUS_M, grey)
                if c is not None:
                    cylinders.append(c)
            tfs.extend(frame_transform(st, p, c, m) for p, c, m in baxter_link_transforms(s, q))
        tfs.append(frame_transform(st, f"{side}_gripper", "box",
                                   np.asarray(r.workpiece.T_gripper_box, float)))
        ent = fm.SceneEntity(timestamp=st, frame_id="base", id="baxter", frame_locked=False,
                             cylinders=cylinders)
        return [(T_TF, t, fm.FrameTransforms(transforms=tfs)),
                (T_SCENE_ROBOT, t, fm.SceneUpdate(entities=[ent]))]

    def _card(self, t: float, score: int | None) -> Out:
        """The head-screen card, whenever what it shows changes (checked at most every
        0.2 s of session time). It is the card the loop puts on the robot's screen,
        ``render_score_card`` of the arm/wrist score; rendering takes ~0.1 s, so it
        happens once per score on a worker thread and the card is sent when ready."""
        if t - self._last_card_t < CARD_PERIOD_S or score == self._card_key:
            return []
        png = CARDS.get(score, self.threshold)
        if png is None:
            return []  # rendering: sent on a later step, if the score still holds
        self._card_key = score
        self._last_card_t = t
        return [(T_SCREEN, t, fm.CompressedImage(timestamp=self.stamp(t), frame_id="screen",
                                                 data=png, format="png"))]


class _CardCache:
    """PNG bytes of the head-screen card per arm/wrist score, rendered on one daemon
    thread so that neither the glove reader nor the scorer waits for matplotlib."""

    def __init__(self) -> None:
        # keyed by (score, threshold): the card's colour depends on both
        self._png: dict[tuple[int | None, int], bytes] = {}
        self._asked: set[tuple[int | None, int]] = set()
        self._lock = threading.Lock()
        self._queue: queue.SimpleQueue[tuple[int | None, int] | None] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None

    def get(self, score: int | None, threshold: int = DEFAULT_TRIGGER_SCORE) -> bytes | None:
        key = (score, threshold)
        with self._lock:
            png = self._png.get(key)
            if png is None and key not in self._asked:
                self._asked.add(key)
                self._queue.put(key)
                if self._thread is None:
                    self._thread = threading.Thread(target=self._run, name="card-render",
                                                    daemon=True)
                    self._thread.start()
                    # A daemon thread still inside matplotlib's C code when the
                    # interpreter finalises crashes the process (seen: `record` exiting
                    # with SIGSEGV after its summary): let it finish first.
                    atexit.register(self._stop)
            return png

    def render_now(self, score: int | None, threshold: int = DEFAULT_TRIGGER_SCORE) -> bytes:
        """Render in the caller's thread (tests, and callers that can wait)."""
        png = png_bytes(render_score_card(score, threshold=threshold))
        with self._lock:
            self._png[(score, threshold)] = png
        return png

    def _stop(self) -> None:
        t = self._thread
        if t is not None and t.is_alive():
            self._queue.put(None)
            t.join(timeout=5.0)

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:  # _stop: the interpreter is exiting
                return
            score, threshold = item
            try:
                self.render_now(score, threshold)
            except Exception:  # noqa: BLE001 - a card that cannot render is not sent
                with self._lock:
                    self._asked.discard((score, threshold))


CARDS = _CardCache()


def layout_json() -> str:
    """The Foxglove layout of ``docs/foxglove-layout.json`` (written by
    ``python -m ergoglove.recording.foxglove_channels``, built with foxglove-sdk's
    ``foxglove.layouts``): the 3D scene in the robot base, the head-screen card, the
    score timeline and the log."""
    import foxglove.layouts as fl

    scene = {t: fl.BaseRendererSceneUpdateTopicSettings(visible=True)
             for t in (T_SCENE_SKELETON, T_SCENE_WORKPIECE, T_SCENE_ROBOT, T_SCENE_WINDOW)}
    three = fl.ThreeDeePanel(title="worker, glove, robot and box", config=fl.ThreeDeeConfig(
        fixed_frame="base", follow_tf="base", topics=dict(scene)))
    card = fl.ImagePanel(title="Baxter head screen", config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic=T_SCREEN)))
    series = [fl.PlotSeries(value=f"{T_SCORES}.grand_score", label="RULA grand score",
                            line_interpolation="step"),
              fl.PlotSeries(value=f"{T_SCORES}.arm_wrist_score", label="arm/wrist score",
                            line_interpolation="step"),
              fl.PlotSeries(value=f"{T_SCORES}.action_level", label="action level",
                            line_interpolation="step")]
    plot = fl.PlotPanel(title="RULA over time", config=fl.PlotConfig(
        paths=series, min_y_value=0, max_y_value=8, show_legend=True))
    log = fl.LogPanel(title="decisions, robot, faults", config=fl.LogConfig(
        topic_to_render=T_LOG, show_name=True))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1.0, content=card), fl.SplitItem(proportion=1.0, content=plot),
        fl.SplitItem(proportion=1.0, content=log)])
    root = fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2.0, content=three), fl.SplitItem(proportion=1.0, content=right)])
    return json.dumps(json.loads(fl.Layout(content=root).to_json()), indent=1) + "\n"


if __name__ == "__main__":
    import sys
    from pathlib import Path
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/foxglove-layout.json")
    out.write_text(layout_json())
    print(f"wrote {out}")
