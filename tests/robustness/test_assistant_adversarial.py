"""Adversarial inputs through the scoring pipeline and the assistant, and through the
whole closed loop: bad data never becomes a decision, stale data always stops the robot.

1. Pipeline (scorer + assistant) over a synthetic worker whose postures trigger
   decisions, with random windows of corrupted input: NaN joints (infinite ones cannot
   be built: Skeleton refuses them, the sources' adapters turn them into NaN), joints at absurd
   distances (out-of-range angles), zero/NaN/huge quaternions, joints that jump, the
   glove or the camera going silent. Properties, for every decision:
   - a detectably bad input is either refused (counted; the scorer keeps its last good
     sample and the glove-age check covers the hole) or scored as an invalid frame;
   - it comes at least ``transient_s`` after the last invalid frame the assistant saw
     (any bad frame resets it; a decision needs a whole transient of good frames);
   - the glove and skeleton data behind it are fresh (within the scorer's max ages);
   - its response is finite;
   and nothing raises: bad input is counted and refused.
2. ClosedLoop (simulated worker, sensors, Baxter): the glove stalls at a random moment,
   with the camera's frames corrupted or not: once the watchdog's time has passed the
   workpiece never moves again, and no move is accepted on glove data older than the
   scorer's max glove age.

``ERGOGLOVE_SOAK=1``: ten times the examples.
"""

from __future__ import annotations

import functools
import math
import sys
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from robust_tally import LONG, tally

from ergoglove.assistant import AssistantConfig, Cause
from ergoglove.ergonomics.scoring import ScoringConfig
from ergoglove.ergonomics.skeleton import JOINTS, Skeleton
from ergoglove.experiment import SessionSpec, StudyConfig, build_session
from ergoglove.pipeline import Pipeline

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402
import synth  # noqa: E402  (tests/ergonomics, put on the path by rec_synth)

SCALE = 10 if LONG else 1
DURATION = 7.5  # two causes of the cycle: abduction (2-5 s), wrist flexion (5-8 s)
SC = ScoringConfig()
AC = AssistantConfig()


@functools.cache
def clean_inputs() -> list[tuple[str, float, object]]:
    """Time-ordered ("glove", t, (qh, qf)) and ("skeleton", t, Skeleton): the recording
    tests' synthetic worker (five causes in a 12 s cycle), already decoded."""
    _, glove = rec_synth.calibration()
    out: list[tuple[str, float, object]] = []
    for j in range(int(DURATION * 30)):
        ts = j / 30.0 + 0.004
        pose, _ = rec_synth.pose_at(ts)
        out.append(("skeleton", ts, synth.skeleton(timestamp=ts, arm="right", **pose)))
    for i in range(int(DURATION * 100)):
        tg = i / 100.0
        pose, wrist = rec_synth.pose_at(tg)
        qh, qf = glove.for_pose(synth.body_points(arm="right", **pose), "right", **wrist)
        out.append(("glove", tg, (np.asarray(qh, float), np.asarray(qf, float))))
    out.sort(key=lambda e: e[1])
    return out


ARM = [JOINTS.index(n) for n in ("right_shoulder", "right_elbow", "right_wrist")]
KINDS = ["nan_joint", "nan_wrist", "far_joint", "jump", "nan_quat", "zero_quat", "huge_quat",
         "glove_silent", "camera_silent"]
BAD = {"nan_joint", "far_joint", "nan_quat", "zero_quat", "huge_quat"}
window = st.tuples(st.sampled_from(KINDS), st.floats(0.0, DURATION), st.floats(0.02, 2.5))


def corrupt_skeleton(sk: Skeleton, kind: str, k: int) -> Skeleton:
    p = np.array(sk.positions, float)
    j = ARM[k % 3]
    if kind == "nan_joint":
        p[ARM[k % 2]] = np.nan  # shoulder or elbow: nothing can stand in for them
    elif kind == "nan_wrist":
        p[ARM[2]] = np.nan  # the camera lost the hand: the glove and bone model fill in
    elif kind == "far_joint":
        p[j] = p[j] * 1e4  # kilometres away: angles and bone lengths out of any range
    elif kind == "jump":
        p[j] = p[j] + np.array([0.4, -0.3, 0.25])
    return Skeleton(p, timestamp=float(sk.timestamp), camera=sk.camera)


def corrupt_quat(q: np.ndarray, kind: str) -> np.ndarray:
    if kind == "nan_quat":
        return np.full(4, np.nan)
    if kind == "zero_quat":
        return np.zeros(4)
    return q * 1e30  # huge_quat


@settings(max_examples=15 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(window, max_size=5), st.integers(0, 2))
def test_bad_input_never_becomes_a_decision(windows: list, which: int) -> None:
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal)
    bad_times: list[float] = []
    last_glove = last_skel = -math.inf
    decisions = []
    executing_since: float | None = None
    for n, (kind_in, t, x) in enumerate(clean_inputs()):
        active = [k for k, a, d in windows if a <= t < a + d]
        if executing_since is not None and t > executing_since + 0.7:  # the robot finished
            assert pipe.executing is not None
            pipe.robot_done(pipe.executing.id)
            executing_since = None
        if kind_in == "glove":
            if "glove_silent" in active:
                continue
            qh, qf = x  # type: ignore[misc]
            qk = [k for k in active if k.endswith("_quat")]
            if qk:
                if which == 1 or n % 2:
                    qh = corrupt_quat(qh, qk[0])
                else:
                    qf = corrupt_quat(qf, qk[0])
            rejected = pipe.counters.rejected
            step = pipe.push_glove(t, qh, qf)
            if qk:
                # refused outright (counted, the scorer keeps its last good sample: the
                # glove-age check covers the hole) or scored as an invalid frame
                assert step is None and pipe.counters.rejected == rejected + 1 or \
                    step is not None and not step.frame.valid, (qk, step)
                if step is not None:
                    bad_times.append(t)
            if not qk:
                last_glove = t
        else:
            if "camera_silent" in active:
                continue
            sk = x
            jk = [k for k in active if k.endswith(("_joint", "_wrist")) or k == "jump"]
            if jk:
                sk = corrupt_skeleton(x, jk[0], n + which)  # type: ignore[arg-type]
            step = pipe.push_skeleton(sk)
            if jk and jk[0] in BAD and step is not None:
                assert not step.frame.valid, jk
                bad_times.append(t)
            if not jk or jk[0] not in BAD:
                last_skel = t
        if step is not None and step.decision is not None:
            d = step.decision
            decisions.append(d)
            executing_since = t
            before = [b for b in bad_times if b <= d.t]
            assert not before or d.t - before[-1] >= AC.transient_s - 1e-9, \
                (d.t, before[-3:], d.why.text())
            if d.cause in _WRIST_CAUSES:  # causes 1-4 need no glove (issue 12)
                assert d.t - last_glove <= SC.max_glove_age_s + 1e-9, \
                    "wrist decision on stale glove"
            assert d.t - last_skel <= SC.max_skeleton_age_s + 1e-9, "decision on stale camera"
            r = d.response
            for v in (r.translation_m, r.rotation_axis):
                assert v is None or np.all(np.isfinite(v))
            assert r.rotation_deg is None or math.isfinite(r.rotation_deg)
    tally("adversarial: pipeline + assistant", 1, "sessions")
    tally("adversarial: pipeline + assistant (inputs)", len(clean_inputs()), "inputs")
    if not windows:
        assert decisions, "the clean session decides (else the property is vacuous)"


def test_the_clean_session_decides_and_every_kind_of_bad_input_is_refused() -> None:
    """Not vacuous: the worker triggers decisions, and each corruption is caught."""
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal)
    n_dec = 0
    for kind, t, x in clean_inputs():
        step = pipe.push_glove(t, *x) if kind == "glove" else pipe.push_skeleton(x)
        if step is not None and step.decision is not None:
            n_dec += 1
            pipe.robot_done(step.decision.id)
    assert n_dec >= 2
    sk = next(x for k, _, x in clean_inputs() if k == "skeleton")
    q = next(x for k, _, x in clean_inputs() if k == "glove")
    for kind in sorted(BAD):
        p = Pipeline(cal)
        p.push_glove(0.0, *q)
        if kind.endswith("_joint"):
            step = p.push_skeleton(corrupt_skeleton(sk, kind, 1))  # type: ignore[arg-type]
        else:
            p.push_skeleton(sk)  # type: ignore[arg-type]
            step = p.push_glove(0.02, corrupt_quat(q[0], kind), q[1])
        assert step is None or not step.frame.valid, kind


# --------------------------------------------------------------------------- closed loop

_WRIST_CAUSES = (Cause.WRIST_TRANSVERSAL, Cause.WRIST_SAGITTAL)

@functools.cache
def _calibration():  # type: ignore[no-untyped-def]
    loop = build_session(SessionSpec(0, 0, "robot_assisted", 0, 1.79, "male"),
                         StudyConfig(participants=1, trials=1, seed=0))
    return loop.calibrate()


def _corrupt_camera(loop, kind: str, t_from: float) -> None:  # type: ignore[no-untyped-def]
    cam = loop.sensors.camera
    capture = cam.capture

    def bad(times, elbow, wrist):  # type: ignore[no-untyped-def]
        frames = capture(times, elbow, wrist)
        return [corrupt_skeleton(f, kind, i) if float(f.timestamp) >= t_from else f
                for i, f in enumerate(frames)]

    cam.capture = bad


@settings(max_examples=6 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0.3, 4.0), st.sampled_from(["none", "nan_joint", "far_joint", "jump"]),
       st.sampled_from(["3", "1", "5"]))
def test_a_stalled_glove_always_stops_the_robot(stall_after: float, camera: str,
                                                target: str) -> None:
    loop = build_session(SessionSpec(0, 0, "robot_assisted", 0, 1.79, "male"),
                         StudyConfig(participants=1, trials=1, seed=0))
    loop.start_scoring(_calibration())
    loop.set_target(target)
    t_stall = loop.t + stall_after
    loop.sensors.glove.stall(t_stall)
    if camera != "none":
        _corrupt_camera(loop, camera, t_stall)
    quiet = t_stall + loop.config.watchdog_s + 0.1  # watchdog time + one camera frame
    poses = []
    while loop.t < t_stall + 2.5:
        loop.advance(loop.t + 0.1)
        if loop.t >= quiet:
            poses.append(loop.robot.workpiece_pose().T_base_gripper.copy())
    tally("adversarial: closed loop, glove stalls", 1, "sessions")
    assert all(np.array_equal(poses[0], p) for p in poses), "the robot moved on stale data"
    assert not loop.robot.is_moving()
    # data up to max_glove_age old are fresh by design: a move may start just after the
    # stall (the watchdog then stops it), never later
    # (camera causes 1-4 go on without the glove, issue 12; the loop's watchdog still
    # keeps the robot still, checked above)
    late = [r for r in loop.responses
            if r.t_decision > t_stall + SC.max_glove_age_s + 1e-9 and r.accepted
            and r.decision.cause in _WRIST_CAUSES]
    assert not late, [(r.t_decision, r.outcome) for r in late]
    moved_before = [r for r in loop.responses if r.accepted]
    if moved_before and moved_before[-1].t_done is not None and \
            moved_before[-1].t_done > quiet:
        assert moved_before[-1].outcome == "watchdog"  # stopped, not finished
