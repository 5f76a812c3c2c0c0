"""The RULA worksheet (McAtamney & Corlett 1993), step by step.

Every step of the worksheet is a public function returning an ``int``; angles are in
degrees.  An angle exactly on a band boundary takes the lower score (20 deg upper-arm
flexion scores 1, 45 deg scores 2, 60 deg and 100 deg lower arm score 1, 15 deg wrist
scores 2), because the worksheet's bands read "0-20", "20-45", ... and a rater reading
a goniometer on the line gives the benefit of the doubt.

The same steps exist in vectorised form (``*_array``): numpy arrays in, ``int64`` arrays
out, broadcasting like numpy.  They raise on NaN instead of scoring it: a score from a
missing angle would look like a real one.

Tables A, B and C are module constants (read-only numpy arrays, 0-based):
``TABLE_A[upper-1, lower-1, wrist-1, twist-1]``, ``TABLE_B[neck-1, trunk-1, legs-1]``,
``TABLE_C[min(wrist_arm, 8)-1, min(neck_trunk_legs, 7)-1]``.  Step scores above a
table's range are capped to its last row/column, as the worksheet's "8+"/"7+" says.

Where the worksheet is silent, this module decides and says so:
- trunk extension is scored by its magnitude in the flexion bands (REBA does the same);
- the neutral band for the wrist and the trunk is 0 here (strictly by the worksheet);
  the scorer in ``ergoglove.ergonomics.scoring`` applies a settable band before calling.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import numpy.typing as npt

__all__ = [
    "TABLE_A",
    "TABLE_A_ROWS",
    "TABLE_B",
    "TABLE_B_ROWS",
    "TABLE_C",
    "TABLE_C_ROWS",
    "action_level",
    "action_level_array",
    "action_level_unchecked",
    "force_load_score",
    "legs_score",
    "lower_arm_score",
    "lower_arm_score_array",
    "lower_arm_unchecked",
    "muscle_use_score",
    "neck_score",
    "neck_score_array",
    "neck_unchecked",
    "table_a",
    "table_a_array",
    "table_a_unchecked",
    "table_b",
    "table_b_array",
    "table_b_unchecked",
    "table_c",
    "table_c_array",
    "table_c_unchecked",
    "trunk_score",
    "trunk_score_array",
    "trunk_unchecked",
    "upper_arm_score",
    "upper_arm_score_array",
    "upper_arm_unchecked",
    "wrist_score",
    "wrist_score_array",
    "wrist_unchecked",
    "wrist_twist_score",
]

# Table A: posture score A from upper arm (1-6), lower arm (1-3), wrist (1-4), twist (1-2).
_TABLE_A_ROWS = [
    # upper arm 1
    [[1, 2, 2, 2, 2, 3, 3, 3], [2, 2, 2, 2, 3, 3, 3, 3], [2, 3, 3, 3, 3, 3, 4, 4]],
    # upper arm 2
    [[2, 3, 3, 3, 3, 4, 4, 4], [3, 3, 3, 3, 3, 4, 4, 4], [3, 4, 4, 4, 4, 4, 5, 5]],
    # upper arm 3
    [[3, 3, 4, 4, 4, 4, 5, 5], [3, 4, 4, 4, 4, 4, 5, 5], [4, 4, 4, 4, 4, 5, 5, 5]],
    # upper arm 4
    [[4, 4, 4, 4, 4, 5, 5, 5], [4, 4, 4, 4, 4, 5, 5, 5], [4, 4, 4, 5, 5, 5, 6, 6]],
    # upper arm 5
    [[5, 5, 5, 5, 5, 6, 6, 7], [5, 6, 6, 6, 6, 7, 7, 7], [6, 6, 6, 7, 7, 7, 7, 8]],
    # upper arm 6
    [[7, 7, 7, 7, 7, 8, 8, 9], [8, 8, 8, 8, 8, 9, 9, 9], [9, 9, 9, 9, 9, 9, 9, 9]],
]
# Columns in the worksheet are (wrist 1: twist 1, twist 2), (wrist 2: ...), ...
TABLE_A: npt.NDArray[np.int64] = np.array(_TABLE_A_ROWS, dtype=np.int64).reshape(6, 3, 4, 2)

# Table B: posture score B from neck (1-6), trunk (1-6), legs (1-2).
_TABLE_B_ROWS = [
    [1, 3, 2, 3, 3, 4, 5, 5, 6, 6, 7, 7],
    [2, 3, 2, 3, 4, 5, 5, 5, 6, 7, 7, 7],
    [3, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 7],
    [5, 5, 5, 6, 6, 7, 7, 7, 7, 7, 8, 8],
    [7, 7, 7, 7, 7, 8, 8, 8, 8, 8, 8, 8],
    [8, 8, 8, 8, 8, 8, 8, 9, 9, 9, 9, 9],
]
TABLE_B: npt.NDArray[np.int64] = np.array(_TABLE_B_ROWS, dtype=np.int64).reshape(6, 6, 2)

# Table C: grand score from wrist/arm score (rows 1..8+) and neck/trunk/legs (cols 1..7+).
TABLE_C: npt.NDArray[np.int64] = np.array(
    [
        [1, 2, 3, 3, 4, 5, 5],
        [2, 2, 3, 4, 4, 5, 5],
        [3, 3, 3, 4, 4, 5, 6],
        [3, 3, 3, 4, 5, 6, 6],
        [4, 4, 4, 5, 6, 7, 7],
        [4, 4, 5, 6, 6, 7, 7],
        [5, 5, 6, 6, 7, 7, 7],
        [5, 5, 6, 7, 7, 7, 7],
    ],
    dtype=np.int64,
)
for _t in (TABLE_A, TABLE_B, TABLE_C):
    _t.flags.writeable = False

# The same tables as nested tuples, for the per-frame scalar path (indexing a numpy array
# with Python ints costs ~10x a tuple lookup).  Derived, so the arrays stay the one source.
TABLE_A_ROWS: tuple[tuple[tuple[tuple[int, ...], ...], ...], ...] = tuple(
    tuple(tuple(tuple(r) for r in lo) for lo in u) for u in TABLE_A.tolist()
)
TABLE_B_ROWS: tuple[tuple[tuple[int, ...], ...], ...] = tuple(
    tuple(tuple(r) for r in n) for n in TABLE_B.tolist()
)
TABLE_C_ROWS: tuple[tuple[int, ...], ...] = tuple(tuple(r) for r in TABLE_C.tolist())

# Band edges (degrees), shared by the scalar and the array forms of each step.
UPPER_ARM_EXTENSION_EDGE = -20.0
UPPER_ARM_EDGES = (20.0, 45.0, 90.0)
LOWER_ARM_NEUTRAL = (60.0, 100.0)
WRIST_EDGE = 15.0
NECK_EDGES = (10.0, 20.0)
TRUNK_EDGES = (20.0, 60.0)
ACTION_EDGES = (2, 4, 6)

ArrayLike = npt.ArrayLike
IntArray = npt.NDArray[np.int64]


# --------------------------------------------------------------------------- checks


def _angle(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number of degrees, got {value!r}")
    f = float(value)
    if not math.isfinite(f):
        raise ValueError(f"{name} must be finite, got {f}")
    return f


def _flag(value: object, name: str) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise TypeError(f"{name} must be a bool, got {value!r}")


def _step(value: object, name: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int score, got {value!r}")
    i = int(value)
    if i < 1:
        raise ValueError(f"{name} must be >= 1 (RULA scores start at 1), got {i}")
    return i


def _angle_array(value: ArrayLike, name: str) -> npt.NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite angles; mask them before scoring")
    return a


def _flag_array(value: ArrayLike, name: str) -> npt.NDArray[np.bool_]:
    a = np.asarray(value)
    if a.dtype != np.bool_:
        raise TypeError(f"{name} must be a bool array, got dtype {a.dtype}")
    return a


def _step_array(value: ArrayLike, name: str) -> IntArray:
    a = np.asarray(value)
    if a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.integer):
        raise TypeError(f"{name} must be an integer array, got dtype {a.dtype}")
    if np.any(a < 1):
        raise ValueError(f"{name} must be >= 1 everywhere (RULA scores start at 1)")
    return a.astype(np.int64, copy=False)


# --------------------------------------------------------------------------- step 1


def upper_arm_score(
    flexion_deg: float,
    shoulder_raised: bool = False,
    abducted: bool = False,
    supported: bool = False,
) -> int:
    """Step 1: upper arm position; negative flexion is extension.

    20 deg extension .. 20 deg flexion: 1; extension beyond 20 deg or 20-45 deg flexion: 2;
    45-90 deg: 3; beyond 90 deg: 4.  +1 shoulder raised, +1 abducted, -1 arm supported or
    person leaning (never below 1).
    """
    return upper_arm_unchecked(
        _angle(flexion_deg, "flexion_deg"), _flag(shoulder_raised, "shoulder_raised"),
        _flag(abducted, "abducted"), _flag(supported, "supported"))


def upper_arm_unchecked(f: float, raised: bool, abducted: bool, supported: bool) -> int:
    """:func:`upper_arm_score` without argument checks, for the per-frame scorer (the
    caller guarantees a finite float and bools)."""
    e1, e2, e3 = UPPER_ARM_EDGES
    if f < UPPER_ARM_EXTENSION_EDGE:
        score = 2
    elif f <= e1:
        score = 1
    elif f <= e2:
        score = 2
    elif f <= e3:
        score = 3
    else:
        score = 4
    score += raised + abducted - supported
    return score if score > 1 else 1


def upper_arm_score_array(
    flexion_deg: ArrayLike,
    shoulder_raised: ArrayLike = False,
    abducted: ArrayLike = False,
    supported: ArrayLike = False,
) -> IntArray:
    """Vectorised :func:`upper_arm_score`."""
    f = _angle_array(flexion_deg, "flexion_deg")
    e1, e2, e3 = UPPER_ARM_EDGES
    base = np.where(f < UPPER_ARM_EXTENSION_EDGE, 2,
                    np.where(f <= e1, 1, np.where(f <= e2, 2, 3)))
    base = base + (f > e3)
    score = (
        base
        + _flag_array(shoulder_raised, "shoulder_raised")
        + _flag_array(abducted, "abducted")
        - _flag_array(supported, "supported").astype(np.int64)
    )
    return np.maximum(score, 1).astype(np.int64)


# --------------------------------------------------------------------------- step 2


def lower_arm_score(flexion_deg: float, across_midline_or_out_to_side: bool = False) -> int:
    """Step 2: elbow flexion 60-100 deg: 1, otherwise 2; +1 working across the midline
    of the body or out to the side."""
    return lower_arm_unchecked(
        _angle(flexion_deg, "flexion_deg"),
        _flag(across_midline_or_out_to_side, "across_midline_or_out_to_side"))


def lower_arm_unchecked(f: float, out: bool) -> int:
    """:func:`lower_arm_score` without argument checks."""
    lo, hi = LOWER_ARM_NEUTRAL
    return (1 if lo <= f <= hi else 2) + out


def lower_arm_score_array(
    flexion_deg: ArrayLike, across_midline_or_out_to_side: ArrayLike = False
) -> IntArray:
    """Vectorised :func:`lower_arm_score`."""
    f = _angle_array(flexion_deg, "flexion_deg")
    lo, hi = LOWER_ARM_NEUTRAL
    base = np.where((f >= lo) & (f <= hi), 1, 2)
    extra = _flag_array(across_midline_or_out_to_side, "across_midline_or_out_to_side")
    return (base + extra).astype(np.int64)


# --------------------------------------------------------------------------- step 3, 4


def wrist_score(flexion_deg: float, deviated: bool = False) -> int:
    """Step 3: wrist neutral (0 deg): 1; up to 15 deg flexion or extension: 2; beyond: 3;
    +1 bent from the midline (radial/ulnar deviation)."""
    return wrist_unchecked(_angle(flexion_deg, "flexion_deg"), _flag(deviated, "deviated"))


def wrist_unchecked(flexion: float, deviated: bool) -> int:
    """:func:`wrist_score` without argument checks."""
    f = abs(flexion)
    return (1 if f == 0.0 else (2 if f <= WRIST_EDGE else 3)) + deviated


def wrist_score_array(flexion_deg: ArrayLike, deviated: ArrayLike = False) -> IntArray:
    """Vectorised :func:`wrist_score`."""
    f = np.abs(_angle_array(flexion_deg, "flexion_deg"))
    base = np.where(f == 0.0, 1, np.where(f <= WRIST_EDGE, 2, 3))
    return (base + _flag_array(deviated, "deviated")).astype(np.int64)


def wrist_twist_score(near_end_of_range: bool = False) -> int:
    """Step 4: wrist twisted mainly in mid-range: 1; at or near the end of range: 2."""
    return 2 if _flag(near_end_of_range, "near_end_of_range") else 1


# --------------------------------------------------------------------------- muscle, force


def muscle_use_score(static_or_repeated: bool = False) -> int:
    """Steps 6/13: +1 if the posture is mainly static (held > 1 min) or repeated more
    than 4 times a minute."""
    return 1 if _flag(static_or_repeated, "static_or_repeated") else 0


def force_load_score(
    load_kg: float, static_or_repeated: bool = False, shock: bool = False
) -> int:
    """Steps 7/14, as in McAtamney & Corlett (1993): < 2 kg intermittent: 0;
    2-10 kg intermittent: 1; 2-10 kg static or repeated, or 10 kg or more intermittent: 2;
    10 kg or more static or repeated, or shock / rapid build-up of force: 3."""
    load = _angle(load_kg, "load_kg")
    if load < 0.0:
        raise ValueError(f"load_kg must be >= 0, got {load}")
    if _flag(shock, "shock"):
        return 3
    static = _flag(static_or_repeated, "static_or_repeated")
    if load < 2.0:
        return 0
    if load < 10.0:
        return 2 if static else 1
    return 3 if static else 2


# --------------------------------------------------------------------------- steps 9-11


def neck_score(flexion_deg: float, twisted: bool = False, side_bent: bool = False) -> int:
    """Step 9: neck flexion 0-10 deg: 1; 10-20 deg: 2; beyond 20 deg: 3; in extension
    (negative): 4; +1 twisted, +1 side-bent."""
    return neck_unchecked(_angle(flexion_deg, "flexion_deg"), _flag(twisted, "twisted"),
                          _flag(side_bent, "side_bent"))


def neck_unchecked(f: float, twisted: bool, side_bent: bool) -> int:
    """:func:`neck_score` without argument checks."""
    e1, e2 = NECK_EDGES
    if f < 0.0:
        score = 4
    elif f <= e1:
        score = 1
    elif f <= e2:
        score = 2
    else:
        score = 3
    return score + twisted + side_bent


def neck_score_array(
    flexion_deg: ArrayLike, twisted: ArrayLike = False, side_bent: ArrayLike = False
) -> IntArray:
    """Vectorised :func:`neck_score`."""
    f = _angle_array(flexion_deg, "flexion_deg")
    e1, e2 = NECK_EDGES
    base = np.where(f < 0.0, 4, np.where(f <= e1, 1, np.where(f <= e2, 2, 3)))
    extra = _flag_array(twisted, "twisted").astype(np.int64) + _flag_array(
        side_bent, "side_bent"
    )
    return (base + extra).astype(np.int64)


def trunk_score(flexion_deg: float, twisted: bool = False, side_bent: bool = False) -> int:
    """Step 10: trunk upright (0 deg, or well supported when seated): 1; 0-20 deg: 2;
    20-60 deg: 3; beyond 60 deg: 4; +1 twisted, +1 side-bent.  Extension, which the
    worksheet does not band, is scored by its magnitude."""
    return trunk_unchecked(_angle(flexion_deg, "flexion_deg"), _flag(twisted, "twisted"),
                           _flag(side_bent, "side_bent"))


def trunk_unchecked(flexion: float, twisted: bool, side_bent: bool) -> int:
    """:func:`trunk_score` without argument checks."""
    f = abs(flexion)
    e1, e2 = TRUNK_EDGES
    if f == 0.0:
        score = 1
    elif f <= e1:
        score = 2
    elif f <= e2:
        score = 3
    else:
        score = 4
    return score + twisted + side_bent


def trunk_score_array(
    flexion_deg: ArrayLike, twisted: ArrayLike = False, side_bent: ArrayLike = False
) -> IntArray:
    """Vectorised :func:`trunk_score`."""
    f = np.abs(_angle_array(flexion_deg, "flexion_deg"))
    e1, e2 = TRUNK_EDGES
    base = np.where(f == 0.0, 1, np.where(f <= e1, 2, np.where(f <= e2, 3, 4)))
    extra = _flag_array(twisted, "twisted").astype(np.int64) + _flag_array(
        side_bent, "side_bent"
    )
    return (base + extra).astype(np.int64)


def legs_score(supported_and_balanced: bool = True) -> int:
    """Step 11: legs and feet supported and balanced: 1, otherwise 2."""
    return 1 if _flag(supported_and_balanced, "supported_and_balanced") else 2


# --------------------------------------------------------------------------- tables


def table_a(upper_arm: int, lower_arm: int, wrist: int, wrist_twist: int) -> int:
    """Table A: posture score A (arm and wrist).  Inputs above range are capped."""
    return table_a_unchecked(_step(upper_arm, "upper_arm"), _step(lower_arm, "lower_arm"),
                             _step(wrist, "wrist"), _step(wrist_twist, "wrist_twist"))


def table_a_unchecked(u: int, lo: int, w: int, t: int) -> int:
    """:func:`table_a` without argument checks (ints >= 1)."""
    return TABLE_A_ROWS[(u if u < 6 else 6) - 1][(lo if lo < 3 else 3) - 1][
        (w if w < 4 else 4) - 1][(t if t < 2 else 2) - 1]


def table_a_array(
    upper_arm: ArrayLike, lower_arm: ArrayLike, wrist: ArrayLike, wrist_twist: ArrayLike
) -> IntArray:
    """Vectorised :func:`table_a`."""
    u = np.minimum(_step_array(upper_arm, "upper_arm"), 6) - 1
    lo = np.minimum(_step_array(lower_arm, "lower_arm"), 3) - 1
    w = np.minimum(_step_array(wrist, "wrist"), 4) - 1
    t = np.minimum(_step_array(wrist_twist, "wrist_twist"), 2) - 1
    return TABLE_A[u, lo, w, t]


def table_b(neck: int, trunk: int, legs: int) -> int:
    """Table B: posture score B (neck, trunk, legs).  Inputs above range are capped."""
    return table_b_unchecked(_step(neck, "neck"), _step(trunk, "trunk"), _step(legs, "legs"))


def table_b_unchecked(n: int, t: int, g: int) -> int:
    """:func:`table_b` without argument checks (ints >= 1)."""
    return TABLE_B_ROWS[(n if n < 6 else 6) - 1][(t if t < 6 else 6) - 1][
        (g if g < 2 else 2) - 1]


def table_b_array(neck: ArrayLike, trunk: ArrayLike, legs: ArrayLike) -> IntArray:
    """Vectorised :func:`table_b`."""
    n = np.minimum(_step_array(neck, "neck"), 6) - 1
    t = np.minimum(_step_array(trunk, "trunk"), 6) - 1
    g = np.minimum(_step_array(legs, "legs"), 2) - 1
    return TABLE_B[n, t, g]


def table_c(wrist_arm: int, neck_trunk_legs: int) -> int:
    """Table C: grand score from the wrist/arm score (A + muscle + force; 8+ capped) and
    the neck/trunk/leg score (B + muscle + force; 7+ capped)."""
    return table_c_unchecked(_step(wrist_arm, "wrist_arm"),
                             _step(neck_trunk_legs, "neck_trunk_legs"))


def table_c_unchecked(r: int, c: int) -> int:
    """:func:`table_c` without argument checks (ints >= 1)."""
    return TABLE_C_ROWS[(r if r < 8 else 8) - 1][(c if c < 7 else 7) - 1]


def table_c_array(wrist_arm: ArrayLike, neck_trunk_legs: ArrayLike) -> IntArray:
    """Vectorised :func:`table_c`."""
    r = np.minimum(_step_array(wrist_arm, "wrist_arm"), 8) - 1
    c = np.minimum(_step_array(neck_trunk_legs, "neck_trunk_legs"), 7) - 1
    return TABLE_C[r, c]


def action_level(final_score: int) -> int:
    """Action level: 1-2 acceptable (1); 3-4 investigate further (2); 5-6 investigate and
    change soon (3); 7 investigate and change immediately (4)."""
    return action_level_unchecked(_step(final_score, "final_score"))


def action_level_unchecked(s: int) -> int:
    """:func:`action_level` without argument checks."""
    e1, e2, e3 = ACTION_EDGES
    return 1 if s <= e1 else 2 if s <= e2 else 3 if s <= e3 else 4


def action_level_array(final_score: ArrayLike) -> IntArray:
    """Vectorised :func:`action_level`."""
    s = _step_array(final_score, "final_score")
    e1, e2, e3 = ACTION_EDGES
    return np.select([s <= e1, s <= e2, s <= e3], [1, 2, 3], 4).astype(np.int64)
