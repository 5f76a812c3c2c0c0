"""Foxglove's standard channels in a recording: they decode with their own schemas (the
protobuf descriptors foxglove-sdk writes, read back by mcap-protobuf-support), the
skeleton drawn is the skeleton scored, the transform tree puts the hand IMU and the
gripper where the skeleton, the glove and Baxter's FK say, the card is the score's."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rec_synth
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from ergoglove.pipeline import Pipeline
from ergoglove.recording import RecordingWriter, Session
from ergoglove.recording.foxglove_channels import (
    CARDS,
    FOXGLOVE_TOPICS,
    T_LOG,
    T_SCENE_ROBOT,
    T_SCENE_SKELETON,
    T_SCENE_WINDOW,
    T_SCENE_WORKPIECE,
    T_SCORES,
    T_SCREEN,
    T_TF,
    step_colour,
)
from ergoglove.robot import DEFAULT_T_BASE_BODY
from ergoglove.robot.baxter_kinematics import ArmKinematics
from ergoglove.robot.screen import ACTION_LEVEL_COLOURS, NO_DATA_COLOUR, action_level_for_score
from ergoglove.robot.workpiece import study_box

HOLD_Q = np.array([-0.3, -0.4, 0.1, 1.3, -0.1, 0.7, 0.2])


def robot_q(t: float) -> np.ndarray:
    """The fake robot's holding arm: a slow wave on every joint (within the limits)."""
    return HOLD_Q + 0.2 * np.sin(0.7 * t + np.arange(7))


class _Limb:
    """A limb whose every read of ``q`` is logged, so the test knows which angles each
    published transform came from."""

    def __init__(self, q: np.ndarray, log: list[np.ndarray] | None = None) -> None:
        self._q = q
        self.log = log

    @property
    def q(self) -> np.ndarray:
        if self.log is not None:
            self.log.append(self._q.copy())
        return self._q


class FakeRobot:
    """What FoxgloveView reads of a robot, with joint angles that follow ``robot_q``."""

    def __init__(self) -> None:
        self.holding_side = "left"
        self.T_base_body = DEFAULT_T_BASE_BODY.copy()
        self.reads: list[np.ndarray] = []
        self.limb = _Limb(robot_q(0.0), self.reads)
        self.idle_limb = _Limb(np.zeros(7))
        self.workpiece = study_box(ArmKinematics("left").fk(HOLD_Q))

    def at(self, t: float) -> None:
        self.limb._q = robot_q(t)


ROBOT = FakeRobot()


@pytest.fixture(scope="module")
def fox_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    for score in (None, *range(1, 10)):
        CARDS.render_now(score)  # the cards are ready: which ones are sent is determined
    path = tmp_path_factory.mktemp("fox") / "fox.mcap"
    info = rec_synth.session_info()
    robot = ROBOT
    w = RecordingWriter(path, info, robot=robot)
    session = Session(Pipeline.from_config(info.calibration, info.config), w,
                      robot_done_after=0.7)
    session.connect(999.9)
    for kind, t, x in rec_synth.events(7.0):
        robot.at(t)
        if kind == "raw":
            session.raw(t, x)
        else:
            session.skeleton(x)
    w.close()
    return path


class JsonDecoders(McapDecoderFactory):
    def decoder_for(self, message_encoding: str, schema: Any) -> Any:
        return json.loads if message_encoding == "json" else None


def read_all(path: Path) -> list[tuple[str, int, Any]]:
    """(topic, log time, decoded message) in file order, each by its channel's encoding."""
    out: list[tuple[str, int, Any]] = []
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory(), JsonDecoders()])
        for schema, channel, message, decoded in r.iter_decoded_messages(
                topics=list(FOXGLOVE_TOPICS)):
            if channel.message_encoding == "protobuf":
                assert schema is not None and schema.name.startswith("foxglove.")
            out.append((channel.topic, message.log_time, decoded))
    with open(path, "rb") as f:  # the exact channels, plain JSON
        for _s, channel, message in make_reader(f).iter_messages(
                topics=["/skeleton", "/rula", "/glove/samples", "/assistant/decisions"]):
            out.append((channel.topic, message.log_time, json.loads(message.data)))
    return out


@pytest.fixture(scope="module")
def messages(fox_recording: Path) -> list[tuple[str, int, Any]]:
    return read_all(fox_recording)


def by_topic(msgs: list[tuple[str, int, Any]], topic: str) -> list[tuple[int, Any]]:
    return [(ns, m) for tp, ns, m in msgs if tp == topic]


def test_every_foxglove_channel_decodes_with_its_standard_schema(
        fox_recording: Path, messages: list[tuple[str, int, Any]]) -> None:
    with open(fox_recording, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    names = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert names[T_TF] == "foxglove.FrameTransforms"
    for t in (T_SCENE_SKELETON, T_SCENE_WORKPIECE, T_SCENE_ROBOT, T_SCENE_WINDOW):
        assert names[t] == "foxglove.SceneUpdate"
    assert names[T_SCREEN] == "foxglove.CompressedImage"
    assert names[T_LOG] == "foxglove.Log"
    for topic in FOXGLOVE_TOPICS:
        assert by_topic(messages, topic), f"nothing on {topic}"
    scores = [m for _, m in by_topic(messages, T_SCORES)]
    assert {s["grand_score"] for s in scores if s["valid"]} >= {3}
    assert all(isinstance(s["arm_wrist_score"], int) for s in scores if s["valid"])


def test_skeleton_in_the_scene_is_the_scored_skeleton(
        messages: list[tuple[str, int, Any]]) -> None:
    skel = {ns: m for ns, m in by_topic(messages, "/skeleton")}
    scene = by_topic(messages, T_SCENE_SKELETON)
    rula = {ns: m for ns, m in by_topic(messages, "/rula") if m["kind"] == "skeleton"}
    assert len(scene) == len(skel) > 100
    coloured = 0
    for ns, upd in scene:
        (ent,) = upd.entities
        assert ent.frame_id == "camera"
        joints = {k: v for k, v in skel[ns]["joints"].items() if v is not None}
        drawn = [(s.pose.position.x, s.pose.position.y, s.pose.position.z)
                 for s in ent.spheres]
        np.testing.assert_allclose(drawn, list(joints.values()), atol=1e-12)
        names = dict((kv.key, kv.value) for kv in ent.metadata)["joints"].split(",")
        assert names == list(joints)
        if ns in rula:  # the elbow is coloured by the upper-arm step of this frame
            up = rula[ns]["scores"]["upper_arm"]
            elbow = ent.spheres[names.index("right_elbow")].color
            np.testing.assert_allclose((elbow.r, elbow.g, elbow.b), step_colour(up))
            coloured += 1
    assert coloured > 100


Tree = dict[str, tuple[str, np.ndarray]]


def _tf_tree(messages: list[tuple[str, int, Any]]) -> list[tuple[int, Tree]]:
    """The tree after each /tf message: child -> (parent, T_parent_child)."""
    tree: dict[str, tuple[str, np.ndarray]] = {}
    out = []
    for ns, m in by_topic(messages, T_TF):
        for tf in m.transforms:
            t = np.eye(4)
            q = tf.rotation
            t[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
            t[:3, 3] = (tf.translation.x, tf.translation.y, tf.translation.z)
            tree[tf.child_frame_id] = (tf.parent_frame_id, t)
        out.append((ns, dict(tree)))
    return out


def _in_base(tree: dict[str, tuple[str, np.ndarray]], frame: str) -> np.ndarray:
    t = np.eye(4)
    while frame != "base":
        parent, m = tree[frame]
        t = m @ t
        frame = parent
    return t


def test_hand_imu_chains_to_the_robot_base(messages: list[tuple[str, int, Any]]) -> None:
    """hand_imu -> forearm_imu -> camera -> body -> base: the hand IMU sits 8 cm past the
    skeleton's wrist, in the robot base by the configured T_base_body, rotated from the
    forearm IMU by the glove's relative quaternion."""
    skel = sorted(by_topic(messages, "/skeleton"), key=lambda x: x[0])
    samples = {ns: m for ns, m in by_topic(messages, "/glove/samples")}
    checked = 0
    for ns, tree in _tf_tree(messages)[::25]:
        if "hand_imu" not in tree or ns not in samples:
            continue
        sk = [m for t, m in skel if t <= ns][-1]["joints"]
        j = {k: np.array(v) for k, v in sk.items() if v is not None}
        z = j["neck"] - j["torso"]
        z /= np.linalg.norm(z)
        x = j["right_shoulder"] - j["left_shoulder"]
        x -= (x @ z) * z
        x /= np.linalg.norm(x)
        axes = np.stack([x, np.cross(z, x), z])
        fwd = (j["right_wrist"] - j["right_elbow"]) / np.linalg.norm(
            j["right_wrist"] - j["right_elbow"])
        hand_body = axes @ (j["right_wrist"] + 0.08 * fwd - j["right_shoulder"])
        expect = DEFAULT_T_BASE_BODY[:3, :3] @ hand_body + DEFAULT_T_BASE_BODY[:3, 3]
        t_hand = _in_base(tree, "hand_imu")
        np.testing.assert_allclose(t_hand[:3, 3], expect, atol=1e-9)
        s = samples[ns]
        qh, qf = (np.array(s[k]["quat"]) for k in ("hand", "forearm"))
        rel = (Rotation.from_quat(np.roll(qf, -1)).inv()
               * Rotation.from_quat(np.roll(qh, -1))).as_matrix()
        t_fore = _in_base(tree, "forearm_imu")
        np.testing.assert_allclose(t_fore[:3, :3].T @ t_hand[:3, :3], rel, atol=1e-9)
        checked += 1
    assert checked > 10


def test_baxter_links_chain_to_the_fk(messages: list[tuple[str, int, Any]]) -> None:
    """Composing every published link transform from the gripper down to the base gives
    ArmKinematics.fk of the joint angles the robot had at that instant."""
    kin = ArmKinematics("left")
    wp = study_box(kin.fk(HOLD_Q))
    trees = [tree for _, tree in _tf_tree(messages)]
    with_gripper = [tree for (_, m), tree in zip(by_topic(messages, T_TF), trees, strict=True)
                    if any(tf.child_frame_id == "left_gripper" for tf in m.transforms)]
    assert len(with_gripper) == len(ROBOT.reads) > 50
    for tree, q in zip(with_gripper, ROBOT.reads, strict=True):
        np.testing.assert_allclose(_in_base(tree, "left_gripper"), kin.fk(q), atol=1e-9)
        np.testing.assert_allclose(_in_base(tree, "box"), wp.box_pose(kin.fk(q)), atol=1e-9)


def test_card_is_the_arm_score_at_1024x600(messages: list[tuple[str, int, Any]]) -> None:
    from matplotlib.image import imread
    scores = by_topic(messages, T_SCORES)
    cards = by_topic(messages, T_SCREEN)
    assert len(cards) >= 3
    for ns, img in cards:
        assert img.format == "png"
        px = imread(io.BytesIO(img.data))
        assert px.shape[:2] == (600, 1024)
        s = [m for t, m in scores if t <= ns][-1]
        score = s["arm_wrist_score"]
        if score is None:
            want = NO_DATA_COLOUR
        else:
            # the card agrees with the assistant's trigger score (default 2, issue 17):
            # a score at the threshold is never green "acceptable"
            want = ACTION_LEVEL_COLOURS[action_level_for_score(score, 2)]
            assert score < 2 or want != ACTION_LEVEL_COLOURS[1]
        rgb = tuple(int(round(v * 255)) for v in px[5, 5, :3])
        assert rgb == tuple(int(want[i:i + 2], 16) for i in (1, 3, 5)), (score, rgb)


def test_each_decision_is_a_log_message(messages: list[tuple[str, int, Any]]) -> None:
    decisions = by_topic(messages, "/assistant/decisions")
    logs = [m.message for _, m in by_topic(messages, T_LOG)]
    assert len(decisions) >= 2
    for _, d in decisions:
        assert sum(1 for x in logs if x.startswith(f"decision {d['id']}: {d['cause']}")) == 1
    assert any("sample(s) lost" in x for x in logs)
    assert math.isfinite(len(logs))


def test_layout_file_is_the_generated_one_and_names_our_topics() -> None:
    from ergoglove.recording.foxglove_channels import layout_json
    doc = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"
    assert doc.read_text() == layout_json(), "regenerate: python -m " \
        "ergoglove.recording.foxglove_channels docs/foxglove-layout.json"
    text = json.dumps(json.loads(doc.read_text()))
    for topic in (T_SCENE_SKELETON, T_SCENE_ROBOT, T_SCREEN, T_LOG, f"{T_SCORES}.grand_score"):
        assert f'"{topic}' in text
