"""Body frame and skeleton angles against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest
import synth
from hypothesis import given, settings
from hypothesis import strategies as st

from ergoglove.ergonomics.angles import paper_arm_angles, skeleton_angles
from ergoglove.ergonomics.bodyframe import body_frame, trunk_axes
from ergoglove.ergonomics.skeleton import Skeleton


def _hand_skeleton(elbow: list[float], wrist: list[float]) -> Skeleton:
    """Hand-placed right arm: shoulder (0.2, 0, 1.5), neck (0, 0, 1.5), torso (0, 0, 1.2)."""
    return Skeleton.from_joints({
        "neck": [0.0, 0.0, 1.5], "torso": [0.0, 0.0, 1.2], "head": [0.0, 0.0, 1.7],
        "left_shoulder": [-0.2, 0.0, 1.5], "right_shoulder": [0.2, 0.0, 1.5],
        "right_elbow": elbow, "right_wrist": wrist,
    })


def test_paper_formulas_by_hand() -> None:
    # Upper arm forward-down at 45 deg, forearm horizontal forward.
    c = np.cos(np.radians(45)) * 0.3
    sk = _hand_skeleton([0.2, c, 1.5 - c], [0.2, c + 0.25, 1.5 - c])
    p = paper_arm_angles(sk, "right")
    assert p.alpha_s == pytest.approx(45.0)
    assert p.alpha_c == pytest.approx(0.0, abs=1e-9)  # elbow in the shoulder's sagittal plane
    assert p.beta_s == pytest.approx(45.0)  # forearm vs upper-arm direction
    assert p.beta_t == pytest.approx(0.0, abs=1e-9)


def test_paper_coronal_and_transversal_by_hand() -> None:
    # Arm abducted 30 deg sideways; forearm pointing 30 deg out to the side, horizontal.
    s30, c30 = np.sin(np.radians(30)), np.cos(np.radians(30))
    elbow = [0.2 + 0.3 * s30, 0.0, 1.5 - 0.3 * c30]
    wrist = [elbow[0] + 0.25 * s30, 0.25 * c30, elbow[2]]
    p = paper_arm_angles(_hand_skeleton(elbow, wrist), "right")
    assert p.alpha_c == pytest.approx(30.0)
    assert p.alpha_s == pytest.approx(30.0)  # unsigned elevation: the paper's formula
    assert p.beta_t == pytest.approx(30.0)
    # Across the midline gives negative beta_t.
    wrist2 = [elbow[0] - 0.25 * s30, 0.25 * c30, elbow[2]]
    assert paper_arm_angles(_hand_skeleton(elbow, wrist2), "right").beta_t == pytest.approx(-30)


def test_body_frame_axes() -> None:
    sk = synth.skeleton()
    f = body_frame(sk, "right")
    np.testing.assert_allclose(f.axes, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(f.origin, sk.joint("right_shoulder"))
    assert np.linalg.det(f.axes) == pytest.approx(1.0)
    np.testing.assert_allclose(f.point_to_body(sk.joint("right_shoulder")), 0.0, atol=1e-12)


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize(("flex", "abd", "elbow", "yaw"),
                         [(0, 0, 90, 0), (40, 0, 70, 0), (-30, 0, 100, 0), (30, 25, 80, 0),
                          (0, 0, 90, 25), (0, 0, 90, -20), (60, -15, 120, 0)])
def test_signed_angles_recover_the_pose(arm: str, flex: float, abd: float, elbow: float,
                                        yaw: float) -> None:
    sk = synth.skeleton(arm=arm, flexion=flex, abduction=abd, elbow=elbow, yaw=yaw)
    a = skeleton_angles(sk, arm)  # type: ignore[arg-type]
    assert a.upper_arm_flexion == pytest.approx(flex, abs=1e-9)
    assert a.upper_arm_abduction == pytest.approx(abd, abs=1e-9)
    assert a.elbow_flexion == pytest.approx(elbow, abs=1e-9)
    if flex == 0 and abd == 0:
        assert a.forearm_lateral == pytest.approx(yaw, abs=1e-9)
    assert a.upper_arm_length == pytest.approx(synth.A_LEN)
    assert a.lower_arm_length == pytest.approx(synth.B_LEN)


def test_extension_is_negative_and_paper_alpha_s_is_not() -> None:
    sk = synth.skeleton(flexion=-30.0)
    a = skeleton_angles(sk, "right")
    assert a.upper_arm_flexion == pytest.approx(-30.0)
    assert a.alpha_s == pytest.approx(30.0)


def test_neck_trunk_and_shoulder_raise() -> None:
    a = skeleton_angles(synth.skeleton(neck_flexion=15.0, trunk_flexion=25.0,
                                       shoulder_raise=12.0), "right")
    assert a.neck_flexion == pytest.approx(15.0, abs=1e-6)  # relative to the trunk
    assert a.trunk_flexion == pytest.approx(25.0, abs=1e-6)  # relative to gravity
    turned = skeleton_angles(synth.skeleton(head_turn=20.0), "right")
    assert turned.neck_twist == pytest.approx(20.0, abs=1e-6)  # head turned left = +
    assert skeleton_angles(synth.skeleton(neck_flexion=-10.0), "right").neck_flexion == (
        pytest.approx(-10.0))
    assert a.shoulder_raise == pytest.approx(12.0, abs=1e-6)
    assert a.trunk_side_bend == pytest.approx(0.0, abs=1e-6)
    assert a.trunk_twist == pytest.approx(0.0, abs=1e-6)
    upright = skeleton_angles(synth.skeleton(), "right")
    assert upright.neck_flexion == pytest.approx(0.0, abs=1e-9)
    assert upright.trunk_flexion == pytest.approx(0.0, abs=1e-9)


def test_missing_joint_gives_nan_not_a_number() -> None:
    sk = synth.skeleton(drop=("right_wrist", "left_ear"))
    a = skeleton_angles(sk, "right")
    assert np.isnan(a.elbow_flexion) and np.isnan(a.forearm_lateral)
    assert np.isnan(a.neck_twist)
    assert np.isfinite(a.upper_arm_flexion)


def test_sagittal_ill_defined_for_a_lateral_arm() -> None:
    assert not skeleton_angles(synth.skeleton(abduction=88.0), "right").sagittal_defined
    assert skeleton_angles(synth.skeleton(abduction=60.0), "right").sagittal_defined


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(-40, 120), st.floats(-20, 60), st.floats(20, 140))
def test_angles_do_not_depend_on_the_camera(seed: int, flex: float, abd: float,
                                            elbow: float) -> None:
    rng = np.random.default_rng(seed)
    ref = skeleton_angles(synth.skeleton(flexion=flex, abduction=abd, elbow=elbow,
                                         trunk_flexion=10.0), "right")
    r = synth.random_rotation(rng)
    moved = skeleton_angles(synth.skeleton(rotation=r, translation=rng.normal(size=3),
                                           flexion=flex, abduction=abd, elbow=elbow,
                                           trunk_flexion=10.0), "right")
    for k, v in ref.as_dict().items():
        np.testing.assert_allclose(getattr(moved, k), v, atol=1e-7, err_msg=k)


def test_batch_equals_single_frames() -> None:
    frames = [synth.skeleton(flexion=f, elbow=e) for f, e in ((0, 90), (30, 50), (-10, 120))]
    batch = Skeleton(np.stack([f.positions for f in frames]))
    ab = skeleton_angles(batch, "right")
    for i, f in enumerate(frames):
        assert ab.upper_arm_flexion[i] == pytest.approx(skeleton_angles(f, "right")
                                                         .upper_arm_flexion)
    assert trunk_axes(batch).shape == (3, 3, 3)
