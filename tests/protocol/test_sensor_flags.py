"""SPEC 3.1 flags through a recovery and a commanded reset, on the shared vectors of
protocol/vectors/sensor_flags.json (the C tests read the same bytes: the firmware's flag
rule period by period, and the same phases end to end on the BNO055 model).

Here the host side: the library decodes the STATUS and SAMPLE frames to the vector's flags
and driver states, the stream layer reads the phases and RESET_SEEN events the vector
states, and the conformance kit's judgment of a commanded reset passes on the vector and
fails when its flags are broken."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from ergoglove.conformance import reset_flag_checks
from ergoglove.protocol import Flag, Receiver, Sample, Status, encode_message
from ergoglove.protocol.messages import DriverState
from ergoglove.stream.tracker import SampleTracker
from ergoglove.stream.types import SensorReading

VEC = Path(__file__).resolve().parents[2] / "protocol" / "vectors" / "sensor_flags.json"
SEQS: list[dict[str, Any]] = json.loads(VEC.read_text())["sequences"]
BY_NAME = {v["name"]: v for v in SEQS}


def decode(v: dict[str, Any]) -> list[Sample | Status]:
    rx = Receiver(synchronised=True)
    msgs = rx.feed(bytes.fromhex(v["wire"]))
    assert rx.counters.errors == 0 and rx.counters.dropped_bytes == 0
    return msgs  # type: ignore[return-value]


def phase(r: SensorReading) -> str:
    return "F" if r.fault else "C" if r.configuring else "V" if r.valid else "N"


def test_the_vectors_cover_recovery_replug_and_commanded_reset() -> None:
    assert {"recovery_after_nack", "replug_after_unplug", "commanded_reset"} <= set(BY_NAME)


@pytest.mark.parametrize("v", SEQS, ids=[v["name"] for v in SEQS])
def test_frames_decode_to_the_vector_flags_and_driver_states(v: dict[str, Any]) -> None:
    got: list[dict[str, Any]] = []
    for m in decode(v):
        if isinstance(m, Status):
            got.append({"type": "status", "driver_state": [s.driver_state for s in m.sensors]})
        else:
            assert isinstance(m, Sample)
            got.append({"type": "sample", "seq": m.seq,
                        "flags": [s.flags for s in m.sensors]})
    assert got == v["messages"]
    assert b"".join(encode_message(m) for m in decode(v)).hex() == v["wire"]  # and back
    assert [m["flags"][v["sensor"]] for m in got if m["type"] == "sample"] == [
        s["flags"] for s in v["steps"]]


@pytest.mark.parametrize("v", SEQS, ids=[v["name"] for v in SEQS])
def test_stream_layer_reads_the_phases_and_reset_events(v: dict[str, Any]) -> None:
    tracker = SampleTracker()
    phases, reset_phases = "", []
    for k, m in enumerate(m for m in decode(v) if isinstance(m, Sample)):
        r = tracker.add(m, host_time=k * 0.01).sensors[v["sensor"]]
        assert not (r.fault and r.configuring)  # SPEC 3.1: never both
        if not phases or phases[-1] != phase(r):
            phases += phase(r)
        if r.reset_seen:
            reset_phases.append(phase(r))
    e = v["expect"]
    assert phases == e["phases"]
    assert tracker.stats().resets_seen[v["sensor"]] == e["reset_seen_samples"]
    assert tracker.stats().resets_seen[1 - v["sensor"]] == 0
    assert reset_phases == ([e["reset_seen_phase"]] if e["reset_seen_phase"] else [])
    assert tracker.stats().gaps == 0


@pytest.mark.parametrize("v", SEQS, ids=[v["name"] for v in SEQS])
def test_sample_flags_agree_with_status_driver_state(v: dict[str, Any]) -> None:
    """SPEC 3.1: the flags follow STATUS's driver_state. Backing off is FAULT; states 1-4
    are FAULT or CONFIGURING; running is never CONFIGURING."""
    ds = None
    for m in decode(v):
        if isinstance(m, Status):
            ds = DriverState(m.sensors[v["sensor"]].driver_state)
            continue
        f = Flag(m.sensors[v["sensor"]].flags)
        assert ds is not None
        if ds == DriverState.BACKING_OFF:
            assert Flag.FAULT in f
        elif ds == DriverState.RUNNING:
            assert Flag.CONFIGURING not in f
        else:
            assert (Flag.FAULT in f) != (Flag.CONFIGURING in f)
        if Flag.VALID in f:
            assert ds == DriverState.RUNNING


def _hand_fore(v: dict[str, Any]) -> tuple[list[int], list[int]]:
    samples = [m for m in decode(v) if isinstance(m, Sample)]
    return [s.sensors[0].flags for s in samples], [s.sensors[1].flags for s in samples]


def test_conformance_reset_judgment_passes_on_the_commanded_reset_vector() -> None:
    hand, fore = _hand_fore(BY_NAME["commanded_reset"])
    results = reset_flag_checks(hand, fore)
    assert results and all(r.ok for r in results), [r for r in results if not r.ok]


@pytest.mark.parametrize("breakage", ["no_reset_seen", "reset_seen_twice", "fault_too",
                                      "no_configuring"])
def test_conformance_reset_judgment_fails_on_broken_flags(breakage: str) -> None:
    hand, fore = _hand_fore(BY_NAME["commanded_reset"])
    r_seen = int(Flag.RESET_SEEN)
    if breakage == "no_reset_seen":
        hand = [f & ~r_seen for f in hand]
    elif breakage == "reset_seen_twice":
        hand = [f | r_seen if f & Flag.CONFIGURING else f for f in hand]
    elif breakage == "fault_too":
        hand = [f | Flag.FAULT if f & Flag.CONFIGURING else f for f in hand]
    else:
        hand = [f & ~int(Flag.CONFIGURING) for f in hand]
    assert not all(r.ok for r in reset_flag_checks(hand, fore))
