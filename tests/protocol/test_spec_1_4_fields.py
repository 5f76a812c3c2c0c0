"""SPEC 1.4 fields appended to STATUS and IDENTIFY: a 1.0 body still decodes (the new
fields read 0), a 1.4 body carries them, and a 1.0 receiver's view (the first bytes) is
unchanged."""

from __future__ import annotations

import json
from pathlib import Path

from ergoglove.protocol import ClockSource, SensorHealth, parse_identify, parse_status

VECTORS = Path(__file__).resolve().parents[2] / "protocol" / "vectors" / "messages.json"


def _vector(name: str) -> dict:
    doc = json.loads(VECTORS.read_text())
    return next(v for v in doc["device_to_host"] if v["name"] == name)


def test_status_1_4_fields_decode() -> None:
    st = parse_status(bytes.fromhex(_vector("status_spec_1_4")["body"]))
    assert len(bytes.fromhex(_vector("status_spec_1_4")["body"])) == 44  # with nacks_suppressed
    assert st.sensors[1].backoff_count == 513
    assert st.sensors[1].health == SensorHealth.POWER_CYCLE_NEEDED | SensorHealth.PERSISTENT_ERROR
    assert st.clock_source == ClockSource.HSI_HSE_FAILED


def test_status_1_0_body_still_decodes() -> None:
    body = bytes.fromhex(_vector("status_spec_1_4")["body"])
    new, old = parse_status(body), parse_status(body[:35])
    assert old.sensors[1].i2c_errors == new.sensors[1].i2c_errors == 70000
    assert old.sensors[1].backoff_count == 0 and old.sensors[1].health == 0
    assert old.clock_source == 0 and old.nacks_suppressed is None
    mid = parse_status(body[:42])  # health fields, no nacks_suppressed
    assert mid.clock_source == new.clock_source and mid.nacks_suppressed is None
    assert new.nacks_suppressed is not None


def test_identify_1_4_fields_after_the_name() -> None:
    body = bytes.fromhex(_vector("identify_spec_1_4")["body"])
    ident = parse_identify(body)
    assert ident.board_name == "glove-sim"
    assert [s.health for s in ident.sensors] == [0, SensorHealth.POWER_CYCLE_NEEDED]
    old = parse_identify(body[:-3])
    assert old.board_name == "glove-sim"
    assert [s.health for s in old.sensors] == [0, 0] and old.clock_source == 0
    assert ident.clock_source == ClockSource.HSI
