"""The demo's summary bookkeeping, without running a session."""

from __future__ import annotations

from types import SimpleNamespace

from ergoglove.assistant.causes import Cause
from ergoglove.demo import DemoResult, TargetSummary, _collect


def _response(i: int, cause: Cause, outcome: str) -> SimpleNamespace:
    return SimpleNamespace(decision=SimpleNamespace(id=i, cause=cause), accepted=True,
                           outcome=outcome, latency_s=0.01)


def test_a_response_finished_after_its_slot_ends_is_done_in_its_target_and_the_total() -> None:
    """A slot can end (its half-slot grace spent) while its response still executes; when it
    finishes in the next slot, the target's entry and the causes answered agree."""
    first = _response(1, Cause.UPPER_ARM_SAGITTAL, "done")
    late = _response(2, Cause.WRIST_TRANSVERSAL, "executing")
    res = DemoResult(targets=[TargetSummary("twist", 0.0), TargetSummary("side", 9.0)])
    res.targets[0].decisions = [{"id": 1, "cause": 1, "accepted": True, "outcome": "done"},
                                {"id": 2, "cause": 5, "accepted": True,
                                 "outcome": "executing"}]
    late.outcome = "done"  # during the next slot
    loop = SimpleNamespace(_pre=None, session=None, responses=[first, late])
    _collect(loop, res)
    answered = {d["cause"] for t in res.targets for d in t.decisions
                if d["accepted"] and d["outcome"] == "done"}
    assert res.causes_answered == sorted(answered) == [1, 5]
