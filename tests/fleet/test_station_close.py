"""A station's close when its fleet (or the site's router) vanishes mid-stream, while
the session thread still publishes: the close succeeds, nothing raises into the
session, and what was published meanwhile stays in the station's history and ledger.
Before, a close that undeclared a publisher while another thread was in its put failed
with Zenoh's "Already borrowed", and the station exited 1."""

from __future__ import annotations

import threading
import time

import pytest
import zenoh
from fleet_helpers import endpoint, free_port, session_calls

from ergoglove.fleet.station import StationPublisher
from ergoglove.fleet.storage import FleetStorage
from ergoglove.fleet.zconfig import make_config

TRIALS = 2


@pytest.mark.parametrize("via", ["fleet", "router"])
def test_close_while_publishing_after_the_fleet_vanished(via: str) -> None:
    calls = session_calls()[:1500]
    errors: list[str] = []
    for trial in range(TRIALS):
        ep = endpoint(free_port())
        # whoever listens: a peer that subscribes to everything (a fleet service with
        # --all-channels), or the site's router with its storage
        far = zenoh.open(make_config(listen=[ep], mode="router" if via == "router"
                                     else "peer"))
        keep: list[object] = []
        if via == "router":
            keep.append(FleetStorage(far, "plant"))
        else:
            keep.append(far.declare_subscriber("ergoglove/plant/**", lambda s: None))
        z = zenoh.open(make_config(connect=[ep], mode="client" if via == "router"
                                   else "peer"))
        s = StationPublisher(z, "plant", "r1")
        time.sleep(0.2)  # linked
        stop = threading.Event()

        def session(s: StationPublisher = s, stop: threading.Event = stop) -> None:
            try:  # the session thread: it does not stop when the fleet goes
                while not stop.is_set():
                    for name, a, kw in calls:
                        getattr(s, name)(*a, **kw)
                        if stop.is_set():
                            return
            except Exception as e:
                errors.append(f"session: {type(e).__name__}: {e}")

        th = threading.Thread(target=session)
        th.start()
        time.sleep(0.15)
        far.close()  # the fleet's process ends: its links drop mid-put
        time.sleep(0.01 * (trial % 3))
        try:
            s.close("stopped")  # while the session thread is still publishing
        except Exception as e:
            errors.append(f"close: {type(e).__name__}: {e}")
        published = s.published
        time.sleep(0.05)
        stop.set()
        th.join(5)
        z.close()
        assert not th.is_alive()
        # after the close the session went on: kept, not put
        assert s.published >= published and s.ledger.received() == s.published
    assert errors == []
