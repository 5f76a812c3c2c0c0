"""RULA worksheet steps and tables (McAtamney & Corlett 1993)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ergoglove import rula

# --------------------------------------------------------------------------- step 1


@pytest.mark.parametrize(
    ("flexion", "expected"),
    [(0.0, 1), (20.0, 1), (20.0001, 2), (-20.0, 1), (-20.5, 2), (-60.0, 2), (45.0, 2),
     (45.1, 3), (90.0, 3), (90.1, 4), (150.0, 4)],
)
def test_upper_arm_bands_and_boundaries(flexion: float, expected: int) -> None:
    assert rula.upper_arm_score(flexion) == expected


def test_upper_arm_adjustments() -> None:
    assert rula.upper_arm_score(30.0, shoulder_raised=True) == 3
    assert rula.upper_arm_score(30.0, abducted=True) == 3
    assert rula.upper_arm_score(100.0, shoulder_raised=True, abducted=True) == 6
    assert rula.upper_arm_score(30.0, supported=True) == 1
    # "supported" never takes the score below 1
    assert rula.upper_arm_score(0.0, supported=True) == 1


@pytest.mark.parametrize(
    ("flexion", "expected"),
    [(59.9, 2), (60.0, 1), (80.0, 1), (100.0, 1), (100.1, 2), (0.0, 2), (150.0, 2)],
)
def test_lower_arm_bands_and_boundaries(flexion: float, expected: int) -> None:
    assert rula.lower_arm_score(flexion) == expected
    assert rula.lower_arm_score(flexion, across_midline_or_out_to_side=True) == expected + 1


@pytest.mark.parametrize(
    ("flexion", "expected"),
    [(0.0, 1), (0.1, 2), (-0.1, 2), (15.0, 2), (-15.0, 2), (15.01, 3), (-40.0, 3)],
)
def test_wrist_bands_and_boundaries(flexion: float, expected: int) -> None:
    assert rula.wrist_score(flexion) == expected
    assert rula.wrist_score(flexion, deviated=True) == expected + 1


def test_wrist_twist_muscle_force_legs() -> None:
    assert rula.wrist_twist_score() == 1
    assert rula.wrist_twist_score(near_end_of_range=True) == 2
    assert rula.muscle_use_score() == 0
    assert rula.muscle_use_score(True) == 1
    assert rula.force_load_score(0.9) == 0
    assert rula.force_load_score(0.9, static_or_repeated=True) == 0
    assert rula.force_load_score(2.0) == 1
    assert rula.force_load_score(5.0, static_or_repeated=True) == 2
    assert rula.force_load_score(10.0) == 2
    assert rula.force_load_score(12.0, static_or_repeated=True) == 3
    assert rula.force_load_score(0.0, shock=True) == 3
    assert rula.legs_score() == 1
    assert rula.legs_score(False) == 2


@pytest.mark.parametrize(
    ("flexion", "expected"),
    [(0.0, 1), (10.0, 1), (10.1, 2), (20.0, 2), (20.1, 3), (-0.1, 4), (-10.0, 4)],
)
def test_neck(flexion: float, expected: int) -> None:
    assert rula.neck_score(flexion) == expected
    assert rula.neck_score(flexion, twisted=True, side_bent=True) == expected + 2


@pytest.mark.parametrize(
    ("flexion", "expected"),
    [(0.0, 1), (0.5, 2), (20.0, 2), (20.1, 3), (60.0, 3), (60.1, 4), (-10.0, 2)],
)
def test_trunk(flexion: float, expected: int) -> None:
    assert rula.trunk_score(flexion) == expected
    assert rula.trunk_score(flexion, twisted=True) == expected + 1


# --------------------------------------------------------------------------- tables


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        ((1, 1, 1, 1), 1), ((1, 1, 1, 2), 2), ((1, 1, 3, 2), 3), ((1, 3, 4, 2), 4),
        ((2, 1, 1, 1), 2), ((2, 3, 4, 1), 5), ((3, 2, 2, 1), 4), ((4, 3, 4, 2), 6),
        ((5, 1, 4, 2), 7), ((5, 3, 4, 2), 8), ((6, 1, 1, 1), 7), ((6, 1, 4, 2), 9),
        ((6, 3, 1, 1), 9),
    ],
)
def test_table_a_spot_checks(args: tuple[int, int, int, int], expected: int) -> None:
    assert rula.table_a(*args) == expected


@pytest.mark.parametrize(
    ("args", "expected"),
    [((1, 1, 1), 1), ((1, 1, 2), 3), ((1, 6, 2), 7), ((2, 3, 1), 4), ((3, 4, 2), 6),
     ((4, 1, 1), 5), ((5, 3, 2), 8), ((6, 4, 2), 9), ((6, 1, 1), 8)],
)
def test_table_b_spot_checks(args: tuple[int, int, int], expected: int) -> None:
    assert rula.table_b(*args) == expected


@pytest.mark.parametrize(
    ("args", "expected"),
    [((1, 1), 1), ((1, 7), 5), ((3, 7), 6), ((4, 5), 5), ((5, 5), 6), ((7, 1), 5),
     ((8, 4), 7), ((2, 4), 4)],
)
def test_table_c_spot_checks(args: tuple[int, int], expected: int) -> None:
    assert rula.table_c(*args) == expected


def test_tables_cap_inputs_above_range() -> None:
    assert rula.table_a(7, 4, 5, 3) == rula.table_a(6, 3, 4, 2) == 9
    assert rula.table_b(8, 7, 3) == rula.table_b(6, 6, 2)
    assert rula.table_c(12, 9) == rula.table_c(8, 7) == 7
    assert rula.table_c(9, 3) == rula.table_c(8, 3) == 6


def test_tables_are_monotone_and_read_only() -> None:
    # A worse step never lowers a table's result.
    assert np.all(np.diff(rula.TABLE_A, axis=0) >= 0)
    assert np.all(np.diff(rula.TABLE_A, axis=2) >= 0)
    assert np.all(np.diff(rula.TABLE_B, axis=1) >= 0)
    assert np.all(np.diff(rula.TABLE_C, axis=0) >= 0)
    assert np.all(np.diff(rula.TABLE_C, axis=1) >= 0)
    with pytest.raises(ValueError):
        rula.TABLE_A[0, 0, 0, 0] = 5


@pytest.mark.parametrize(("score", "level"), [(1, 1), (2, 1), (3, 2), (4, 2), (5, 3),
                                              (6, 3), (7, 4), (9, 4)])
def test_action_level(score: int, level: int) -> None:
    assert rula.action_level(score) == level


def test_all_return_int() -> None:
    outs = [rula.upper_arm_score(10.0), rula.lower_arm_score(80.0), rula.wrist_score(3.0),
            rula.wrist_twist_score(), rula.neck_score(5.0), rula.trunk_score(5.0),
            rula.legs_score(), rula.table_a(1, 1, 1, 1), rula.table_b(1, 1, 1),
            rula.table_c(1, 1), rula.action_level(1)]
    assert all(type(o) is int for o in outs)


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError):
        rula.upper_arm_score(float("nan"))
    with pytest.raises(TypeError):
        rula.upper_arm_score("20")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        rula.table_a(1.0, 1, 1, 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        rula.table_a(0, 1, 1, 1)
    with pytest.raises(TypeError):
        rula.wrist_score(5.0, deviated=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        rula.action_level(0)
    with pytest.raises(ValueError):
        rula.upper_arm_score_array([10.0, np.nan])
    with pytest.raises(ValueError):
        rula.force_load_score(-1.0)


# --------------------------------------------------------------------------- arrays

angles = st.floats(-180.0, 180.0, allow_nan=False)


@given(st.lists(st.tuples(angles, st.booleans(), st.booleans(), st.booleans()),
                min_size=1, max_size=20))
def test_upper_arm_array_matches_scalar(rows: list[tuple[float, bool, bool, bool]]) -> None:
    f, r, a, s = (np.array(c) for c in zip(*rows, strict=True))
    got = rula.upper_arm_score_array(f, r, a, s)
    assert got.dtype == np.int64
    assert list(got) == [rula.upper_arm_score(*row) for row in rows]


@given(st.lists(st.tuples(angles, st.booleans()), min_size=1, max_size=20))
def test_lower_arm_wrist_neck_trunk_arrays_match_scalar(rows: list[tuple[float, bool]]) -> None:
    f, b = (np.array(c) for c in zip(*rows, strict=True))
    assert list(rula.lower_arm_score_array(f, b)) == [rula.lower_arm_score(*r) for r in rows]
    assert list(rula.wrist_score_array(f, b)) == [rula.wrist_score(*r) for r in rows]
    assert list(rula.neck_score_array(f, b, b)) == [rula.neck_score(x, y, y) for x, y in rows]
    assert list(rula.trunk_score_array(f, b, ~b)) == [rula.trunk_score(x, y, not y)
                                                       for x, y in rows]


@given(st.lists(st.tuples(st.integers(1, 8), st.integers(1, 4), st.integers(1, 5),
                          st.integers(1, 3)), min_size=1, max_size=20))
def test_table_arrays_match_scalar(rows: list[tuple[int, int, int, int]]) -> None:
    u, lo, w, t = (np.array(c) for c in zip(*rows, strict=True))
    assert list(rula.table_a_array(u, lo, w, t)) == [rula.table_a(*r) for r in rows]
    assert list(rula.table_b_array(u, lo, t)) == [rula.table_b(r[0], r[1], r[3]) for r in rows]
    assert list(rula.table_c_array(u + 2, w + 2)) == [rula.table_c(r[0] + 2, r[2] + 2)
                                                      for r in rows]
    fin = rula.table_c_array(u, w)
    assert list(rula.action_level_array(fin)) == [rula.action_level(int(x)) for x in fin]
