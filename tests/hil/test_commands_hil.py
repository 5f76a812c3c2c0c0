"""Every command round-trips; malformed commands get the exact NACK; timeouts are clear."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from hil_helpers import StartGlove, open_device, seq_gaps, wait_until

from ergoglove.device import DeviceTimeoutError, NackError
from ergoglove.protocol import (
    Ack,
    Cmd,
    Command,
    DriverState,
    Flag,
    Message,
    Nack,
    Offsets,
    Sensor,
    encode_frame,
)

VECTORS = Path(__file__).resolve().parents[2] / "protocol" / "vectors"
OFFS_HAND = Offsets(11, -22, 33, -44, 55, -66, 7, -8, 9, 1000, 600)
OFFS_FORE = Offsets(-101, 202, -303, 404, -505, 606, -7, 8, -9, 1000, 700)


def test_every_command_round_trips(start_glove: StartGlove, tmp_path: Path) -> None:
    store = tmp_path / "store"
    store.mkdir()
    glove = start_glove(store=store)
    dev, rec = open_device(glove.port)
    try:
        ident = dev.identify()
        assert ident.protocol_version == 1 and ident.rate_hz == 100
        assert ident.board_name == glove.board_name
        wait_until(lambda: not dev.stream.is_stale(), 5, "both sensors valid")
        assert [s.chip_id for s in dev.identify().sensors] == [0xA0, 0xA0]

        st = dev.get_status()
        assert st.streaming == 1
        assert [s.driver_state for s in st.sensors] == [DriverState.RUNNING] * 2

        # STOP: no samples, seq does not advance; START: resumes without a gap
        dev.stop()
        time.sleep(0.05)
        n = len(rec.samples)
        time.sleep(0.3)
        assert len(rec.samples) == n
        assert dev.get_status().streaming == 0
        last = rec.samples[-1].seq
        dev.start()
        wait_until(lambda: len(rec.samples) > n + 5, 2, "samples after START")
        assert rec.samples[n].seq == (last + 1) % 65536
        assert seq_gaps(rec.snapshot()) == []

        # SET_RATE: the device period follows, then back to 100 Hz
        dev.set_rate(25)
        time.sleep(0.05)
        k = len(rec.samples)
        wait_until(lambda: len(rec.samples) > k + 10, 2, "samples at 25 Hz")
        s = rec.snapshot()[k + 1 : k + 10]
        dts = sorted(b.t_us - a.t_us for a, b in zip(s, s[1:], strict=False))
        # On a 40 ms grid: a sample the OS (or QEMU) started late shortens the step to the
        # next one, on time again, so single steps vary; none is near the old 10 ms, and
        # the typical one is the period.
        assert dts[0] > 25_000, dts
        assert 39_000 <= dts[len(dts) // 2] <= 41_000, dts
        assert dev.identify().rate_hz == 25
        dev.set_rate(100)

        # SET_PLACEMENT shows in IDENTIFY
        dev.set_placement(Sensor.FOREARM, 5)
        assert [s.placement for s in dev.identify().sensors] == [1, 5]

        # offsets: write, read back, save both, and a new glove on the same store loads them
        dev.write_offsets(Sensor.HAND, OFFS_HAND)
        dev.write_offsets("forearm", OFFS_FORE)
        assert dev.read_offsets(Sensor.HAND) == OFFS_HAND
        assert dev.read_offsets(Sensor.FOREARM) == OFFS_FORE
        saved = dev.save_offsets()
        assert saved == {Sensor.HAND: OFFS_HAND, Sensor.FOREARM: OFFS_FORE}
        assert dev.save_offsets(Sensor.HAND) == {Sensor.HAND: OFFS_HAND}

        # RESET_SENSOR: ACK when it runs again (CONFIGURING meanwhile), offsets re-applied.
        # A commanded reset is a reset: RESET_SEEN in exactly one SAMPLE (SPEC 3.1).
        # Every command above switched the chips through CONFIG mode, and a BNO055's first
        # fused output after NDOF may take up to ~1 s (docs/bno055-model.md): wait for both.
        wait_until(lambda: all(s.hand.valid and s.forearm.valid for s in rec.snapshot()[-5:]),
                   3, "both sensors valid again")
        k = len(rec.samples)
        t0 = time.monotonic()
        dev.reset_sensor(Sensor.HAND)
        assert time.monotonic() - t0 > 0.5  # the BNO055 reboot takes 650 ms
        after = rec.snapshot()[k:]
        assert sum(1 for s in after if s.hand.flags & Flag.RESET_SEEN) == 1
        assert sum(1 for s in after if s.hand.configuring) >= 50
        assert any(not s.hand.valid for s in after)
        assert all(s.forearm.valid for s in after)
        assert dev.read_offsets(Sensor.HAND) == OFFS_HAND
        assert seq_gaps(rec.snapshot()) == []
    finally:
        dev.close()
    glove.stop()

    glove2 = start_glove(store=store)
    dev2, _ = open_device(glove2.port)
    try:
        wait_until(lambda: not dev2.stream.is_stale(), 5, "sensors up")
        assert dev2.read_offsets(Sensor.HAND) == OFFS_HAND
        assert dev2.read_offsets(Sensor.FOREARM) == OFFS_FORE
    finally:
        dev2.close()


def test_malformed_commands_get_their_nacks(start_glove: StartGlove) -> None:
    vectors = json.loads((VECTORS / "invalid_commands.json").read_text())["vectors"]
    glove = start_glove()
    dev, _ = open_device(glove.port)
    answers: list[Message] = []
    cv = threading.Condition()

    def on_msg(m: Message, t: float) -> None:
        if isinstance(m, Ack | Nack):
            with cv:
                answers.append(m)
                cv.notify()

    dev.stream.add_message_callback(on_msg)
    try:
        assert dev.stream.wait_synchronised(2)
        for v in vectors:
            if v["response_frame"].startswith("01050000"):
                time.sleep(0.1)  # BAD_FRAME NACKs are rate-limited to 10/s (SPEC 3.5)
            with cv:
                answers.clear()
            # a lone delimiter first: every vector starts from a clean receiver state
            dev.stream.send(b"\x00" + bytes.fromhex(v["wire"]))
            with cv:
                assert cv.wait_for(lambda: bool(answers), 1.0), f"{v['name']}: no answer"
                time.sleep(0.02)
                got = list(answers)
            assert len(got) == 1, f"{v['name']}: {got}"
            nack = got[0]
            assert isinstance(nack, Nack), f"{v['name']}: {nack}"
            assert encode_frame(5, nack.body()).hex() == v["response_frame"], v["name"]
        # the device still works after all that
        assert dev.identify().board_name == glove.board_name
    finally:
        dev.close()


def test_nack_error_and_timeouts_are_clear(start_glove: StartGlove) -> None:
    glove = start_glove(faults=["hand:unplug:0.0"])
    dev, _ = open_device(glove.port)
    try:
        # an unplugged sensor: NACK SENSOR_UNAVAILABLE, carried by NackError
        with pytest.raises(NackError) as ei:
            dev.read_offsets(Sensor.HAND, timeout=4)
        assert ei.value.error == "SENSOR_UNAVAILABLE" and ei.value.detail == 0
        assert ei.value.command == Cmd.READ_OFFSETS
        assert "SENSOR_UNAVAILABLE" in str(ei.value) and "hand" in str(ei.value)
        # a glove that stops answering (SIGSTOP): a TimeoutError subclass, then recovery
        pid = getattr(glove, "pid", None)
        assert pid is not None, "this launcher cannot freeze the glove"
        os.kill(pid, signal.SIGSTOP)
        try:
            t0 = time.monotonic()
            with pytest.raises(DeviceTimeoutError) as te:
                dev.identify(timeout=0.3)
            assert isinstance(te.value, TimeoutError)
            assert 0.3 <= time.monotonic() - t0 < 1.0
            assert "IDENTIFY" in str(te.value)
        finally:
            os.kill(pid, signal.SIGCONT)
        assert dev.identify(timeout=2).board_name == glove.board_name
        assert dev.request(Command.get_status).command == Cmd.GET_STATUS
    finally:
        dev.close()
