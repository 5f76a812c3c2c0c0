"""Sentences of issue 20 that no other test showed: a station's faults on the wire
(raised and cleared), a station that returns after a cut link is backfilled from its
history, a quiet station shown silent, and the terminal view."""

from __future__ import annotations

import dataclasses
import json
import os
import threading
from pathlib import Path
from typing import Any

import pytest
from fleet_helpers import (
    FakeZ,
    endpoint,
    fleet_session,
    free_port,
    replay_into,
    run_cli,
    session_calls,
    station_session,
    wait_until,
)
from rich.console import Console

from ergoglove.fleet import protocol as p
from ergoglove.fleet.service import FleetService
from ergoglove.fleet.station import GLOVE_SILENT_S, StationPublisher
from ergoglove.fleet.view import render

SITE = "plant"
GLOVE_SIM = Path(__file__).resolve().parents[2] / "build" / "glove-sim"
_FAULT_FLAG = 0x02  # SPEC: SENSOR flags bit 1, the BNO055 reported a fault


def _faults(z: FakeZ) -> list[tuple[str, bool]]:
    out = []
    for d in z.out:
        env = json.loads(d)
        if env["channel"] == "fault":
            out.append((env["msg"]["kind"], env["msg"]["active"]))
    return out


def test_station_raises_and_clears_every_fault_kind() -> None:
    z = FakeZ()
    now = [100.0]
    counters = {"crc_errors": 0}
    sk_error = [""]
    s = StationPublisher(z, SITE, "f-1", mono=lambda: now[0], counters=lambda: counters,
                         skeleton_error=lambda: sk_error[0])
    s._stop.set()  # the checks are driven by hand below, on the fake clock
    s._thread.join()
    z.out.clear()
    s.check_faults()
    assert _faults(z) == []  # just started: not silent yet
    now[0] += GLOVE_SILENT_S + 0.1
    s.check_faults()
    assert _faults(z) == [("glove_silent", True)]
    sample = next(a[0] for name, a, _ in session_calls() if name == "sample")
    assert _FAULT_FLAG & sample.hand.flags == 0
    broken = dataclasses.replace(sample, hand=dataclasses.replace(
        sample.hand, flags=sample.hand.flags | _FAULT_FLAG))
    assert broken.hand.fault
    s.sample(broken, 1.0)
    counters["crc_errors"] = 3
    sk_error[0] = "camera: no frames"
    s.check_faults()
    assert _faults(z)[1:] == [("glove_silent", False), ("sensor_fault", True),
                              ("decoder_errors", True), ("skeleton_error", True)]
    s.check_faults()
    assert len(_faults(z)) == 5  # each once, not at every check
    s.sample(sample, 1.01)
    sk_error[0] = ""
    now[0] += 1.1  # no new decoder error for a second: cleared
    s.sample(sample, 1.02)
    s.check_faults()
    assert _faults(z)[5:] == [("sensor_fault", False), ("decoder_errors", False),
                              ("skeleton_error", False)]
    assert s.status()["faults"] == []
    s._stop.clear()  # (close() is a no-op once stopped)
    s.close("stopped")
    assert _faults(z)[-1] == ("session_ended", True)
    for d in z.out:  # every one as the fleet accepts it
        p.decode(None, d)


class _Cut:
    """A publisher whose link is cut: the put goes nowhere."""

    def put(self, data: bytes) -> None:
        pass


def test_returning_station_is_backfilled_from_its_history() -> None:
    port = free_port()
    fz = fleet_session(port)
    fleet = FleetService(fz, SITE)
    z = station_session(port)
    calls = session_calls()[:1200]
    try:
        s = StationPublisher(z, SITE, "ret-1", worker="w-ray")
        assert wait_until(lambda: "ret-1" in fleet.stations
                          and fleet.stations["ret-1"].online)
        replay_into(s, calls[:400])

        def counted() -> int:
            st = fleet.stations["ret-1"]
            led = st.boots.get(s.boot)
            return 0 if led is None else sum(len(led.seen.get(c, ())) for c in (
                "levels", "decisions", "robot"))

        def own() -> int:
            return sum(len(s.ledger.seen.get(c, ())) for c in ("levels", "decisions", "robot"))
        assert wait_until(lambda: counted() == own(), 15)
        # The link is cut: the station's token goes, what it publishes meanwhile never
        # reaches the fleet, and then it comes back (the same boot).
        pubs = s._pubs
        s._pubs = {c: _Cut() for c in pubs}
        s._token.undeclare()
        assert wait_until(lambda: not fleet.stations["ret-1"].online)
        replay_into(s, calls[400:800])
        missed = own() - counted()
        assert missed > 0  # level runs and decisions (few: the runs encode ~400 frames)
        s._pubs = pubs
        s._token = z.liveliness().declare_token(p.alive_key(SITE, "ret-1"))
        replay_into(s, calls[800:])
        assert wait_until(lambda: counted() == own(), 15), (counted(), own())
        st = fleet.stations["ret-1"]
        assert st.left == 1 and st.returned == 1
        led = st.boots[s.boot]
        assert led.gaps() == 0
        assert led.level_s == pytest.approx(s.ledger.level_s, abs=1e-9)
        s.close()
    finally:
        fleet.close()
        z.close()
        fz.close()


def test_quiet_station_shown_silent_then_heard_again() -> None:
    now = [50.0]
    fz = fleet_session(free_port())
    fleet = FleetService(fz, SITE, silent_after_s=1.0, mono=lambda: now[0], recover=False)
    try:
        env = p.Envelope(SITE, "q-1", "", "b1", "status", 0, 1.0, {
            "t": 1.0, "uptime_s": 1.0, "samples": 0, "skeletons": 0, "steps": 0,
            "decisions": 0, "glove_gaps": 0, "decoder_errors": 0, "faults": [],
            "action_level": 0, "assistant": "", "ended": ""})
        assert fleet.ingest(env, live=True)
        now[0] += 0.9
        assert not wait_until(lambda: fleet.stations["q-1"].silent, 0.3)
        now[0] += 0.2  # 1.1 s without a message
        assert wait_until(lambda: fleet.stations["q-1"].silent, 2.0)
        assert fleet.ingest(dataclasses.replace(env, seq=1), live=True)
        assert not fleet.stations["q-1"].silent
        assert [e for _, e in fleet.events][-2:] == ["q-1: silent for 1 s", "q-1: heard again"]
    finally:
        fleet.close()
        fz.close()


def _row(name: str, **kw: Any) -> dict[str, Any]:
    r = {"name": name, "worker": f"w-{name}", "online": True, "silent": False,
         "active_faults": [], "window_s": [0.0, 30.0, 30.0, 0.0, 0.0],
         "shift_s": [0.0, 0.0, 0.0, 60.0, 60.0], "level_s": [0.0, 0.0, 0.0, 60.0, 60.0],
         "decisions": 4, "shift_decisions": 3, "faults": 2, "gaps": 7, "restarts": 1}
    return r | kw


def test_terminal_view_shows_each_station_and_worker() -> None:
    snap = {"site": SITE, "shift": "2026-12-17T06", "window_s": 600.0, "received": 1234,
            "bad": 2, "last_bad": "not JSON: x",
            "stations": [_row("a"), _row("b", online=False), _row("c", silent=True),
                         _row("d", active_faults=["glove_silent"])],
            "workers": [_row("w-a")], "events": [(1.0, "a: online")]}
    console = Console(record=True, width=200)
    console.print(render(snap))
    text = console.export_text()
    for s in ("site plant", "shift 2026-12-17T06", "window 10 min", "received 1234",
              "refused 2", "last refused: not JSON: x", "a: online", "w-a"):
        assert s in text, s
    lines = {ln.split("│")[1].strip(): ln for ln in text.splitlines() if ln.count("│") > 5}
    assert "left" in lines["b"] and "silent" in lines["c"] and "glove_silent" in lines["d"]
    assert "ok" in lines["a"]
    # the window: half at AL1, half at AL2 of 1 min; the shift: half AL3, half AL4 of 2
    assert " 50%  50%   0%   0% (1.0 min)" in lines["a"]
    assert "  0%   0%  50%  50% (2.0 min)" in lines["a"]
    assert "4 (3)" in lines["a"] and "│ 7 " in lines["a"]



@pytest.mark.skipif(not GLOVE_SIM.exists() and os.environ.get("CI") != "true",
                    reason="needs build/glove-sim (make glove-sim)")
def test_station_drives_a_robot_as_monitor_does_and_publishes_its_answers() -> None:
    port = free_port()
    fz = fleet_session(port)
    fleet = FleetService(fz, SITE)
    robot: list[p.Envelope] = []
    fleet.on_update = lambda env: robot.append(env) if env.channel == "robot" else None
    out: list[tuple[int, str, str]] = []
    try:
        th = threading.Thread(target=lambda: out.append(run_cli(
            ["station", "-q", "--name", "rb-1", "--connect", endpoint(port), "--port",
             "glove-sim", "--skeleton", "sim", "--robot", "baxter-sim", "--duration", "4"])))
        th.start()
        th.join(60)
        rc, _, err = out[0]
        assert rc == 0, err
        assert wait_until(lambda: "rb-1" in fleet.stations and fleet.stations["rb-1"].boots)
        led = next(iter(fleet.stations["rb-1"].boots.values()))
        assert led.decisions >= 1
        # each decision: the command, the robot's answer and its completion, from the
        # simulated Baxter (not the --robot-done-after stand-in)
        kinds = [e.msg["kind"] for e in robot]
        assert not any(e.msg["simulated"] for e in robot)
        assert kinds.count("command") == led.decisions and "result" in kinds, kinds
        assert f"robot: {led.decisions} commands, {led.decisions} accepted" in err
        rc, _, err = run_cli(["station", "--name", "rb-2", "--port", "loop://", "--robot",
                              "baxter", "--connect", endpoint(port)])
        assert rc == 1 and err.count("\n") == 1 and "--robot must be" in err
    finally:
        fleet.close()
        fz.close()

