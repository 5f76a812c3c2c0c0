"""What only the ESP32 port does: its I2C bus clear (main.cpp i2c_recover) on the host
Arduino-ESP32 API, whose GPIOs read their pad only with the input buffer on."""

from __future__ import annotations

import re
import time
from pathlib import Path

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
