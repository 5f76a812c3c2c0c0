"""``experiment.goals``' response goal: "each response restores the window in >= 90 % of
its firings" is checked over the causes that fired in the assisted run (a cause with no
firing there has nothing to count; firing in human-only is its own goal), and the text
names the causes left out with how often they fired in human-only."""

from __future__ import annotations

from typing import Any

from ergoglove.experiment import goals

GOAL = "each response restores the window in >= 90 % of its firings"


def _summary(assisted: dict[str, tuple[int, float | None]],
             human: dict[str, int] | None = None) -> dict[str, Any]:
    """A summary as ``StudyResult.summary`` shapes it, reduced to what ``goals`` reads:
    per cause (fired, restored fraction) in the assisted run, would-fire in human-only."""
    human = human or {str(c): 100 for c in range(1, 7)}
    return {
        "config": {"tasks": {"name": "full"}, "hysteresis_deg": None},
        "robot_assisted": {"1": 1.0, "2": 1.1},
        "responses": {
            "human_only": {"per_cause": {k: {"would_fire": n} for k, n in human.items()}},
            "robot_assisted": {"per_cause": {
                k: {"fired": f, "restored_fraction": r} for k, (f, r) in assisted.items()}},
        },
    }


def _goal(summary: dict[str, Any]) -> tuple[str, bool]:
    (measured, met), = [(m, ok) for g, m, ok in goals(summary) if g == GOAL]
    return measured, met


def test_a_cause_that_did_not_fire_in_assisted_is_not_counted_and_is_named() -> None:
    # the full study's shape: cause 2 fired in human-only, never with the robot's help
    s = _summary({"1": (8, 1.0), "2": (0, None), "3": (77, 0.96), "4": (34, 0.94),
                  "5": (34, 0.91), "6": (9, 1.0)}, human={"1": 287, "2": 274, "3": 1152,
                                                          "4": 326, "5": 360, "6": 120})
    measured, met = _goal(s)
    assert met
    assert measured.startswith("1: 100%, 3: 96%, 4: 94%, 5: 91%, 6: 100%")
    assert measured.endswith("; not counted, did not fire in assisted: "
                             "2 (fired 274 times in human-only)")
    measured, met = _goal(_summary({"1": (0, None), "2": (0, None), "3": (7, 1.0),
                                    "4": (3, 1.0), "5": (2, 1.0), "6": (1, 1.0)},
                                   human={"1": 19, "2": 16, "3": 1, "4": 1, "5": 1, "6": 1}))
    assert met and measured == ("3: 100%, 4: 100%, 5: 100%, 6: 100%; not counted, did not "
                                "fire in assisted: 1 (fired 19 times in human-only), "
                                "2 (fired 16 times in human-only)")


def test_a_cause_that_fired_below_90_percent_fails_the_goal() -> None:
    ok = {"1": (8, 1.0), "2": (0, None), "3": (77, 0.96), "4": (34, 0.94)}
    measured, met = _goal(_summary({**ok, "5": (34, 0.65), "6": (9, 1.0)}))
    assert not met and "5: 65%" in measured
    # just under the bound as well
    assert not _goal(_summary({**ok, "5": (10, 0.89), "6": (9, 1.0)}))[1]
    # one that fired but had no response accepted has restored nothing
    measured, met = _goal(_summary({**ok, "5": (10, 0.95), "6": (3, None)}))
    assert not met and "6: -" in measured


def test_all_six_restoring_meets_the_goal_and_names_none() -> None:
    measured, met = _goal(_summary({str(c): (10, 0.9) for c in range(1, 7)}))
    assert met and "not counted" not in measured


def test_nothing_fired_in_assisted_does_not_meet_the_goal() -> None:
    measured, met = _goal(_summary({str(c): (0, None) for c in range(1, 7)}))
    assert not met
    assert measured.startswith("nothing fired; ") and "1 (fired 100 times" in measured
