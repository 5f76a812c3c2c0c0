"""Calibration procedure, stored values, and the per-person JSON file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import synth

from ergoglove.ergonomics.calibration import (
    CalibrationFileError,
    CalibrationProcedure,
    PersonCalibration,
    calibration_path,
)


def test_accepts_and_stores_lengths_offsets_reference() -> None:
    cal, glove = synth.calibrate("right", seed=1)
    assert isinstance(cal, PersonCalibration)
    assert cal.upper_arm_length == pytest.approx(synth.A_LEN, abs=0.005)
    assert cal.lower_arm_length == pytest.approx(synth.B_LEN, abs=0.005)
    assert cal.angle_offsets["elbow_flexion"] == pytest.approx(0.0, abs=1.5)
    assert cal.angle_offsets["upper_arm_flexion"] == pytest.approx(0.0, abs=1.5)
    # The wrist reads 0 in the calibration posture and the ISB angles elsewhere.
    m = cal.wrist_model()
    w = m.angles(*glove.reference_sample(flexion=20.0))
    assert float(w.flexion) == pytest.approx(20.0, abs=0.05)


def test_offsets_absorb_a_systematic_camera_error() -> None:
    rng = np.random.default_rng(2)
    glove = synth.Glove(rng, "right")
    proc = CalibrationProcedure("p02", "right")
    # The camera sees the "90 deg" elbow as 97 deg and the hanging arm 6 deg forward.
    t = synth.feed_stage(proc, glove, "reference", "right", rng,
                         pose={"elbow": 97.0, "flexion": 6.0})
    assert proc.finish_stage().accepted
    synth.feed_stage(proc, glove, "hanging", "right", rng, t0=t + 1)
    assert proc.finish_stage().accepted
    cal = proc.result()
    assert cal.angle_offsets["elbow_flexion"] == pytest.approx(7.0, abs=1.0)
    assert cal.angle_offsets["upper_arm_flexion"] == pytest.approx(6.0, abs=1.0)


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"duration": 1.0}, "window lasts 0.97 s"),
        ({"duration": 0.5}, "too few skeleton frames"),
        ({"pose": {"elbow": 140.0}}, "posture off: elbow_flexion"),
        ({"pose": {"elbow": 90.0, "abduction": 35.0}}, "posture off: upper_arm_abduction"),
        ({"noise_m": 0.05}, "unsteady"),
        ({"drift_m_per_s": 0.1}, "unsteady"),
    ],
)
def test_rejects_with_a_reason(kwargs: dict, reason: str) -> None:
    rng = np.random.default_rng(3)
    glove = synth.Glove(rng, "right")
    proc = CalibrationProcedure("p03", "right")
    synth.feed_stage(proc, glove, "reference", "right", rng, **kwargs)
    res = proc.finish_stage()
    assert not res.accepted
    assert reason in res.reason
    assert proc.stage == "reference"  # can retry
    with pytest.raises(RuntimeError, match="incomplete"):
        proc.result()


def test_rejects_an_unsteady_wrist() -> None:
    rng = np.random.default_rng(4)
    glove = synth.Glove(rng, "right")
    proc = CalibrationProcedure("p04", "right")
    synth.feed_stage(proc, glove, "reference", "right", rng)
    for i in range(100):  # the hand wobbles by 10 deg while the forearm stays
        proc.add_glove(10.0 + i / 100, *glove.reference_sample(flexion=10.0 * (i % 2)))
    res = proc.finish_stage()
    assert not res.accepted and "wrist moved" in res.reason


def test_rejects_a_mirrored_skeleton() -> None:
    rng = np.random.default_rng(5)
    glove = synth.Glove(rng, "right")
    proc = CalibrationProcedure("p05", "right")
    t = synth.feed_stage(proc, glove, "reference", "right", rng)
    assert proc.finish_stage().accepted
    flip = np.diag([-1.0, 1.0, 1.0])  # left-handed camera frame, labels kept
    proc2 = CalibrationProcedure("p05", "right")
    synth.feed_stage(proc2, glove, "reference", "right", rng, rotation=flip, t0=t)
    res = proc2.finish_stage()
    assert not res.accepted and "mirrored" in res.reason


def test_rejects_a_hanging_stage_with_the_elbow_bent() -> None:
    rng = np.random.default_rng(6)
    glove = synth.Glove(rng, "right")
    proc = CalibrationProcedure("p06", "right")
    t = synth.feed_stage(proc, glove, "reference", "right", rng)
    assert proc.finish_stage().accepted
    synth.feed_stage(proc, glove, "hanging", "right", rng, t0=t, pose={"elbow": 60.0})
    res = proc.finish_stage()
    assert not res.accepted and "elbow bent" in res.reason


def test_rejects_when_the_forearm_imu_did_not_turn() -> None:
    rng = np.random.default_rng(7)
    glove = synth.Glove(rng, "right")
    proc = CalibrationProcedure("p07", "right")
    t = synth.feed_stage(proc, glove, "reference", "right", rng)
    assert proc.finish_stage().accepted
    # Skeleton hanging but the glove still reports the reference posture.
    for i in range(75):
        proc.add_skeleton(synth.skeleton(timestamp=t + i / 30, elbow=5.0))
    for i in range(250):
        proc.add_glove(t + i / 100, *glove.reference_sample())
    res = proc.finish_stage()
    assert not res.accepted and "not ~90" in res.reason


def test_save_load_round_trip(tmp_path: Path) -> None:
    cal, _ = synth.calibrate("left", seed=8, person="worker-7")
    path = cal.save(tmp_path)  # type: ignore[attr-defined]
    assert path == calibration_path(tmp_path, "worker-7", "left")
    back = PersonCalibration.load(path)
    assert back == cal
    assert back.wrist_model().arm == "left"


def _good_dict() -> dict:
    cal, _ = synth.calibrate("right", seed=9)
    return cal.to_json_dict()  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.pop("wrist"), "'wrist' is missing"),
        (lambda d: d.update(version=2), "'version'"),
        (lambda d: d.update(arm="both"), "'arm'"),
        (lambda d: d["segment_lengths_m"].update(upper_arm=1.2), "outside"),
        (lambda d: d["segment_lengths_m"].update(lower_arm="0.25"), "finite number"),
        (lambda d: d["angle_offsets_deg"].update(elbow_flexion=80.0), "exceeds"),
        (lambda d: d["angle_offsets_deg"].update(knee=1.0), "not an angle name"),
        (lambda d: d["wrist"].update(reference_wxyz=[2.0, 0, 0, 0]), "unit quaternion"),
        (lambda d: d["wrist"].update(reference_wxyz=[1.0, 0, 0]), "4 numbers"),
        (lambda d: d.update(person="../etc"), "'person'"),
    ],
)
def test_load_rejects_bad_files(tmp_path: Path, mutate, match: str) -> None:  # type: ignore[no-untyped-def]
    d = _good_dict()
    mutate(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationFileError, match=match) as e:
        PersonCalibration.load(p)
    assert str(p) in str(e.value)


def test_load_rejects_missing_and_non_json(tmp_path: Path) -> None:
    with pytest.raises(CalibrationFileError, match="cannot read"):
        PersonCalibration.load(tmp_path / "nobody-right.json")
    p = tmp_path / "x.json"
    p.write_text("{not json")
    with pytest.raises(CalibrationFileError, match="not valid JSON"):
        PersonCalibration.load(p)
    p.write_text("[]")
    with pytest.raises(CalibrationFileError, match="JSON object"):
        PersonCalibration.load(p)
