"""Access control on the site's storage router (``fleet --storage --users``): the router
holds the users and the rule, stations and the fleet service are its clients. A user
not in the dictionary is not admitted; an admitted station publishing under another
station's key is dropped at the router, so neither the storage in it nor the fleet
service behind it ever hears it; what the station publishes under its own key, and the
queries and replies of the fleet, pass."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import zenoh
from fleet_helpers import (
    close_all,
    endpoint,
    free_port,
    replay_into,
    run_cli,
    session_calls,
    wait_until,
)

from ergoglove.fleet import protocol as p
from ergoglove.fleet.service import FleetService
from ergoglove.fleet.station import StationPublisher
from ergoglove.fleet.storage import FleetStorage, storage_key
from ergoglove.fleet.zconfig import Security, make_config, router_acl

SITE = "plant"


def _client(ep: str, user: str, pw: str) -> zenoh.Session:
    return zenoh.open(make_config(connect=[ep], mode="client",
                                  security=Security(user=user, password=pw)))


def test_router_refuses_unauthorised_publishers(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("press-1:pw-1\npress-2:pw-2\nfleet:pw-f\n")
    ep = endpoint(free_port())
    rz = zenoh.open(make_config(listen=[ep], mode="router", site=SITE, security=Security(
        dictionary_file=str(users), acl_stations={"press-1": "press-1", "press-2": "press-2"},
        acl_fleet_users=("fleet",))))
    storage = FleetStorage(rz, SITE)
    opened = [rz]
    try:
        # not in the dictionary, or the wrong password: not admitted at all
        for user, pw in (("mallory", "guess"), ("press-2", "pw-1")):
            with pytest.raises(zenoh.ZError):
                opened.append(_client(ep, user, pw))
        fz = _client(ep, "fleet", "pw-f")
        opened.append(fz)
        fleet = FleetService(fz, SITE)
        z1 = _client(ep, "press-1", "pw-1")
        opened.append(z1)
        try:
            s1 = StationPublisher(z1, SITE, "press-1", worker="w-anna")
            time.sleep(0.3)  # the fleet's subscriptions reach press-1 through the router
            replay_into(s1, session_calls()[:300])
            kept = ("rula", "levels", "decisions", "robot")  # the storage keeps both counts
            stored = sum(len(r) for c, r in s1.ledger.seen.items() if c in kept)
            own = sum(len(r) for c, r in s1.ledger.seen.items()
                      if c in ("levels", "decisions", "robot"))
            assert stored > 100 and own > 0
            assert wait_until(lambda: sum(
                1 for (st, _), q in storage.boots.items() if st == "press-1"
                for _, c, _ in q if c in kept) == stored, 15)
            # press-1 writes press-2's keys with a perfectly valid envelope (the envelope
            # check would let it through): the router's access control drops it. After
            # press-1's own messages are in, and twice: a client's very first put may
            # precede its link's routes.
            for seq in (0, 1):
                for ch in ("fault", "status"):
                    msg = ({"t": 1.0, "kind": "glove_silent", "active": True,
                            "detail": "forged"} if ch == "fault" else s1.status())
                    env = p.Envelope(SITE, "press-2", "w-ben", "f0f0", ch, seq, 1.0, msg)
                    z1.put(p.key(SITE, "press-2", ch), env.encode())
                time.sleep(0.1)
            z1.liveliness().declare_token(p.alive_key(SITE, "press-2"))
            assert wait_until(lambda: "press-1" in fleet.stations
                              and s1.boot in fleet.stations["press-1"].boots, 10)
            led = fleet.stations["press-1"].boots[s1.boot]
            assert wait_until(lambda: sum(len(led.seen.get(c, ())) for c in (
                "levels", "decisions", "robot")) == own, 15)
            time.sleep(0.3)  # anything forged would have arrived by now
            assert {st for st, _ in storage.boots} == {"press-1"}
            assert "press-2" not in fleet.stations  # no data, no liveliness token
            assert storage.bad == 0 and fleet.bad == 0  # dropped by Zenoh, not by us
            # the fleet's queries pass the router both ways: the storage, the station
            boots = fleet._get_key(storage_key(SITE, "boots"))
            assert boots and s1.boot.encode() in boots[0]
            assert fleet._get("press-1", "identity")
            s1.close()
        finally:
            fleet.close()
    finally:
        close_all(storage, sessions=opened)


def test_router_acl_rules() -> None:
    acl = router_acl(SITE, {"press-1": "press-1"}, ["fleet"])
    rules = {r["id"]: r for r in acl["rules"]}
    assert acl["default_permission"] == "deny"
    assert rules["own-press-1"]["key_exprs"] == ["ergoglove/plant/press-1/**"]
    assert "put" not in rules["fleet-reads"]["messages"]  # a fleet service never writes
    with pytest.raises(ValueError, match="both a station and a fleet"):
        router_acl(SITE, {"fleet": "fleet"}, ["fleet"])
    with pytest.raises(ValueError, match="fleet services' users"):
        router_acl(SITE, {"press-1": "press-1"}, [])


def test_storage_cli_with_users(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("s1:pw\nfleet:pwf\n")
    ep = endpoint(free_port())
    rc, _, err = run_cli(["fleet", "--storage", "--users", str(users), "--listen", ep,
                          "--fleet-user", "nobody"])
    assert rc == 1 and "--fleet-user 'nobody': not a user of --users" in err
    rc, _, err = run_cli(["fleet", "--storage", "--users", str(users), "--listen", ep,
                          "--duration", "0.3", "--interval", "0.1"])
    assert rc == 0 and "0 station boots" in err, err
