"""The fleet's bookkeeping without a network: ranges, order independence, shifts, and
the envelope's checks."""

from __future__ import annotations

import dataclasses
import json
import random
import time

import pytest
from fleet_helpers import Capture, FakeZ, session_calls

from ergoglove.fleet import protocol as p
from ergoglove.fleet.ledger import Ledger, RangeSet, Shifts
from ergoglove.fleet.station import StationPublisher


@pytest.fixture(scope="module")
def envelopes() -> list[p.Envelope]:
    """A real session's messages as a station encodes them."""
    z = FakeZ()
    s = StationPublisher(z, "plant", "s1", worker="w1")
    s._stop.set()  # no status/fault thread: only the session's messages
    for name, a, kw in session_calls():
        getattr(s, name)(*a, **kw)
    return [p.decode(None, d) for d in z.out]


def test_rangeset() -> None:
    r = RangeSet()
    for v in (5, 1, 2, 3, 9, 4):
        assert r.add(v)
    assert not r.add(3)
    assert r.to_json() == [[1, 5], [9, 9]]
    assert len(r) == 6 and r.missing() == 4  # 0, 6, 7, 8
    assert RangeSet(r.to_json()).to_json() == r.to_json()
    with pytest.raises(ValueError):
        RangeSet([[3, 1]])


def _totals(envs: list[p.Envelope]) -> Ledger:
    # the frames' count (tests/fleet/test_levels.py: the runs' count is the same)
    led = Ledger("plant", "s1", envs[0].boot, exposure="rula")
    for e in envs:
        led.add(e)
    return led


def test_order_duplicates_and_gaps(envelopes: list[p.Envelope]) -> None:
    ordered = _totals(envelopes)
    assert 11.0 < sum(ordered.level_s) < 12.05  # a 12 s session, counted once
    assert ordered.level_s[2] > 1.0 and ordered.decisions >= 1
    shuffled = list(envelopes)
    random.Random(4).shuffle(shuffled)
    led = _totals(shuffled + shuffled[:500])  # any order, some twice
    assert led.level_s == pytest.approx(ordered.level_s, abs=1e-9)
    assert led.decisions == ordered.decisions
    assert led.duplicates == 500 and led.gaps() == 0
    # A stretch lost for longer than MAX_INTERVAL_S (~1.5 s of frames) is a gap, and
    # not exposure (a shorter one is bridged at the level before it); what comes later
    # fills it in exactly.
    lost = [e for e in envelopes if not (e.channel == "rula" and 300 <= e.seq < 500)]
    holed = _totals(lost)
    assert holed.gaps() == 200
    assert sum(holed.level_s) < sum(ordered.level_s) - 1.0
    for e in envelopes:
        holed.add(e)
    assert holed.level_s == pytest.approx(ordered.level_s, abs=1e-9)
    assert holed.gaps() == 0


def test_ledger_round_trip(envelopes: list[p.Envelope]) -> None:
    half = len(envelopes) // 2
    led = _totals(envelopes[:half])
    back = Ledger.from_json(json.loads(json.dumps(led.to_json())), exposure="rula")
    for e in envelopes:  # the rest, and the first half again
        back.add(e)
    assert back.level_s == pytest.approx(_totals(envelopes).level_s, abs=1e-9)
    assert back.duplicates == half
    with pytest.raises(ValueError):
        Ledger.from_json({**led.to_json(), "tracks": {"glove": {"t": [2, 1]}}})


def test_shifts() -> None:
    sh = Shifts((6, 14, 22))
    day = 1_797_379_200  # 2026-12-16T00:00Z
    assert sh.label(day + 5 * 3600) == "2026-12-15T22"
    assert sh.label(day + 6 * 3600) == "2026-12-16T06"
    assert sh.label(day + 21 * 3600 + 3599) == "2026-12-16T14"
    # 10:00 UTC is 05:00 at UTC-5: still the night shift that began yesterday 18:00
    assert Shifts((6, 18), utc_offset_h=-5).label(day + 10 * 3600) == "2026-12-15T18"
    assert time.gmtime(day).tm_hour == 0
    # the label is kept per local hour: the same as computed afresh, at any offset
    rng = random.Random(7)
    for sh in (Shifts(), Shifts((0, 8, 16), 5.5), Shifts((7,), -3.25)):
        for _ in range(3000):
            w = day + rng.uniform(-40 * 86400, 40 * 86400)
            assert sh.label(w) == sh._label(w), (sh, w)


def test_decode_refuses() -> None:
    env = p.Envelope("plant", "s1", "w1", "b1", "fault", 3, 1.0,
                     {"t": 1.0, "kind": "sensor_fault", "active": True, "detail": "x"})
    assert p.decode(p.key("plant", "s1", "fault"), env.encode()) == env
    cases = {
        "key": (p.key("plant", "s2", "fault"), env.encode()),
        "channel": (p.key("plant", "s1", "rula"), env.encode()),
        "schema": (None, env.encode().replace(b'"sensor_fault"', b'"melted"')),
        "extra": (None, json.dumps({**env.to_json(), "x": 1}).encode()),
        "name": (None, json.dumps({**env.to_json(), "station": "a/*"}).encode()),
        "wildcard key": ("ergoglove/plant/*/fault", env.encode()),
    }
    for what, (k, data) in cases.items():
        with pytest.raises(p.PayloadError):
            p.decode(k, data)
            pytest.fail(what)


def test_capture_is_a_sink() -> None:
    c = Capture()
    c.step("x")
    assert c.calls == [("step", ("x",), {})]
    with pytest.raises(AttributeError):
        c.other  # noqa: B018


def test_killed_fleet_recording_still_summarises(tmp_path) -> None:
    from ergoglove.fleet.recording import FleetRecorder
    from ergoglove.fleet.summary import SummaryError, last_totals

    f = tmp_path / "fleet.mcap"
    rec = FleetRecorder(f, "plant")
    snap = {"site": "plant", "wall": 1.0, "shift": "x", "stations": [], "workers": [],
            "received": 7, "bad": 0}
    rec.totals(snap)
    rec.totals({**snap, "received": 8})
    size = f.stat().st_size  # never closed: as a killed service leaves it
    assert last_totals(f)["received"] == 8
    with f.open("r+b") as fh:  # a torn write at the end
        fh.seek(size)
        fh.write(b"\x05garbage")
    assert last_totals(f)["received"] == 8
    (tmp_path / "x.mcap").write_bytes(b"not mcap")
    with pytest.raises(SummaryError):
        last_totals(tmp_path / "x.mcap")


def test_rolling_window_and_shift_split(envelopes: list[p.Envelope]) -> None:
    """30 min of glove frames (0.5 s apart on the session clock, 1 s apart on the wall),
    AL1 for the first 15 min and AL3 after, across the 06:00 shift change: the window is
    the last 10 min at its 10 s resolution, the shifts split at the change."""
    base = next(e for e in envelopes if e.channel == "rula" and e.msg["kind"] == "glove")
    day = 1_797_379_200  # 2026-12-16T00:00Z
    w0 = day + 6 * 3600 - 900
    led = Ledger("plant", "s1", "b", "w")
    for i in range(1800):
        msg = {**base.msg, "t": 0.5 * i, "valid": True,
               "scores": {**base.msg["scores"], "action_level": 1 if i < 900 else 3}}
        assert led.add(dataclasses.replace(base, seq=i, wall=float(w0 + i), msg=msg))
    now = float(w0 + 1799)
    # intervals end at walls w0+1 .. w0+1799; the window keeps buckets from w0+1190 on
    assert led.window(now, 600.0) == pytest.approx([0, 0, 0, 610 * 0.5, 0])
    assert led.level_s == pytest.approx([0, 900 * 0.5, 0, 899 * 0.5, 0])
    assert led.by_shift["2026-12-15T22"] == pytest.approx([0, 899 * 0.5, 0, 0, 0])
    assert led.by_shift["2026-12-16T06"] == pytest.approx([0, 0.5, 0, 899 * 0.5, 0])
    led.prune(now, 700.0)  # what is older than the window's reach is forgotten...
    assert led.window(now, 600.0) == pytest.approx([0, 0, 0, 610 * 0.5, 0])
    assert sum(led.window(now, 1e9)) < sum(led.level_s)  # ...but not the totals
    assert led.level_s == pytest.approx([0, 900 * 0.5, 0, 899 * 0.5, 0])
