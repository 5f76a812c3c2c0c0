"""What only the ESP32 port does: its I2C bus clear (main.cpp i2c_recover) on the host
Arduino-ESP32 API, whose GPIOs read their pad only with the input buffer on."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from conftest import SIM_ESP32, TIMING_SEED, GloveOptions, _built, esp32_launcher
from hil_helpers import open_device, wait_until


def test_bus_clear_sees_sda_released(tmp_path: Path) -> None:
    """The hand bus hangs (the chip holds SDA low) for 1 s. The bus clear must see SDA
    come free after the first SCL pulse -- which it cannot with OUTPUT_OPEN_DRAIN alone,
    whose input buffer is off on Arduino-ESP32 2.0.x (it then pulses nine times blind) --
    and the sensor must stream again."""
    _built(SIM_ESP32, "glove-sim-esp32")
    glove = esp32_launcher(GloveOptions(faults=["hand:stuck:2.8:1.0"], timing_seed=TIMING_SEED),
                           tmp_path)
    t0 = time.monotonic()
    try:
        dev, rec = open_device(glove.port)
        try:
            wait_until(lambda: time.monotonic() - t0 > 4.0
                       and all(s.hand.valid for s in rec.snapshot()[-30:]), 12,
                       "the hand sensor to recover")
        finally:
            dev.close()
        err = glove.sim.stderr_text()
    finally:
        glove.stop()
    clears = re.findall(r"bus 0 clear: (\d+) SCL pulses, SDA read released: (\w+)", err)
    assert clears, err
    # while the fault holds, SDA stays low: nine pulses and a STOP (10 SCL rises), not seen
    # released; the first clear after it ends sees SDA free after one pulse (+ the STOP)
    assert clears[-1] == ("2", "yes"), clears
    assert all(seen == "no" for _, seen in clears[:-1]), clears
    # the latches go high before the pins become outputs: no low glitch, no false START
    assert "glitch" not in err, err


def test_can_through_slcan(tmp_path: Path) -> None:
    """main.cpp's TWAI code on the host API, the pty a SLCAN adapter on its bus: samples
    stream over CAN, IDENTIFY and offsets round-trip (command segments in, answer
    segments out), and a command for node 2 gets no answer. (That the TWAI acceptance
    filter is what stops it is not shown: the core ignores other nodes' ids as well.)"""
    import subprocess

    from ergoglove.canbus import CanTransport
    from ergoglove.device import Device, DeviceTimeoutError
    from ergoglove.protocol import Offsets
    from ergoglove.stream import GloveStream

    _built(SIM_ESP32, "glove-sim-esp32")
    link = tmp_path / "slcan"
    proc = subprocess.Popen([str(SIM_ESP32), "--pty", "--slcan", "--link", str(link),
                             "--timing-seed", str(TIMING_SEED)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    try:
        assert "SLCAN" in proc.stdout.readline()
        t = CanTransport("slcan", str(link), 500_000, node=1)
        stream = GloveStream(t, stale_after=0.2).start()
        dev = Device(stream, timeout=1.0)
        try:
            got = stream.wait_for_sample(lambda s: s.hand.valid and s.forearm.valid, 6.0)
            assert got.hand.valid
            ident = dev.identify()
            assert ident.node_id == 1 and ident.board_name == "esp32"
            # Many segmented round trips: each WRITE_OFFSETS is six frames in a burst, which
            # the host layer once parsed out of order when an SLCAN answer re-entered its
            # reader (about 1 command in 12 lost or NACKed BAD_VALUE 3)
            for k in range(12):
                offs = Offsets.from_bytes(bytes((40 + k + i) % 256 for i in range(22)))
                dev.write_offsets("hand", offs)
                assert dev.read_offsets("hand") == offs, k
        finally:
            stream.close()
        assert t.counters.malformed == 0
        t2 = CanTransport("slcan", str(link), 500_000, node=2)
        stream2 = GloveStream(t2, stale_after=0.2).start()
        try:
            with pytest.raises(DeviceTimeoutError):
                Device(stream2, timeout=0.5).identify()
        finally:
            stream2.close()
    finally:
        proc.terminate()
        proc.wait(5)


@pytest.mark.parametrize("option", [["--rate", "0"], ["--rate", "101"], ["--seq0", "65536"],
                                    ["--seq0", "-1"], ["--link-drop", "1.5"],
                                    ["--link-drop", "1.5:"], ["--link-drop", "x:1"],
                                    ["--truth", "/nonexistent-dir/truth.txt"]])
def test_bench_options_reject_bad_values(option: list[str], tmp_path: Path) -> None:
    """The host layer's --rate/--seq0/--link-drop/--truth: a bad value is one clear line
    on stderr and an exit before anything is served."""
    import subprocess

    _built(SIM_ESP32, "glove-sim-esp32")
    r = subprocess.run([str(SIM_ESP32), "--pty", "--link", str(tmp_path / "pty"), *option],
                       capture_output=True, text=True, timeout=10)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and option[0] in lines[0], r.stderr
    assert "serving" not in r.stdout
