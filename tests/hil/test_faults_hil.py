"""Fault injection on the hand sensor: the forearm streams on without a gap, the fault
shows in flags and STATUS, and recovery re-applies the offsets written before."""

from __future__ import annotations

import time

import pytest
from hil_helpers import StartGlove, open_device, seq_gaps, wait_until

from ergoglove.protocol import DriverState, Flag, Offsets, Sensor, SensorHealth

# After the set-up: sensors up (a BNO055 may take 0.75 s to boot and 1 s more to its first
# fused output, docs/bno055-model.md), offsets written and read back.
FAULT_AT, FAULT_FOR = 2.8, 1.0
OFFS = Offsets(120, -230, 340, -450, 560, -670, 3, -4, 5, 1000, 640)


@pytest.mark.parametrize("kind", ["nack", "stuck", "zeros", "reset", "unplug", "syserr"])
def test_fault_on_one_sensor(start_glove: StartGlove, kind: str) -> None:
    spec = f"hand:{kind}:{FAULT_AT}" + ("" if kind == "reset" else f":{FAULT_FOR}")
    glove = start_glove(faults=[spec])
    t_start = time.monotonic()
    dev, rec = open_device(glove.port)
    try:
        wait_until(lambda: not dev.stream.is_stale(), FAULT_AT - 0.4, "both sensors valid")
        dev.write_offsets(Sensor.HAND, OFFS)
        assert dev.read_offsets(Sensor.HAND) == OFFS
        assert time.monotonic() - t_start < FAULT_AT - 0.2, "set-up took too long"
        n_before = len(rec.samples)
        st_before = dev.get_status()

        # wait for the fault to show, then for the hand to be valid again for a while
        wait_until(lambda: any(not s.hand.valid for s in rec.snapshot()[n_before:]),
                   FAULT_AT + 1.5, "the fault in the hand's flags")

        def recovered() -> bool:
            tail = rec.snapshot()[-30:]
            return (time.monotonic() - t_start > FAULT_AT + FAULT_FOR
                    and len(tail) == 30 and all(s.hand.valid for s in tail))
        wait_until(recovered, 12, "the hand sensor to recover")
        offsets_after = dev.read_offsets(Sensor.HAND)
        n_status = len(rec.statuses)
        wait_until(lambda: len(rec.statuses) > n_status, 2.0, "one more STATUS")
        status_seen = [st for _, st in rec.statuses]
    finally:
        dev.close()

    samples = rec.snapshot()
    during = samples[n_before:]
    # the forearm never missed a beat: no seq gap, valid in every sample
    assert seq_gaps(samples) == []
    assert all(s.forearm.valid for s in during)
    assert all(s.forearm.flags == Flag.VALID for s in during)
    # the fault shows in the hand's flags
    bad = [s for s in during if not s.hand.valid]
    assert bad, "no invalid hand sample"
    flags_union = 0
    for s in during:
        flags_union |= s.hand.flags
    if kind in ("nack", "stuck", "unplug"):
        assert flags_union & Flag.FAULT, f"FAULT never set: {flags_union:#x}"
    if kind == "reset":
        assert sum(1 for s in during if s.hand.reset_seen) == 1
    assert all(s.hand.quat == (0.0, 0.0, 0.0, 0.0) for s in bad)
    # ... and in STATUS: the hand's driver left RUNNING or counted errors / re-inits
    h0 = st_before.sensors[0]
    hand_states = [st.sensors[0] for st in status_seen]
    assert any(h.driver_state != DriverState.RUNNING or h.i2c_errors > h0.i2c_errors
               or h.reinit_count > h0.reinit_count for h in hand_states), hand_states
    assert all(st.sensors[1].driver_state == DriverState.RUNNING for st in status_seen)
    final = status_seen[-1].sensors[0]
    assert final.driver_state == DriverState.RUNNING
    if kind in ("reset", "unplug", "zeros", "stuck", "syserr"):
        assert final.reinit_count > h0.reinit_count  # re-initialised: offsets restored
    # recovery re-applied the offsets written before the fault
    assert offsets_after == OFFS


def test_wedged_and_persistent_error_are_reported(start_glove: StartGlove) -> None:
    """The hand chip stops answering until its power is cycled (an unplug and replug
    cures it); the forearm chip reports a system error at every initialisation for 4 s.
    STATUS says which: POWER_CYCLE_NEEDED for the hand, PERSISTENT_ERROR with a growing,
    counted back-off for the forearm (not a re-initialisation every 40 ms), one RESET_SEEN
    for the forearm's episode, and both recover."""
    wedge_at, err_for, replug_at = FAULT_AT, 4.0, FAULT_AT + 5.0
    glove = start_glove(faults=[f"hand:wedged:{wedge_at}", f"forearm:syserr:{FAULT_AT}:{err_for}",
                                f"hand:unplug:{replug_at}:0.2"])
    t_start = time.monotonic()
    dev, rec = open_device(glove.port)
    try:
        wait_until(lambda: not dev.stream.is_stale(), FAULT_AT - 0.4, "both sensors valid")
        n_before = len(rec.samples)

        def hand_health() -> int:
            return rec.statuses[-1][1].sensors[0].health if rec.statuses else 0
        wait_until(lambda: hand_health() & SensorHealth.POWER_CYCLE_NEEDED, replug_at - 0.5
                   - (time.monotonic() - t_start), "POWER_CYCLE_NEEDED in STATUS")
        during = [st for _, st in rec.statuses]

        def recovered() -> bool:
            tail = rec.snapshot()[-30:]
            return (time.monotonic() - t_start > replug_at and len(tail) == 30
                    and all(s.hand.valid and s.forearm.valid for s in tail))
        wait_until(recovered, 8, "both sensors to recover")
        n_status = len(rec.statuses)
        wait_until(lambda: len(rec.statuses) > n_status, 2.0, "one more STATUS")
        final = dev.get_status()
        ident = dev.identify()
    finally:
        dev.close()
    samples = rec.snapshot()[n_before:]
    assert seq_gaps(rec.snapshot()) == []
    fore = [st.sensors[1] for st in during]
    assert any(f.health & SensorHealth.PERSISTENT_ERROR for f in fore), fore
    assert max(f.backoff_count for f in fore) >= 3
    assert max(f.reinit_count for f in fore) <= 10  # backed off, not hammered
    assert sum(1 for s in samples if s.forearm.reset_seen) == 1
    assert any(s.forearm.flags & Flag.FAULT for s in samples)
    assert any(s.hand.flags & Flag.FAULT for s in samples)
    # after the replug and the removed cause: running, flags cleared, IDENTIFY agrees
    assert [s.driver_state for s in final.sensors] == [DriverState.RUNNING] * 2
    assert [s.health for s in final.sensors] == [0, 0]
    assert [s.health for s in ident.sensors] == [0, 0]
