"""The site's Zenoh storage (``fleet --storage``: a router session with a storage): a
fleet service that starts after a station died, and after another restarted, gets back
from it what no station can give any more, counted once; forged messages are not kept."""

from __future__ import annotations

import time

import pytest
import zenoh
from fleet_helpers import close_all, endpoint, free_port, replay_into, session_calls, wait_until

from ergoglove.fleet.ledger import Ledger
from ergoglove.fleet.service import FleetService
from ergoglove.fleet.station import StationPublisher
from ergoglove.fleet.storage import FleetStorage
from ergoglove.fleet.zconfig import make_config

SITE = "plant"


def _data(led: Ledger) -> int:
    return sum(len(r) for c, r in led.seen.items() if c in ("levels", "decisions", "robot"))


def _stored(storage: FleetStorage, boot: str) -> int:
    return sum(1 for (_, b), q in storage.boots.items() if b == boot for _, c, _ in q
               if c in ("levels", "decisions", "robot"))


def test_late_fleet_recovers_gone_and_restarted_stations_from_the_storage() -> None:
    calls = session_calls()
    half = len(calls) // 2
    ep = endpoint(free_port())
    rz = zenoh.open(make_config(listen=[ep], mode="router"))
    storage = FleetStorage(rz, SITE)
    opened = [rz]
    try:
        def station(name: str, worker: str) -> tuple[object, StationPublisher]:
            z = zenoh.open(make_config(connect=[ep], mode="client"))
            opened.append(z)
            return z, StationPublisher(z, SITE, name, worker=worker)

        # weld-1 works half a session, then its process dies (no goodbye): gone.
        z1, gone = station("weld-1", "w-eve")
        time.sleep(0.3)  # its link to the router up
        replay_into(gone, calls[:half])
        assert wait_until(lambda: _stored(storage, gone.boot) == _data(gone.ledger), 10)
        gone._stop.set()  # its process dies: nothing more from it (no heartbeat)
        gone._thread.join()
        z1.close()
        # weld-2 works a first half, restarts, works the second half and stays.
        z2, first = station("weld-2", "w-fox")
        time.sleep(0.3)
        replay_into(first, calls[:half])
        assert wait_until(lambda: _stored(storage, first.boot) == _data(first.ledger), 10)
        first._stop.set()  # as weld-1's
        first._thread.join()
        z2.close()
        _, again = station("weld-2", "w-fox")
        time.sleep(0.3)
        replay_into(again, calls[half:])
        assert wait_until(lambda: _stored(storage, again.boot) == _data(again.ledger), 10)

        # Only now does the fleet service start (late, or restarted).
        fz = zenoh.open(make_config(connect=[ep], mode="client"))
        opened.append(fz)
        fleet = FleetService(fz, SITE)
        try:
            assert wait_until(lambda: "weld-2" in fleet.stations
                              and fleet.stations["weld-2"].online, 10)
            fleet.recover_all()  # weld-2's current boot, from its own ledger
            assert fleet.recover_storage() == 3
            tot = {t.name: t for t in fleet.station_totals()}
            assert tot["weld-1"].level_s == pytest.approx(gone.ledger.level_s, abs=1e-6)
            assert tot["weld-1"].decisions == gone.ledger.decisions > 0
            both = [a + b for a, b in zip(first.ledger.level_s, again.ledger.level_s,
                                          strict=True)]
            assert tot["weld-2"].level_s == pytest.approx(both, abs=1e-6)
            assert tot["weld-2"].restarts == 1 and tot["weld-2"].gaps == 0
            assert tot["weld-1"].gaps == 0
            # weld-2's current boot came from the station and the storage: counted once
            led = fleet.stations["weld-2"].boots[again.boot]
            assert _data(led) == _data(again.ledger) and led.duplicates > 0
            workers = {t.name: t for t in fleet.worker_totals()}
            assert set(workers) == {"w-eve", "w-fox"}
            assert fleet.bad == 0
        finally:
            fleet.close()
    finally:
        close_all(storage, sessions=opened)


def test_storage_refuses_forged_messages_and_forgets_old_ones() -> None:
    ep = endpoint(free_port())
    rz = zenoh.open(make_config(listen=[ep], mode="router"))
    now = [1000.0]
    storage = FleetStorage(rz, SITE, keep_s=10.0, wall=lambda: now[0])
    z = zenoh.open(make_config(connect=[ep], mode="client"))
    try:
        s = StationPublisher(z, SITE, "cut-3", wall=lambda: now[0])
        time.sleep(0.3)
        z.put("ergoglove/plant/cut-3/rula", b"{not json")
        z.put("ergoglove/plant/cut-4/status", s.publish("status", s.status()).encode())
        assert wait_until(lambda: storage.bad == 2 and storage.stored >= 1, 5)
        assert list(storage.boots) == [("cut-3", s.boot)]  # nothing under cut-4
        for step in (11.0, 1.0):  # the age limit is applied at most once a second
            now[0] += step
            n = storage.stored
            s.publish("status", s.status())
            assert wait_until(lambda: storage.stored > n, 5)  # noqa: B023
        # what is older than keep_s is forgotten (the station's own status ticks too)
        walls = [w for q in storage.boots.values() for w, _, _ in q]
        assert walls and min(walls) >= now[0] - 10.0 and storage.dropped >= 1
        rep = storage.reply_chunks("history", {"station": "cut-3", "boot": s.boot})
        assert rep[0].count(b'"channel":"status"') == len(walls)
        with pytest.raises(ValueError):
            storage.reply_chunks("history", {"station": "a/*", "boot": s.boot})
        s.close()
    finally:
        storage.close()
        z.close()
        rz.close()
