"""Zenoh session configuration for stations and the fleet service.

Topology: the fleet service *listens* (``--listen tcp/HOST:PORT``, or ``tls/...``) and
every station *connects* to it, retrying until it is there; a Zenoh router
(``zenohd``) in between works the same way (point both at it). Multicast scouting and
gossip are off: a station talks only to the endpoints it is given, so nothing reaches
beyond them (the tests use ``tcp/127.0.0.1:<free port>``).

Security (docs/fleet.md, "Security"), all Zenoh's own:
* TLS: ``tls/`` endpoints with a CA, a certificate and a key (``transport/link/tls``);
* authentication: user/password (``transport/auth/usrpwd``) - the fleet holds the
  dictionary file, each station its own user (by convention its station name);
* access control on the fleet (:func:`station_acl`): a station's user may put only under
  ``ergoglove/<site>/<its name>/**``; everything else it sends is dropped by Zenoh at
  the fleet's ingress, before the application sees it. With the site's storage router
  in between, the router applies the same rule (:func:`router_acl`), and lets the
  fleet services' users read the site.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .protocol import ROOT, check_name


@dataclass(frozen=True)
class Security:
    """What the operator configured; all empty: plain TCP, no authentication."""

    user: str = ""
    password: str = ""
    dictionary_file: str = ""  # fleet: "user:password" lines of the stations allowed
    tls_ca: str = ""
    tls_cert: str = ""
    tls_key: str = ""
    acl_stations: Mapping[str, str] = field(default_factory=dict)  # user -> station
    # The storage's router (``fleet --storage``): the users of fleet services, who may
    # read the whole site through it. Empty: the fleet's own session holds the ACL.
    acl_fleet_users: tuple[str, ...] = ()


def _ok_endpoint(ep: str) -> str:
    proto, sep, addr = ep.partition("/")
    if not sep or proto not in ("tcp", "tls", "udp", "quic", "unixsock-stream") or not addr:
        raise ValueError(f"endpoint {ep!r}: use tcp/HOST:PORT or tls/HOST:PORT")
    return ep


def station_acl(site: str, stations: Mapping[str, str]) -> dict[str, Any]:
    """The fleet's ``access_control``: each user in ``stations`` (user -> station name)
    may publish, reply and hold a liveliness token only under its own station's keys,
    and receives only the fleet's subscriptions and queries; default deny."""
    check_name("site", site)
    data_msgs = ["put", "delete", "declare_queryable", "reply", "liveliness_token"]
    down_msgs = ["declare_subscriber", "query", "declare_liveliness_subscriber",
                 "liveliness_query"]
    rules: list[dict[str, Any]] = [{
        "id": "fleet-asks", "permission": "allow", "flows": ["egress"],
        "messages": down_msgs, "key_exprs": [f"{ROOT}/{site}/**"]}]
    subjects, policies = [], []
    for user, station in sorted(stations.items()):
        check_name("station", station)
        rid, sid = f"own-{station}", f"user-{user}"
        rules.append({"id": rid, "permission": "allow", "flows": ["ingress"],
                      "messages": data_msgs,
                      "key_exprs": [f"{ROOT}/{site}/{station}/**"]})
        subjects.append({"id": sid, "usernames": [user]})
        policies.append({"rules": ["fleet-asks", rid], "subjects": [sid]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def router_acl(site: str, stations: Mapping[str, str],
               fleet_users: Iterable[str]) -> dict[str, Any]:
    """The ``access_control`` of the site's router (``fleet --storage``), where stations
    and fleet services are all remote clients: a station's user, as at the fleet, may
    publish, reply and hold a token only under its own station's keys, and receives only
    the subscriptions and queries of the site; a fleet service's user may subscribe to
    and query the site, and receives what the stations and the storage send. A forged
    put is dropped at the router's ingress, so the storage (in the router) never hears
    it and no fleet service gets it; default deny."""
    acl = station_acl(site, stations)
    fleet_users = sorted(set(fleet_users))
    if not fleet_users:
        raise ValueError("the router's access control needs the fleet services' users")
    clash = set(fleet_users) & set(stations)
    if clash:
        raise ValueError(f"users {sorted(clash)} are both a station and a fleet service")
    site_keys = [f"{ROOT}/{site}/**"]
    acl["rules"] += [
        {"id": "fleet-reads", "permission": "allow", "flows": ["ingress"],
         "messages": ["declare_subscriber", "query", "declare_liveliness_subscriber",
                      "liveliness_query"], "key_exprs": site_keys},
        {"id": "fleet-hears", "permission": "allow", "flows": ["egress"],
         "messages": ["put", "delete", "reply", "liveliness_token", "declare_queryable"],
         "key_exprs": site_keys}]
    acl["subjects"].append({"id": "fleet-services", "usernames": fleet_users})
    acl["policies"].append({"rules": ["fleet-reads", "fleet-hears"],
                            "subjects": ["fleet-services"]})
    return acl


def read_dictionary(path: str | Path) -> dict[str, str]:
    """The users of a Zenoh user/password dictionary file (``user:password`` lines)."""
    users: dict[str, str] = {}
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, pw = line.partition(":")
        if not sep or not user or not pw:
            raise ValueError(f"{path}:{n}: expected user:password")
        users[user] = pw
    return users


def make_config(*, listen: Sequence[str] = (), connect: Sequence[str] = (),
                security: Security | None = None, site: str = "",
                extra: Iterable[tuple[str, Any]] = (), mode: str = "peer") -> Any:
    """A ``zenoh.Config``: peer mode, only the given endpoints, no scouting.
    ``router``: the storage's session (``fleet --storage``), which the stations and the
    fleet join in ``client`` mode: a router forwards between its clients, not between
    peers that have no link of their own (there is no gossip to make one)."""
    import zenoh

    if mode not in ("peer", "client", "router"):
        raise ValueError(f"mode {mode!r}: peer, client or router")
    c = zenoh.Config()
    ins = c.insert_json5
    ins("mode", json.dumps(mode))
    ins("scouting/multicast/enabled", "false")
    ins("scouting/gossip/enabled", "false")
    ins("listen/endpoints", json.dumps([_ok_endpoint(e) for e in listen]))
    ins("connect/endpoints", json.dumps([_ok_endpoint(e) for e in connect]))
    # A station started before the fleet, or left by a restarting fleet, keeps trying.
    ins("connect/retry", json.dumps({"period_init_ms": 100, "period_max_ms": 1000,
                                     "period_increase_factor": 2}))
    sec = security or Security()
    if sec.user or sec.dictionary_file:
        auth: dict[str, Any] = {}
        if sec.user:
            auth["user"], auth["password"] = sec.user, sec.password
        if sec.dictionary_file:
            auth["dictionary_file"] = str(sec.dictionary_file)
        ins("transport/auth/usrpwd", json.dumps(auth))
    if sec.tls_ca or sec.tls_cert:
        tls: dict[str, Any] = {"root_ca_certificate": sec.tls_ca}
        if sec.tls_cert:
            # The same certificate serves as listener and as connecting side (mTLS).
            tls |= {"listen_certificate": sec.tls_cert, "listen_private_key": sec.tls_key,
                    "connect_certificate": sec.tls_cert, "connect_private_key": sec.tls_key,
                    "enable_mtls": True}
        ins("transport/link/tls", json.dumps(tls))
    if sec.acl_fleet_users:
        ins("access_control", json.dumps(router_acl(site, sec.acl_stations,
                                                    sec.acl_fleet_users)))
    elif sec.acl_stations:
        ins("access_control", json.dumps(station_acl(site, sec.acl_stations)))
    for k, v in extra:
        ins(k, json.dumps(v))
    return c


__all__ = ["Security", "make_config", "read_dictionary", "router_acl", "station_acl"]
