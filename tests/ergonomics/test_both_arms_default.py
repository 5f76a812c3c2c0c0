"""Both arms scored in every frame by default (issue 12, point 3's remaining gap), on a
recorded Azure Kinect bag (ROS 1 MarkerArray written with rosbags, as the driver
publishes it) and on the simulated worker: both arms' scores in frames and recordings,
each equal to an independent scorer of that arm alone, and the assistant acting on the
working arm only."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import synth

from ergoglove.ergonomics.arms import BothArmsScorer, other_arm_calibration
from ergoglove.ergonomics.scoring import StreamScorer
from ergoglove.pipeline import Pipeline, PipelineConfig
from ergoglove.recording import RecordingWriter, Session, SessionInfo, replay
from ergoglove.recording.reader import Recording
from ergoglove.recording.schema import T_DECISIONS, T_RULA

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "skeleton_sources"))
from test_skeleton_rosbag import Bag, marker_array  # noqa: E402

# Our joints -> the Azure Kinect body-tracking SDK's (k4abt_joint_id_t) names.
AZURE = {"pelvis": "PELVIS", "torso": "SPINE_NAVEL", "neck": "NECK", "head": "HEAD",
         "nose": "NOSE", "left_ear": "EAR_LEFT", "right_ear": "EAR_RIGHT",
         "left_clavicle": "CLAVICLE_LEFT", "right_clavicle": "CLAVICLE_RIGHT",
         **{f"{s}_{j}": f"{J}_{S}" for s, S in (("left", "LEFT"), ("right", "RIGHT"))
            for j, J in (("shoulder", "SHOULDER"), ("elbow", "ELBOW"), ("wrist", "WRIST"),
                         ("hip", "HIP"), ("knee", "KNEE"), ("ankle", "ANKLE"),
                         ("toe", "FOOT"))}}
# World (x the person's right, y anterior, z up) -> the depth camera's frame (x right
# as the camera sees it, y down, z forward), the camera 2.5 m in front at 1.4 m.
R_CAM = np.array([[-1.0, 0, 0], [0, 0, -1], [0, -1, 0]])
C_CAM = np.array([0.0, 2.5, 1.4])
HZ = 15.0  # the driver's body-tracking rate


def _pose(t: float) -> dict[str, float]:
    """The right arm (the glove's) raised 60 deg forward and still; the left arm
    working out to the side, abduction swinging 40..60 deg."""
    return {"flexion": 60.0, "elbow": 90.0, "other_elbow": 10.0,
            "other_abduction": 50.0 + 10.0 * math.sin(2 * math.pi * 0.5 * t)}


def _azure_bag(path: Path, duration_s: float) -> None:
    bag = Bag(path, 1)
    for i in range(int(duration_s * HZ)):
        t = 1.0 + i / HZ
        pts = synth.body_points(arm="right", **_pose(t - 1.0))  # type: ignore[arg-type]
        joints = {AZURE[k]: [float(v) for v in R_CAM @ (p - C_CAM)]
                  for k, p in pts.items() if k in AZURE}
        bag.write("/body_tracking_data", "visualization_msgs/msg/MarkerArray",
                  marker_array(bag.ts, t, {0: joints}), t)
    bag.close()


def _nominal(arm: str = "right"):  # type: ignore[no-untyped-def]
    from ergoglove.cli.record import nominal_calibration
    return nominal_calibration(arm)


def _record(cal, inputs, path: Path, config: PipelineConfig):  # type: ignore[no-untyped-def]
    info = SessionInfo(cal, config, calibration_source="synthetic", glove_port="none",
                       skeleton_source="test", clock_mono=0.0, clock_wall=1.7e9,
                       notes={"robot_done_after": 0.5})
    w = RecordingWriter(path, info, foxglove=False, fsync=False)
    session = Session(Pipeline.from_config(cal, info.config), w, robot_done_after=0.5)
    steps = []
    for e in inputs:
        if e[0] == "skeleton":
            steps.append(session.skeleton(e[2]))
        else:
            steps.append(session.glove(e[1], e[2], e[3]))
    w.close()
    return steps


@pytest.fixture(scope="module")
def azure(tmp_path_factory):  # type: ignore[no-untyped-def]
    """The bag, its frames as the rosbag source gives them, and their recording with
    the default pipeline (no --arm, no glove, no calibration: what `record` does)."""
    from ergoglove.skeleton_sources import open_source
    d = tmp_path_factory.mktemp("azure")
    bag = d / "azure.bag"
    _azure_bag(bag, 6.0)
    frames = list(open_source(f"rosbag:{bag}"))
    rec = d / "azure.mcap"
    cal = _nominal()
    steps = _record(cal, [("skeleton", sk.timestamp, sk) for sk in frames], rec,
                    PipelineConfig())
    return frames, rec, steps, cal


def test_azure_bag_both_arms_in_frames_and_recording(azure) -> None:  # type: ignore[no-untyped-def]
    frames, rec, steps, cal = azure
    assert len(frames) == 90 and all(s is not None and s.both is not None for s in steps)
    rula = [m.data for m in Recording(rec, validate=True).messages([T_RULA])]
    assert len(rula) == len(frames)
    assert Recording(rec).require_session()["config"]["arm"] == "auto"
    # Each arm's recorded scores equal a scorer of that arm alone on the same frames
    # (its own filter and trunk: the shared ones of BothArmsScorer change nothing).
    alone = {"right": StreamScorer(cal), "left": StreamScorer(other_arm_calibration(cal))}
    for sk, step, r in zip(frames, steps, rula, strict=True):
        for arm, sc in alone.items():
            f = sc.push_skeleton(sk)
            got = step.both.right if arm == "right" else step.both.left
            assert got.scores == f.scores and dict(got.angles) == dict(f.angles)
            assert int(got.problems) == int(f.problems)
            assert r["arms"][arm]["scores"] == {k: getattr(f.scores, k)
                                                for k in r["arms"][arm]["scores"]}
    # And they are the postures of the bag: the right arm raised 60 deg forward (step
    # 1 = 3, not abducted), the left abducted 40..60 deg (band 1, +1 abducted = 2) with
    # its elbow near straight (band 2) and the wrist out beyond the shoulder (+1: 3);
    # both wrists unknown (no glove).
    late = rula[len(rula) // 2:]  # after the filter and the segment lengths settled
    for r in late:
        right, left = r["arms"]["right"]["scores"], r["arms"]["left"]["scores"]
        assert right["upper_arm"] == 3 and not right["abducted"]
        assert left["upper_arm"] == 2 and left["abducted"]
        assert left["lower_arm"] == 3 and left["lower_arm_out_of_plane"]
        assert right["lower_arm"] == 1  # elbow at 90 deg, the wrist in front
        assert not right["wrist_known"] and not left["wrist_known"]
        assert right["shoulder_raise_known"] and left["shoulder_raise_known"]  # clavicles
        assert r["arms"]["left"]["valid"] is False and r["arms"]["left"]["arm_score"] > 0
    res = replay(rec)
    assert res.exact, res.first_mismatches
    assert res.compared[T_RULA] == len(rula)


def test_azure_bag_assistant_acts_on_the_working_arm_only(azure) -> None:  # type: ignore[no-untyped-def]
    """No glove: the working arm is the more active one, the left (working out to the
    side); the right is raised 60 deg all along (cause 1 on that arm), yet every
    decision is the left arm's, and cause 2 moves towards the midline (+x for it)."""
    _, rec, steps, _ = azure
    rula = [m.data for m in Recording(rec).messages([T_RULA])]
    assert rula[-1]["arm"] == "left" and rula[-1]["working_reason"] == "more active"
    assert sum(r["arm"] == "left" for r in rula) >= len(rula) - 2
    decisions = [m.data for m in Recording(rec).messages([T_DECISIONS])]
    assert decisions and {d["arm"] for d in decisions} == {"left"}
    coronal = [d for d in decisions if d["cause"] == "UPPER_ARM_CORONAL"]
    assert coronal and all(d["response"]["translation_m"][0] > 0 for d in coronal)
    # the right arm was out of the window on every frame: it would have been answered
    right = [s.both.right for s in steps]
    assert all(f.scores.upper_arm == 3 for f in right[len(right) // 2:])


def test_azure_bag_one_arm_config_scores_the_glove_arm_alone(azure, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The study's choice (arm=None): the calibration's arm alone, its frames the same
    as the right arm's of the default, and its decisions the right arm's."""
    frames, _, steps, cal = azure
    one = _record(cal, [("skeleton", sk.timestamp, sk) for sk in frames],
                  tmp_path / "one.mcap", PipelineConfig(arm=None))
    assert all(s.both is None for s in one)
    assert [s.frame.scores for s in one] == [s.both.right.scores for s in steps]
    decisions = [m.data for m in Recording(tmp_path / "one.mcap").messages([T_DECISIONS])]
    assert decisions and {d["arm"] for d in decisions} == {"right"}


@pytest.fixture(scope="module")
def worker():  # type: ignore[no-untyped-def]
    return synth.calibrate("right", seed=3)


def _worker_events(glove, pose, duration: float = 4.0):  # type: ignore[no-untyped-def]
    return synth.worker_events(glove, "right", lambda t: (pose(t), {}), duration)


def test_simulated_worker_both_arms_with_the_glove(worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Glove on the right (fresh): the right arm fully scored, the left from the camera
    alone, both in every /rula message, each equal to its own scorer's (glove samples
    included: the other arm is aged to the glove's instant); working arm: the glove's."""
    cal, glove = worker
    ev = _worker_events(glove, lambda t: {"flexion": 10.0, "elbow": 80.0,
                                          "other_abduction": 45.0})
    steps = _record(cal, ev, tmp_path / "w.mcap", PipelineConfig())
    rula = [m.data for m in Recording(tmp_path / "w.mcap", validate=True).messages([T_RULA])]
    assert len(rula) == len(ev) == len(steps)
    alone = {"right": StreamScorer(cal), "left": StreamScorer(other_arm_calibration(cal))}
    for e, step in zip(ev, steps, strict=True):
        for arm, sc in alone.items():
            if e[0] == "skeleton":
                f = sc.push_skeleton(e[2])
            elif arm == "right":
                f = sc.push_glove(e[1], e[2], e[3])
            else:
                f = sc._compose(float(e[1]))  # the camera-only arm at the glove's instant
            got = step.both.right if arm == "right" else step.both.left
            assert got.scores == f.scores and int(got.problems) == int(f.problems)
    late = rula[len(rula) // 2:]
    assert {r["arm"] for r in late} == {"right"} and {r["working_reason"] for r in late} \
        == {"glove"}
    for r in late:
        assert r["arms"]["right"]["scores"]["wrist_known"]
        assert not r["arms"]["left"]["scores"]["wrist_known"]
        assert r["arms"]["left"]["scores"]["abducted"]
        assert not r["arms"]["right"]["scores"]["abducted"]
    # the right arm is in the window, the left is not: the assistant (on the right,
    # the working arm) has nothing to do
    assert not list(Recording(tmp_path / "w.mcap").messages([T_DECISIONS]))


def test_simulated_worker_decisions_follow_the_working_arm(worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The glove's arm out of the window (raised 50 deg), the other arm too (abducted):
    with the glove fresh every decision is the right arm's; --arm left: the left's."""
    cal, glove = worker
    ev = _worker_events(glove, lambda t: {"flexion": 50.0, "elbow": 80.0,
                                          "other_abduction": 45.0})
    for arm, want in (("auto", "right"), ("left", "left")):
        path = tmp_path / f"{arm}.mcap"
        _record(cal, ev, path, PipelineConfig(arm=arm))  # type: ignore[arg-type]
        decisions = [m.data for m in Recording(path).messages([T_DECISIONS])]
        assert decisions and {d["arm"] for d in decisions} == {want}, arm
        causes = {d["cause"] for d in decisions}
        assert ("UPPER_ARM_CORONAL" in causes) == (want == "left")


def test_both_arm_scorer_matches_each_arm_alone_on_noisy_frames(worker) -> None:  # type: ignore[no-untyped-def]
    """The shared filter and trunk of BothArmsScorer, against two independent scorers,
    bit for bit, on noisy frames with joints lost (the filter restarts them)."""
    cal, glove = worker
    rng = np.random.default_rng(5)

    def drop(t: float) -> tuple[str, ...]:
        return ("left_wrist", "neck") if 1.0 <= t % 2.0 < 1.2 else ()

    ev = synth.worker_events(glove, "right", lambda t: ({"flexion": 30 * math.sin(t),
                                                        "other_abduction": 20.0}, {}),
                             3.0, noise_m=0.01, rng=rng, drop_at=drop)
    both = BothArmsScorer(cal)
    alone = {"right": StreamScorer(cal), "left": StreamScorer(other_arm_calibration(cal))}
    for e in ev:
        if e[0] != "skeleton":
            continue
        b = both.push_skeleton(e[2])
        for arm, sc in alone.items():
            f = sc.push_skeleton(e[2])
            got = b.right if arm == "right" else b.left
            assert dict(got.angles).keys() == dict(f.angles).keys()
            for k, v in f.angles.items():
                assert got.angles[k] == v or (math.isnan(v) and math.isnan(got.angles[k]))
            assert got.scores == f.scores and int(got.problems) == int(f.problems)
