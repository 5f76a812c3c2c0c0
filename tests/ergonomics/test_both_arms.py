"""Both arms in every frame and the working arm (issue 12, point 3)."""

from __future__ import annotations

import math

import pytest
import synth

from ergoglove.ergonomics.arms import BothArmsScorer, other_arm_calibration


@pytest.fixture(scope="module")
def calibrated():  # type: ignore[no-untyped-def]
    return synth.calibrate("right", seed=8)


def _run(scorer, events):  # type: ignore[no-untyped-def]
    out = []
    for e in events:
        if e[0] == "skeleton":
            out.append(scorer.push_skeleton(e[2]))
        else:
            out.append(scorer.push_glove(e[1], e[2], e[3]))
    return out


def test_both_arms_scored_side_by_side(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    # Right (glove) arm raised 50 deg; the left hangs with its elbow at 10 deg.
    ev = synth.worker_events(glove, "right", lambda t: ({"elbow": 90.0, "flexion": 50.0},
                                                        {}), 1.0)
    frames = _run(BothArmsScorer(cal), ev)
    f = frames[-1]
    assert f.right.arm == "right" and f.left.arm == "left"
    assert f.working_arm == "right" and f.working_reason == "glove"
    assert f.right.valid and f.right.scores.upper_arm == 3
    # The other arm: camera-only, wrist unknown, its own steps (hanging: 1; elbow 10: 2).
    assert f.left.scored and not f.left.wrist_known
    assert f.left.scores.upper_arm == 1 and f.left.scores.lower_arm == 2
    assert other_arm_calibration(cal).arm == "left"


def test_working_arm_without_glove_is_the_more_active(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated

    def pose(t: float):  # type: ignore[no-untyped-def]
        # The left arm works (raised and lowered); the right arm hangs still.
        return {"elbow": 90.0, "flexion": 30.0 + 25.0 * math.sin(2 * math.pi * t)}, {}

    ev = [e for e in synth.worker_events(glove, "left", pose, 6.0) if e[0] == "skeleton"]
    sc = BothArmsScorer(cal)
    frames = _run(sc, ev)
    assert frames[-1].working_arm == "left" and frames[-1].working_reason == "more active"
    assert sc.activity("left") > 5 * sc.activity("right")
    switches = sum(a.working_arm != b.working_arm for a, b in zip(frames, frames[1:], strict=False))
    assert switches == 1  # from the glove's arm (the start) to the working one, once
    fixed = _run(BothArmsScorer(cal, arm="right"), ev)
    assert {f.working_arm for f in fixed} == {"right"}
    assert {f.working_reason for f in fixed} == {"fixed"}
    with pytest.raises(ValueError, match="arm must be"):
        BothArmsScorer(cal, arm="up")  # type: ignore[arg-type]


def test_other_arm_abduction_is_calibration_relative(calibrated) -> None:  # type: ignore[no-untyped-def]
    """A tracker that puts both hanging upper arms 14 deg out (its joints on the body's
    outline): the calibration measured it on the glove arm; the other arm's abduction is
    taken relative to the same neutral (mirrored), so neither fires the +1 at rest, and
    a real 30 deg abduction of the other arm still does."""
    from dataclasses import replace

    cal, _ = calibrated
    biased = replace(cal, angle_offsets={**cal.angle_offsets, "upper_arm_abduction": 14.0})
    assert other_arm_calibration(biased).angle_offsets["upper_arm_abduction"] == 14.0
    assert "elbow_flexion" not in other_arm_calibration(biased).angle_offsets

    def run(other_abd: float):  # type: ignore[no-untyped-def]
        sc = BothArmsScorer(biased, arm="both")
        f = None
        for i in range(10):
            f = sc.push_skeleton(synth.skeleton(timestamp=i / 30, arm="right", abduction=14.0,
                                                other_abduction=other_abd))
        return f

    rest = run(14.0)
    assert rest.right.angles["upper_arm_abduction"] == pytest.approx(0.0, abs=0.5)
    assert rest.left.angles["upper_arm_abduction"] == pytest.approx(0.0, abs=0.5)
    assert not rest.right.scores.abducted and not rest.left.scores.abducted
    assert run(44.0).left.scores.abducted
