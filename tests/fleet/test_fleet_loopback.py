"""Stations and the fleet service as Zenoh peers in one process, on 127.0.0.1."""

from __future__ import annotations

import json

import pytest
import zenoh
from fleet_helpers import (
    fleet_session,
    free_port,
    replay_into,
    session_calls,
    station_session,
    wait_until,
)

from ergoglove.fleet import protocol as p
from ergoglove.fleet.ledger import Ledger
from ergoglove.fleet.recording import FleetRecorder
from ergoglove.fleet.report import load_fleet
from ergoglove.fleet.service import FleetService
from ergoglove.fleet.station import StationPublisher
from ergoglove.fleet.zconfig import Security

SITE = "plant"


def data_counts(ledgers: list[Ledger]) -> dict[str, int]:
    """Messages per counted session channel (status and faults keep coming after the
    data; samples, skeleton and angles are not subscribed to by default)."""
    out: dict[str, int] = {}
    for led in ledgers:
        for c, r in led.seen.items():
            if c in ("levels", "decisions", "robot"):
                out[c] = out.get(c, 0) + len(r)
    return out


def caught_up(fleet: FleetService, name: str, own: Ledger) -> bool:
    """The fleet holds (live or recovered) every counted message ``name`` sent."""
    st = fleet.stations.get(name)
    leds = [] if st is None else [led for led in list(st.boots.values())
                                  if led.boot == own.boot]
    return data_counts(leds) == data_counts([own])


def _same_counts(fleet_ledgers: list[Ledger], own: Ledger) -> None:
    """The fleet counted exactly what the station published: every message once."""
    assert len(fleet_ledgers) == 1
    got = fleet_ledgers[0]
    assert got.boot == own.boot
    assert data_counts([got]) == data_counts([own])
    assert got.level_s == pytest.approx(own.level_s, abs=1e-9)
    assert got.decisions == own.decisions
    assert got.gaps() == 0


@pytest.fixture
def port() -> int:
    return free_port()


def test_two_stations_never_mix(port: int) -> None:
    fz = fleet_session(port)
    fleet = FleetService(fz, SITE)
    za, zb = station_session(port), station_session(port)
    calls = session_calls()
    try:
        a = StationPublisher(za, SITE, "press-1", worker="w-anna")
        b = StationPublisher(zb, SITE, "press-2", worker="w-ben")
        assert wait_until(lambda: len([s for s in fleet.stations.values() if s.online]) == 2)
        replay_into(a, calls)  # all of the session
        replay_into(b, calls[: len(calls) // 3])  # a third of it: different totals
        assert wait_until(lambda: caught_up(fleet, "press-1", a.ledger)
                          and caught_up(fleet, "press-2", b.ledger), 30), (
            fleet.station_totals(), a.published, b.published)
        a.close()
        b.close()
        assert wait_until(lambda: not any(s.online for s in fleet.stations.values()))
        st = fleet.stations
        assert set(st) == {"press-1", "press-2"}
        _same_counts(list(st["press-1"].boots.values()), a.ledger)
        _same_counts(list(st["press-2"].boots.values()), b.ledger)
        assert a.ledger.level_s != pytest.approx(b.ledger.level_s)
        workers = {t.name: t for t in fleet.worker_totals()}
        assert set(workers) == {"w-anna", "w-ben"}
        assert workers["w-anna"].level_s == pytest.approx(a.ledger.level_s)
        # 12 s of session: scored ~12 s, never more (one time base, each second once)
        assert 9.0 < sum(workers["w-anna"].level_s[1:]) <= sum(workers["w-anna"].level_s)
        assert sum(workers["w-anna"].level_s) < 12.05
        assert workers["w-ben"].decisions == b.ledger.decisions
        assert fleet.bad == 0
    finally:
        fleet.close()
        for z in (za, zb, fz):
            z.close()


def test_station_restart_counted_once_per_boot(port: int) -> None:
    fz = fleet_session(port)
    fleet = FleetService(fz, SITE)
    calls = session_calls()[:1500]
    own = []
    try:
        for _ in range(2):  # the same station started twice: two boots
            z = station_session(port)
            s = StationPublisher(z, SITE, "weld-3", worker="w-cho")
            assert wait_until(lambda: "weld-3" in fleet.stations
                              and fleet.stations["weld-3"].online)
            replay_into(s, calls)
            assert wait_until(lambda s=s: caught_up(fleet, "weld-3", s.ledger), 30)
            s.close()
            z.close()
            own.append(s.ledger)
            assert wait_until(lambda: not fleet.stations["weld-3"].online)
        st = fleet.stations["weld-3"]
        assert st.restarts == 1 and st.left == 2
        assert set(st.boots) == {own[0].boot, own[1].boot}
        total = fleet.station_totals()[0]
        assert total.level_s == pytest.approx(
            [x + y for x, y in zip(own[0].level_s, own[1].level_s, strict=True)])
        # Recovery asked the new boot for its history too: what came twice was refused.
        assert data_counts(list(st.boots.values())) == data_counts(own)
        assert total.gaps == 0
    finally:
        fleet.close()
        fz.close()


def test_restarted_fleet_rebuilds_its_totals(port: int, tmp_path) -> None:
    calls = session_calls()
    zs = station_session(port)
    s = StationPublisher(zs, SITE, "pack-7", worker="w-dee")
    fz = fleet_session(port)
    fleet = FleetService(fz, SITE)
    try:
        assert wait_until(lambda: "pack-7" in fleet.stations and fleet.stations["pack-7"]
                          .online)
        replay_into(s, calls[: len(calls) // 2])
        assert wait_until(lambda: fleet.received > 10)  # level runs, decisions, status
        fleet.close()
        fz.close()  # the fleet service goes down; the station keeps working
        replay_into(s, calls[len(calls) // 2:])
        fz = fleet_session(port)
        rec = FleetRecorder(tmp_path / "after.mcap", SITE)
        fleet = FleetService(fz, SITE, recorder=rec)
        assert wait_until(lambda: "pack-7" in fleet.stations
                          and fleet.stations["pack-7"].recovered == 1, 10)
        assert wait_until(lambda: data_counts(list(fleet.stations["pack-7"].boots.values()))
                          == data_counts([s.ledger]), 30)
        got = fleet.station_totals()[0]
        # Everything the station counted while the fleet was down is back, once.
        assert got.level_s == pytest.approx(s.ledger.level_s, abs=1e-6)
        assert got.decisions == s.ledger.decisions
        assert got.gaps == 0
        assert sum(got.level_s[1:]) > 9.0
        # ...and in the new service's recording too (the station's history gave it
        # back), so a report of that file alone has the same seconds.
        fleet.close()
        rec.totals(fleet.snapshot())
        rec.close()
        d = load_fleet(tmp_path / "after.mcap")
        assert d.level_s("pack-7") == pytest.approx(s.ledger.level_s, abs=1e-6)
        assert len(d.decisions_of("pack-7")) == s.ledger.decisions
    finally:
        s.close()
        fleet.close()
        zs.close()
        fz.close()


def test_bad_payloads_refused_counted_and_survived(port: int) -> None:
    fz = fleet_session(port)
    fleet = FleetService(fz, SITE)
    z = station_session(port)
    try:
        s = StationPublisher(z, SITE, "cut-1")
        assert wait_until(lambda: "cut-1" in fleet.stations and fleet.stations["cut-1"]
                          .online)
        k = p.key(SITE, "cut-1", "levels")  # a counted channel
        good = p.Envelope(SITE, "cut-1", "", "b00", "fault", 0, 1.0,
                          {"t": 1.0, "kind": "glove_silent", "active": True, "detail": ""})
        bad = [b"\xff\xfe", b"[]", b'{"format":"ergoglove-fleet","v":2}',
               json.dumps({**good.to_json(), "v": 1, "seq": -1}).encode(),
               b"{" * 100_000,  # nesting bomb
               b" " * (p.MAX_PAYLOAD + 1),
               good.encode().replace(b'"detail":""', b'"detail":NaN'),
               good.encode()]  # a fault envelope published on the levels key
        fleet_bad0 = fleet.bad
        block = {"congestion_control": zenoh.CongestionControl.BLOCK}  # none dropped
        for payload in bad:
            z.put(k, payload, **block)
        z.put(p.key(SITE, "cut-1", "fault"), json.dumps(
            {**good.to_json(), "station": "cut-2"}).encode(), **block)  # another's name
        assert wait_until(lambda: fleet.bad - fleet_bad0 >= len(bad) + 1, 20), (
            fleet.bad_reasons)
        assert fleet.bad - fleet_bad0 == len(bad) + 1
        z.put(p.key(SITE, "cut-1", "fault"), good.encode())
        assert wait_until(lambda: "b00" in fleet.stations["cut-1"].boots)
        assert fleet.stations["cut-1"].boots["b00"].faults == 1
        assert set(fleet.stations) == {"cut-1"}
        s.close()
    finally:
        fleet.close()
        z.close()
        fz.close()


def _acl(tmp_path, stations: dict[str, str]) -> Security:
    d = tmp_path / "users.txt"
    d.write_text("".join(f"{u}:pw-{u}\n" for u in stations) + "fleet:pw-fleet\n")
    return Security(user="fleet", password="pw-fleet", dictionary_file=str(d),
                    acl_stations=stations)


def test_unauthorised_publisher_refused(port: int, tmp_path) -> None:
    sec = _acl(tmp_path, {"press-1": "press-1", "press-2": "press-2"})
    fz = fleet_session(port, sec)
    fleet = FleetService(fz, SITE)
    z1 = station_session(port, Security(user="press-1", password="pw-press-1"))
    intruder = station_session(port, Security(user="mallory", password="guess"))
    try:
        s1 = StationPublisher(z1, SITE, "press-1", worker="w-anna")
        assert wait_until(lambda: "press-1" in fleet.stations
                          and fleet.stations["press-1"].online)
        # press-1 writing press-2's keys, with a perfectly valid envelope: Zenoh's
        # access control drops it at the fleet's ingress.
        forged = p.Envelope(SITE, "press-2", "w-ben", "f0f0", "fault", 0, 1.0,
                            {"t": 1.0, "kind": "glove_silent", "active": True,
                             "detail": "forged"})
        z1.put(p.key(SITE, "press-2", "fault"), forged.encode())
        intruder.put(p.key(SITE, "press-1", "fault"), forged.encode())
        replay_into(s1, session_calls()[:300])
        assert wait_until(lambda: caught_up(fleet, "press-1", s1.ledger), 30)
        assert "press-2" not in fleet.stations
        assert set(fleet.stations["press-1"].boots) == {s1.boot}
        s1.close()
    finally:
        fleet.close()
        for z in (z1, intruder, fz):
            z.close()


def test_station_answers_queries(port: int) -> None:
    fz = fleet_session(port)
    z = station_session(port)
    try:
        s = StationPublisher(z, SITE, "qa-1", worker="w-eve", identity={"glove": "sim"},
                             settings={"scoring": {"x": 1}}, calibration={"person": "eve"})
        replay_into(s, session_calls()[:400])

        def ask(what: str, params: str = "") -> list[bytes]:
            sel = p.query_key(SITE, "qa-1", what) + (f"?{params}" if params else "")
            # NONE: the default consolidation keeps only the last reply of a key, and a
            # history of more than one chunk (both arms' /rula) is several replies
            return [r.ok.payload.to_bytes() for r in fz.get(
                sel, timeout=2, consolidation=zenoh.ConsolidationMode.NONE) if r.ok]

        assert wait_until(lambda: ask("identity"), 3)
        ident = json.loads(ask("identity")[0])
        assert ident["boot"] == s.boot and ident["glove"] == "sim"
        assert json.loads(ask("settings")[0]) == {"scoring": {"x": 1}}
        assert json.loads(ask("calibration")[0]) == {"person": "eve"}
        hist = [e for c in ask("history", "channels=rula") for e in json.loads(c)]
        assert hist and {e["channel"] for e in hist} == {"rula"}
        assert [e["seq"] for e in hist] == list(range(len(hist)))
        assert len(ask("history", "seconds=0;channels=rula")[0]) <= 2 + 1500
        led = Ledger.from_json(json.loads(ask("ledger")[0]))
        assert led.level_s == pytest.approx(s.ledger.level_s)
        s.close()
    finally:
        z.close()
        fz.close()
