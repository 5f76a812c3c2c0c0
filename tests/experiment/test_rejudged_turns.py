"""The wrist's turns (causes 5, 6) chained with each later step re-judged on fresh data
(``LoopConfig.chain_rejudge_turns``, the study's): ``Assistant.rejudge`` answers the
executing decision's cause again on a fresh frame, or says it no longer holds
(docs/experiment.md, "Turns re-judged on fresh data"). The loop's side - steps only
after the wrist has settled, the chain's stops, every bound - is in
tests/robot/test_response_chain.py; the closed loop's in test_wrist_parts.py."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ergonomics"))
import synth  # noqa: E402

from ergoglove.assistant import Assistant, AssistantConfig, Cause  # noqa: E402
from ergoglove.ergonomics.scoring import StreamScorer  # noqa: E402


@pytest.fixture(scope="module")
def flexed():  # type: ignore[no-untyped-def]
    """A right arm in the window with the wrist flexed 20 deg (cause 5), then the same
    frame type with the wrist at 4 deg (inside the window's 5, outside the 2.5 deg
    hold band), at 1 deg, and extended 12 deg."""
    cal, glove = synth.calibrate("right", seed=21)

    def frames(flexion: float, duration: float):  # type: ignore[no-untyped-def]
        ev = synth.worker_events(glove, cal.arm, lambda t: ({"elbow": 90.0},
                                                           {"flexion": flexion}), duration)
        return synth.run_stream(StreamScorer(cal), ev)

    return cal, frames(20.0, 2.5), {f: frames(f, 0.2)[-1] for f in (4.0, 1.0, -12.0)}


def _issued(cal, frames, **config):  # type: ignore[no-untyped-def]
    a = Assistant(cal, AssistantConfig(**config))
    for f in frames:
        d = a.update(f)
        if d is not None:
            return a, d
    raise AssertionError("no decision")


def test_rejudge_answers_the_same_cause_on_fresh_data(flexed) -> None:  # type: ignore[no-untyped-def]
    cal, frames, later = flexed
    a, d = _issued(cal, frames)
    assert d.cause is Cause.WRIST_TRANSVERSAL
    assert d.response.rotation_deg == pytest.approx(-20.0, abs=1.5)
    # extended 12 deg now (a turn taken past square): the same cause, the other way
    r = a.rejudge(d, later[-12.0])
    assert r is not None and r.rotation_axis == d.response.rotation_axis
    assert r.rotation_deg == pytest.approx(12.0, abs=1.5)
    # inside the window but not its hold band (the hysteresis): not done yet
    r = a.rejudge(d, later[4.0])
    assert r is not None and r.rotation_deg == pytest.approx(-4.0, abs=1.5)
    assert a.rejudge(d, later[1.0]) is None  # back inside: the response did its work
    assert a.executing is d  # judging changes nothing
    # without hysteresis the window's own edge ends it
    a0, d0 = _issued(cal, frames, hysteresis_deg=0.0)
    assert a0.rejudge(d0, later[4.0]) is None


def test_rejudge_refuses_what_it_cannot_judge(flexed) -> None:  # type: ignore[no-untyped-def]
    cal, frames, later = flexed
    a, d = _issued(cal, frames)
    f = later[-12.0]
    assert a.rejudge(d, f) is not None
    bad = replace(f, angles={**f.angles, "elbow_flexion": math.nan})
    assert a.rejudge(d, bad) is None  # NaN: no step from it, whatever the wrist says
    bad = replace(f, wrist=replace(f.wrist, flexion=math.nan))
    assert a.rejudge(d, bad) is None
    a.done(d.id)
    with pytest.raises(ValueError, match="not executing"):
        a.rejudge(d, f)
