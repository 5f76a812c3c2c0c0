"""RULA step 1's "shoulder raised" +1 from each tracker's own landmarks (issue 12):
Azure Kinect's clavicles, Kinect v2's SpineShoulder and OpenNI's neck (both on the
shoulder line); MediaPipe has no such landmark: not scored, and said so."""

from __future__ import annotations

import numpy as np
import pytest
import synth
from test_sources import AZURE, KINECT_V2, MEDIAPIPE, _to

from ergoglove.ergonomics import sources
from ergoglove.ergonomics.angles import skeleton_angles
from ergoglove.ergonomics.scoring import ReferenceStreamScorer, StreamScorer
from ergoglove.ergonomics.skeleton import Skeleton
from ergoglove.recording.codec import rula_json

CAM = np.array([0.0, 1.4, 2.5])
AZURE_NECK_ABOVE_M = 0.08  # Azure's NECK joint sits above the shoulder line (issue 12)


def _azure(shrug: float, clavicles: bool = True) -> Skeleton:
    pts = synth.body_points(arm="right", elbow=90.0, shoulder_raise=shrug)
    pts["neck"] = pts["neck"] + [0.0, 0.0, AZURE_NECK_ABOVE_M]
    cam = _to(AZURE, CAM, pts)
    to_joint = sources._AZURE_TO_JOINT
    arr = np.zeros((32, 3))
    conf = np.full(32, 2)
    for i, name in enumerate(sources.AZURE_KINECT_JOINTS):
        j = to_joint.get(name)
        if j is None or (not clavicles and j.endswith("clavicle")):
            conf[i] = 0  # K4ABT_JOINT_CONFIDENCE_NONE
        else:
            arr[i] = 1000.0 * cam[j]
    return sources.from_azure_kinect(arr, confidence=conf)


def _scores(sk: Skeleton):  # type: ignore[no-untyped-def]
    return StreamScorer(_nominal(), smoothing=None).push_skeleton(sk).scores


def _nominal():  # type: ignore[no-untyped-def]
    from ergoglove.cli.record import nominal_calibration
    return nominal_calibration("right")


def test_azure_clavicle_is_the_anchor() -> None:
    rest, shrug = _azure(0.0), _azure(15.0)
    assert rest.has("right_clavicle") and rest.has("left_clavicle")
    assert float(skeleton_angles(rest, "right").shoulder_raise) == pytest.approx(0.0, abs=1e-6)
    assert float(skeleton_angles(shrug, "right").shoulder_raise) == pytest.approx(15.0, abs=1e-6)
    r, s = _scores(rest), _scores(shrug)
    assert r.shoulder_raise_known and s.shoulder_raise_known
    assert not r.shoulder_raised and s.shoulder_raised
    assert s.upper_arm == r.upper_arm + 1  # the worksheet's +1


def test_azure_without_clavicle_is_unknown_not_the_neck() -> None:
    """The neck above the shoulders reads as a strongly lowered shoulder: measured from
    it, a 15 deg shrug would never fire. Without the clavicle the step is unknown."""
    sk = _azure(15.0, clavicles=False)
    assert not sk.has("right_clavicle")
    assert np.isnan(float(skeleton_angles(sk, "right").shoulder_raise))
    s = _scores(sk)
    assert not s.shoulder_raise_known and not s.shoulder_raised
    assert s.upper_arm >= 1  # the rest of step 1 is still scored


def _mediapipe(shrug: float) -> Skeleton:
    pts = _to(MEDIAPIPE, np.array([0.0, 1.0, 0.0]),
              synth.body_points(arm="right", elbow=90.0, shoulder_raise=shrug))
    arr = np.zeros((33, 4))
    arr[:, 3] = 0.99
    for i, name in enumerate(sources.MEDIAPIPE_LANDMARKS):
        j = sources._MEDIAPIPE_DIRECT.get(name)
        if j is not None:
            arr[i, :3] = pts[j]
    return sources.from_mediapipe_world(arr)


def test_mediapipe_has_no_girdle_landmark() -> None:
    sk = _mediapipe(20.0)
    s = _scores(sk)
    assert not s.shoulder_raise_known and not s.shoulder_raised and s.upper_arm >= 1
    js = rula_json(type("S", (), {"frame": StreamScorer(_nominal(), smoothing=None)
                                  .push_skeleton(sk), "kind": "skeleton", "status": ""})())
    assert js["scores"]["shoulder_raise_known"] is False


def test_kinect_v2_spine_shoulder_and_openni_neck() -> None:
    pts = synth.body_points(arm="right", elbow=90.0, shoulder_raise=15.0)
    cam = _to(KINECT_V2, CAM, pts)
    arr = np.array([cam[sources._KINECT_V2_TO_JOINT[n]] if n in sources._KINECT_V2_TO_JOINT
                    else np.zeros(3) for n in sources.KINECT_V2_JOINTS])
    sk = sources.from_kinect_v2(arr)
    assert float(skeleton_angles(sk, "right").shoulder_raise) == pytest.approx(15.0, abs=1e-6)
    assert _scores(sk).shoulder_raised and _scores(sk).shoulder_raise_known


def test_vectorised_and_stream_agree_on_unknown() -> None:
    sk = _azure(15.0, clavicles=False)
    cal = _nominal()
    a = ReferenceStreamScorer(cal, smoothing=None).push_skeleton(sk).scores  # numpy path
    b = StreamScorer(cal, smoothing=None).push_skeleton(sk).scores
    assert a.shoulder_raise_known is b.shoulder_raise_known is False
    assert a.upper_arm == b.upper_arm


def test_monitor_says_shoulder_raise_is_not_measured() -> None:
    from rich.console import Console

    from ergoglove.monitor.state import MonitorState
    from ergoglove.monitor.view import steps_panel
    con = Console(record=True, width=120)
    for sk, shown in ((_mediapipe(0.0), True), (_azure(0.0), False)):
        f = StreamScorer(_nominal(), smoothing=None).push_skeleton(sk)
        con.print(steps_panel(MonitorState(skeleton_source="x", frame=f)))
        assert ("shoulder raised: not measured" in con.export_text()) is shown


def test_calibration_relative_shoulder_raise() -> None:
    """Where there is a calibration, its rest value is removed (the tracker's clavicle
    read 12 deg up at rest: no +1 then, a 15 deg shrug beyond it does fire); without
    one the documented default applies (raised above ``shoulder_raise_deg``, 10 deg)."""
    from dataclasses import replace

    biased_rest, shrug = _azure(12.0), _azure(27.0)
    nominal = _nominal()
    assert StreamScorer(nominal, smoothing=None).push_skeleton(biased_rest).scores \
        .shoulder_raised  # no calibration: 12 deg > 10 deg
    cal = replace(nominal, angle_offsets={"shoulder_raise": 12.0}, source="calibrated")
    rest = StreamScorer(cal, smoothing=None).push_skeleton(biased_rest).scores
    up = StreamScorer(cal, smoothing=None).push_skeleton(shrug).scores
    assert rest.shoulder_raise_known and not rest.shoulder_raised
    assert up.shoulder_raised and up.upper_arm == rest.upper_arm + 1
