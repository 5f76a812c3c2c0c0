"""``ergoglove fleet --site SITE [--listen ENDPOINT] [--record FILE]``: watch every
station of a site (docs/fleet.md)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from ._common import CliError, interrupted_exit
from .station import DEFAULT_ENDPOINT, add_security_args, open_zenoh, security_from_args


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "fleet", help="watch every station of a site: exposure, decisions, faults",
        description="Subscribe to ergoglove/SITE/** over Zenoh and keep, per station and "
        "per worker, the time at each RULA action level, decisions and faults, over a "
        "rolling window and per shift; stations that leave, return or restart are "
        "handled, and on start the stations' own ledgers give back what was counted "
        "before. Not a terminal (or --frames N): print N views as text and exit.")
    p.add_argument("--site", default="plant", help="the site (default plant)")
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help=f"where stations connect (default {DEFAULT_ENDPOINT}; repeatable)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT", default=[],
                   help="a Zenoh router to join instead of listening")
    p.add_argument("--window", type=float, default=600.0, metavar="S",
                   help="rolling window (default 600 s)")
    p.add_argument("--shifts", default="6,14,22", metavar="H,H,...",
                   help="hours at which shifts start (default 6,14,22)")
    p.add_argument("--utc-offset", type=float, default=0.0, metavar="H",
                   help="the plant's offset from UTC for the shift hours (default 0)")
    p.add_argument("--silent-after", type=float, default=1.0, metavar="S",
                   help="a station that sends nothing for S s is shown silent (default 1)")
    p.add_argument("--record", metavar="FILE.mcap", help="write the fleet recording")
    p.add_argument("--all-channels", action="store_true",
                   help="also subscribe to (and record) the samples, skeleton frames and "
                        "angles (default: only what the counts are made of)")
    p.add_argument("--every-frame", action="store_true",
                   help="count the time at each action level from every scored frame "
                        "(rula, ~100/s per station) instead of its run-length encoding "
                        "(levels: the same totals, a message per level run and a "
                        "heartbeat a second)")
    p.add_argument("--overwrite", action="store_true", help="replace --record if it exists")
    p.add_argument("--foxglove", type=int, default=None, metavar="PORT",
                   help="serve the fleet live to Foxglove (WebSocket, 127.0.0.1:PORT; 0: any "
                        "free port; layout docs/fleet-foxglove-layout.json)")
    p.add_argument("--foxglove-host", default="127.0.0.1", metavar="ADDR",
                   help="address the Foxglove server binds (default 127.0.0.1)")
    p.add_argument("--frames", type=int, default=None, metavar="N",
                   help="print N views, one per --interval, then exit")
    p.add_argument("--interval", type=float, default=1.0, metavar="S")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S s")
    p.add_argument("--storage", action="store_true",
                   help="run the site's Zenoh router with a storage instead of the service: "
                        "stations and fleet services join it with --connect ... "
                        "--via-router, and a fleet service that starts late or restarts "
                        "gets back what it keeps, also of stations that are gone")
    p.add_argument("--keep", type=float, default=8 * 3600.0, metavar="S",
                   help="--storage: keep each station's messages S s (default 8 h)")
    p.add_argument("--fleet-user", default="fleet", metavar="USER[,USER]",
                   help="--storage --users: the users of the fleet services, who may read "
                        "the whole site through the router (default fleet); every other "
                        "user of --users is a station")
    p.add_argument("--summarize", metavar="FILE.mcap",
                   help="print a plant summary (Markdown) of a fleet recording and exit")
    p.add_argument("--json", action="store_true",
                   help="at the end, print the totals as JSON on stdout")
    add_security_args(p, fleet=True)
    p.set_defaults(run=run)


def _shifts(text: str) -> tuple[int, ...]:
    try:
        hours = tuple(sorted({int(h) for h in text.split(",") if h.strip()}))
    except ValueError:
        raise CliError(f"--shifts {text!r}: give hours like 6,14,22") from None
    if not hours or not all(0 <= h < 24 for h in hours):
        raise CliError(f"--shifts {text!r}: hours 0..23")
    return hours


def run(a: argparse.Namespace) -> int:
    from ..fleet.ledger import Shifts
    from ..fleet.protocol import check_name
    from ..fleet.recording import FleetRecorder
    from ..fleet.service import FleetService

    if a.summarize:
        from ..fleet.summary import SummaryError, last_totals, markdown
        try:
            print(markdown(last_totals(a.summarize)), end="")
        except SummaryError as e:
            raise CliError(str(e)) from None
        return 0
    try:
        check_name("site", a.site)
    except ValueError as e:
        raise CliError(str(e)) from None
    for name in ("window", "interval", "silent_after"):
        if not getattr(a, name) > 0:
            raise CliError(f"--{name.replace('_', '-')} must be > 0")
    if a.duration is not None and not a.duration > 0:
        raise CliError("--duration must be > 0")
    if a.frames is not None and a.frames < 1:
        raise CliError("--frames must be >= 1")
    shifts = Shifts(_shifts(a.shifts), a.utc_offset)
    if a.via_router and (a.storage or not a.connect):
        raise CliError("--via-router joins the router given by --connect (the storage "
                       "itself is the router)")
    if a.storage:
        return _storage(a)
    frames = a.frames
    if frames is None and a.duration is None and not sys.stdout.isatty():
        frames = 1
    security = security_from_args(a, a.site)
    recorder = None
    if a.record:
        try:
            recorder = FleetRecorder(a.record, a.site, overwrite=a.overwrite,
                                     shifts=shifts)
        except (OSError, FileExistsError) as e:
            raise CliError(f"--record: {e}") from None
    if a.foxglove is not None and not 0 <= a.foxglove < 65536:
        raise CliError("--foxglove: a port 0..65535")
    listen = [] if a.connect and not a.listen else (a.listen or [DEFAULT_ENDPOINT])
    live = None
    try:
        if a.foxglove is not None:
            from ..fleet.foxglove import FleetFoxgloveLive
            try:
                live = FleetFoxgloveLive(port=a.foxglove, host=a.foxglove_host)
            except OSError as e:
                raise CliError(f"--foxglove: {e}") from None
            print(f"Foxglove: ws://{a.foxglove_host}:{live.port}", file=sys.stderr)
        z = open_zenoh(listen=listen, connect=a.connect, security=security, site=a.site,
                       mode="client" if a.via_router else "peer")
    except CliError:
        if recorder is not None:
            recorder.close()
        if live is not None:
            live.close()
        raise
    from ..fleet.protocol import CHANNELS
    from ..fleet.service import COUNTED, EVERY_FRAME
    fleet = FleetService(z, a.site, window_s=a.window, shifts=shifts,
                         silent_after_s=a.silent_after, recorder=recorder,
                         channels=CHANNELS if a.all_channels
                         else EVERY_FRAME if a.every_frame else COUNTED)
    interrupted = False
    try:
        fleet.recover_all()  # the stations' own ledgers first: they cover whole boots
        fleet.recover_storage()  # then the storage, if the site has one: gone stations
        _show(fleet, recorder, frames, a.interval, a.duration, live)
    except KeyboardInterrupt:
        interrupted = True  # Ctrl-C or SIGTERM: the totals are still written, then 130/143
    finally:
        snap = fleet.snapshot()
        fleet.close()
        if recorder is not None:
            recorder.totals(snap)
            recorder.close()
        if live is not None:
            live.close()
        z.close()
    if a.json:
        print(json.dumps(snap, indent=1))
    return interrupted_exit() if interrupted else 0


def _storage(a: argparse.Namespace) -> int:
    from ..fleet.storage import FleetStorage

    if not a.keep > 0:
        raise CliError("--keep must be > 0")
    security = security_from_args(a, a.site)
    if a.users:
        # The router holds the access control: stations and fleet services are all its
        # clients (docs/fleet.md, "Security").
        import dataclasses

        from ..fleet.zconfig import read_dictionary
        fleet_users = tuple(u for u in a.fleet_user.split(",") if u.strip())
        known = read_dictionary(a.users)  # read once already: a bad file is refused above
        unknown = [u for u in fleet_users if u not in known]
        if not fleet_users or unknown:
            raise CliError(f"--fleet-user {a.fleet_user!r}: not a user of --users "
                           f"{a.users}")
        security = dataclasses.replace(
            security, acl_fleet_users=fleet_users,
            acl_stations={u: st for u, st in security.acl_stations.items()
                          if u not in fleet_users})
    z = open_zenoh(listen=a.listen or [DEFAULT_ENDPOINT], connect=a.connect,
                   security=security, site=a.site, mode="router")
    storage = FleetStorage(z, a.site, keep_s=a.keep)
    start = time.monotonic()
    try:
        while a.duration is None or time.monotonic() - start < a.duration:
            time.sleep(a.interval)
            print(f"storage {a.site}: {len(storage.boots)} station boots, {storage.stored} "
                  f"messages kept ({storage.bytes / 1e6:.1f} MB), {storage.dropped} "
                  f"forgotten, {storage.bad} refused", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        storage.close()
        z.close()
    return 0


def _show(fleet: Any, recorder: Any, frames: int | None, interval: float,
          duration: float | None, live: Any = None) -> None:
    from rich.console import Console
    from rich.live import Live

    from ..fleet.view import render
    start = time.monotonic()

    def tick() -> bool:
        snap = fleet.snapshot()
        if recorder is not None:
            recorder.totals(snap)
        if live is not None:
            live.update(snap)
        return duration is None or time.monotonic() - start < duration

    if frames is not None or not sys.stdout.isatty():
        console = Console(width=None if sys.stdout.isatty() else 140)
        n = 0
        while frames is None or n < frames:
            time.sleep(interval)
            alive = tick()
            console.print(render(fleet.snapshot()))
            n += 1
            if not alive:
                break
        return
    with Live(render(fleet.snapshot()), refresh_per_second=4, screen=True) as live:
        while True:
            time.sleep(interval)
            alive = tick()
            live.update(render(fleet.snapshot()))
            if not alive:
                return
