"""The worksheet's step-2 rule (issue 12, point 2): "+1 working across the midline of
the body or out to the side", from joint positions in the body frame, and the paper's
transversal-angle proxy kept as the cause-4 option."""

from __future__ import annotations

import pytest
import synth

from ergoglove.assistant import Assistant, AssistantConfig, Cause
from ergoglove.ergonomics.scoring import ReferenceStreamScorer, ScoringConfig, StreamScorer


@pytest.fixture(scope="module")
def calibrated():  # type: ignore[no-untyped-def]
    return synth.calibrate("right", seed=41)


def _last(cal, glove, pose, config=None):  # type: ignore[no-untyped-def]
    ev = synth.worker_events(glove, "right", lambda t: (pose, {}), 0.5)
    out = []
    for make in (StreamScorer, ReferenceStreamScorer):
        out.append(synth.run_stream(make(cal, config), ev)[-1])
    assert out[0].scores == out[1].scores
    return out[0]


def test_forearm_turned_in_but_wrist_on_its_side_is_not_across(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    # 25 deg inwards: the paper's proxy (|beta_t| > 10) fires, the wrist is still 8 cm
    # on the arm's side of the midline (0.19 - 0.26 sin 25).
    f = _last(cal, glove, {"elbow": 90.0, "yaw": -25.0})
    assert f.angles["forearm_lateral"] < -10.0
    assert 0.0 < f.angles["wrist_from_midline_m"] < f.angles["shoulder_from_midline_m"]
    assert not f.scores.lower_arm_out_of_plane and f.scores.lower_arm == 1


def test_wrist_across_the_midline_scores_plus_one(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _last(cal, glove, {"elbow": 90.0, "yaw": -60.0})  # wrist 3.5 cm past the midline
    assert f.angles["wrist_from_midline_m"] < 0.0
    assert f.scores.lower_arm_out_of_plane and f.scores.lower_arm == 2


def test_wrist_out_beyond_the_shoulder_scores_plus_one(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _last(cal, glove, {"elbow": 90.0, "yaw": 30.0})  # 13 cm out beyond the shoulder
    assert f.angles["wrist_from_midline_m"] > f.angles["shoulder_from_midline_m"] + 0.05
    assert f.scores.lower_arm_out_of_plane and f.scores.lower_arm == 2
    # Within the documented margin (5 cm) it does not; with no margin it does.
    g = _last(cal, glove, {"elbow": 90.0, "yaw": 8.0})  # 3.6 cm out
    assert not g.scores.lower_arm_out_of_plane
    h = _last(cal, glove, {"elbow": 90.0, "yaw": 8.0},
              ScoringConfig(beyond_shoulder_margin_m=0.0))
    assert h.scores.lower_arm_out_of_plane


def _decisions(cal, glove, pose, config):  # type: ignore[no-untyped-def]
    ev = synth.worker_events(glove, "right", lambda t: (pose, {}), 2.5)
    a = Assistant(cal, config)
    return [d for f in synth.run_stream(StreamScorer(cal), ev)
            if (d := a.update(f)) is not None]


def test_cause4_trigger_setting(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    # elbow 120 keeps the arm score at 2, so the assistant looks at the causes
    turned_in = {"elbow": 120.0, "yaw": -25.0}
    paper = _decisions(cal, glove, turned_in, AssistantConfig(cause4_rule="paper"))
    sheet = _decisions(cal, glove, turned_in, AssistantConfig())
    assert paper and paper[0].cause is Cause.LOWER_ARM_TRANSVERSAL
    assert sheet and sheet[0].cause is Cause.LOWER_ARM_SAGITTAL  # not cause 4
    across = _decisions(cal, glove, {"elbow": 90.0, "yaw": -60.0}, AssistantConfig())
    assert across and across[0].cause is Cause.LOWER_ARM_TRANSVERSAL
    with pytest.raises(ValueError, match="cause4_rule"):
        AssistantConfig(cause4_rule="both")  # type: ignore[arg-type]


def test_paper_step2_rule_is_the_transversal_proxy(calibrated) -> None:  # type: ignore[no-untyped-def]
    # The option the simulated study uses (its worker and ground truth speak the paper's
    # angles): the +1 follows |beta_t| > 10 deg, whatever the wrist's position.
    cal, glove = calibrated
    paper = ScoringConfig(step2_rule="paper")
    f = _last(cal, glove, {"elbow": 90.0, "yaw": -25.0}, paper)  # wrist on its own side
    assert f.angles["forearm_lateral"] < -10.0
    assert f.scores.lower_arm_out_of_plane and f.scores.lower_arm == 2
    g = _last(cal, glove, {"elbow": 90.0, "yaw": 30.0}, paper)  # beyond the shoulder, 30 deg
    assert g.scores.lower_arm_out_of_plane
    h = _last(cal, glove, {"elbow": 90.0, "yaw": 5.0}, paper)
    assert abs(h.angles["forearm_lateral"]) < 10.0 and not h.scores.lower_arm_out_of_plane
