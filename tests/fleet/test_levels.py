"""The ``levels`` channel (the run-length encoding of the scored frames' action level)
gives the fleet the same time-at-level totals as counting every frame: on one real
session as a station publishes it, with pauses, a restart, a shift change, heartbeats,
messages lost and given back, repeated and reordered, and a station leaving mid-run."""

from __future__ import annotations

import json
import random

import pytest
from fleet_helpers import FakeZ, session_calls

from ergoglove.fleet import protocol as p
from ergoglove.fleet.ledger import BUCKET_S, Ledger, Shifts
from ergoglove.fleet.station import StationPublisher

DAY = 1_797_379_200  # 2026-12-16T00:00Z
SHIFTS = Shifts((6, 14, 22))


class Clock:
    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _boot(calls, clock: Clock, boot: str, *, drop: range = range(0), every: int = 250,
          close: bool = True) -> list[p.Envelope]:
    """One station boot's envelopes: the session's calls (those in ``drop`` left out: a
    pause in the data), the wall clock 3 ms a call, a heartbeat every ``every`` calls."""
    z = FakeZ()
    s = StationPublisher(z, "plant", "s1", worker="w1", boot=boot, shifts=SHIFTS,
                         wall=clock)
    s._stop.set()  # no status/fault thread: the heartbeats are driven here
    for i, (name, a, kw) in enumerate(calls):
        clock.t += 0.003
        if i in drop:
            continue
        getattr(s, name)(*a, **kw)
        if i % every == every - 1:
            s.levels_heartbeat()
    if close:
        s.close()
    return [p.decode(None, d) for d in z.out]


@pytest.fixture(scope="module")
def boots() -> list[list[p.Envelope]]:
    calls = session_calls()
    clock = Clock(DAY + 6 * 3600 - 8.0)  # the 06:00 shift change in the first boot
    first = _boot(calls, clock, "b1", drop=range(1500, 2200))  # a pause of ~2 s
    second = _boot(calls[:3000], clock, "b2")  # restarted; leaves mid-run (closed)
    return [first, second]


def _ledger(envs, exposure: str) -> Ledger:
    led = Ledger("plant", "s1", envs[0].boot, "w1", SHIFTS, exposure=exposure)
    for e in envs:
        led.add(e)
    return led


def _same(a: Ledger, b: Ledger, now: float) -> None:
    assert a.level_s == pytest.approx(b.level_s, abs=1e-9)
    assert a.by_shift.keys() == b.by_shift.keys()
    for k in a.by_shift:
        assert a.by_shift[k] == pytest.approx(b.by_shift[k], abs=1e-9), k
    for w in (BUCKET_S, 30.0, 600.0):
        assert a.window(now, w) == pytest.approx(b.window(now, w), abs=1e-9), w
    assert a.pauses == b.pauses


def test_levels_total_equals_every_frame(boots) -> None:
    now = max(e.wall for envs in boots for e in envs)
    frames = [_ledger(envs, "rula") for envs in boots]
    runs = [_ledger(envs, "levels") for envs in boots]
    for f, r in zip(frames, runs, strict=True):
        _same(r, f, now)
        assert sum(f.level_s) > 5.0
    assert frames[0].pauses >= 1  # the dropped stretch
    assert len(frames[0].by_shift) == 2  # the shift change split the first boot
    assert len({lv for f in frames for lv, s in enumerate(f.level_s) if s > 0}) >= 2
    # far fewer messages than frames
    n_rula = sum(e.channel == "rula" for envs in boots for e in envs)
    n_levels = sum(e.channel == "levels" for envs in boots for e in envs)
    assert n_levels * 4 < n_rula


def test_levels_any_order_lost_and_given_back(boots) -> None:
    envs = [e for e in boots[0] if e.channel == "levels"]
    want = _ledger(boots[0], "rula")
    now = max(e.wall for e in boots[0])
    mixed = list(envs)
    random.Random(3).shuffle(mixed)
    assert len(envs) > 20
    led = _ledger(mixed + mixed[:10], "levels")  # any order, some twice
    _same(led, want, now)
    assert led.duplicates == 10
    lost = {e.seq for e in envs[5:12]}
    holed = _ledger([e for e in envs if e.seq not in lost], "levels")
    assert holed.gaps() == 7 and sum(holed.level_s) < sum(want.level_s)
    for e in envs:  # a backfill: what was counted is not counted again
        holed.add(e)
    _same(holed, want, now)
    assert holed.gaps() == 0


def test_levels_heartbeat_counts_the_open_run_once(boots) -> None:
    """A heartbeat carries the open run so far; its end adds only the rest. A station
    killed (never closed) is behind the frames by at most what came after its last
    heartbeat."""
    envs = boots[1]
    beats = [e for e in envs if e.channel == "levels" and e.msg["end"] == "open"]
    assert beats
    led = _ledger([e for e in envs if e.channel != "levels" or e.msg["end"] == "open"],
                  "levels")  # heartbeats only: never more than the frames
    assert sum(led.level_s) <= sum(_ledger(envs, "rula").level_s) + 1e-9
    calls = session_calls()[:3000]
    killed = _boot(calls, Clock(DAY), "b3", close=False, every=250)
    f, r = _ledger(killed, "rula"), _ledger(killed, "levels")
    # 250 calls of a session of ~130 frames/s and ~9 calls per 1/100 s: < 1 s behind
    assert 0.0 <= sum(f.level_s) - sum(r.level_s) < 1.0


def test_station_ledger_recovers_either_fleet(boots) -> None:
    """A station's own ledger keeps both counts: a fleet of either kind starts from it
    and goes on counting its own channel, each message once."""
    envs = boots[0]
    half = len(envs) // 2
    station = _ledger(envs[:half], "auto")
    now = max(e.wall for e in envs)
    for exposure in ("rula", "levels"):
        back = Ledger.from_json(json.loads(json.dumps(station.to_json())), SHIFTS,
                                exposure)
        for e in envs:
            back.add(e)
        _same(back, _ledger(envs, "rula"), now)


def test_levels_refused_when_malformed(boots) -> None:
    run = next(e for e in boots[0] if e.channel == "levels")
    k = p.key("plant", "s1", "levels")
    assert p.decode(k, run.encode()) == run
    for bad in ({"end": "later"}, {"t0": "x"}, {"level": 1.5}, {"extra": 1},
                {"kind": "elbow"}):
        env = p.Envelope(**{**run.__dict__, "msg": {**run.msg, **bad}})
        with pytest.raises(p.PayloadError):
            p.decode(k, env.encode())
    led = Ledger("plant", "s1", run.boot, exposure="levels")
    led.add(p.Envelope(**{**run.__dict__, "msg": {**run.msg, "t1": run.msg["t0"] + 50.0}}))
    assert sum(led.level_s) == 0.0 and led.runs[run.msg["kind"]].late == 1


def test_fleet_of_either_kind_over_zenoh() -> None:
    """Two fleet services on one live station over loopback Zenoh: the default one
    counts ``levels``, the other (``fleet --every-frame``) every ``rula`` frame; when
    the station closes, their totals are the same, and the default one heard far fewer
    messages."""
    from fleet_helpers import fleet_session, free_port, replay_into, station_session, wait_until

    from ergoglove.fleet.service import EVERY_FRAME, FleetService

    port = free_port()
    fz = fleet_session(port)
    runs = FleetService(fz, "plant", shifts=SHIFTS)
    frames = FleetService(fz, "plant", shifts=SHIFTS, channels=EVERY_FRAME)
    z = station_session(port)
    try:
        s = StationPublisher(z, "plant", "lv-1", worker="w1", shifts=SHIFTS)
        assert wait_until(lambda: "lv-1" in runs.stations and "lv-1" in frames.stations
                          and runs.stations["lv-1"].online and frames.stations["lv-1"].online)
        replay_into(s, session_calls()[:2000])
        s.close()
        want = sum(s.ledger.level_s)

        def level_s(f: FleetService) -> list[float]:
            st = f.stations["lv-1"]
            return st.boots[s.boot].level_s if s.boot in st.boots else [0.0]

        assert want > 3.0
        assert wait_until(lambda: abs(sum(level_s(runs)) - want) < 1e-9
                          and abs(sum(level_s(frames)) - want) < 1e-9, 15), (
            level_s(runs), level_s(frames), want)
        assert level_s(runs) == pytest.approx(level_s(frames), abs=1e-9)
        assert runs.received * 4 < frames.received
        assert runs.bad == frames.bad == 0
    finally:
        runs.close()
        frames.close()
        z.close()
        fz.close()
