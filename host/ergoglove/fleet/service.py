"""The fleet service: subscribes to one site and keeps, per station and per worker, the
time at each RULA action level, decisions and faults, over a rolling window and per
shift.

Stations come and go. A station is *online* while its Zenoh liveliness token exists
(Zenoh drops it as soon as the station's link closes: a killed process is seen at
once) and *silent* when nothing has come from it for ``silent_after_s`` (a hung
process, a cut cable that TCP has not noticed yet). Every station boot has its own
:class:`~.ledger.Ledger`; a boot the service has not seen (a station that started, or
the service itself restarting mid-shift) is recovered by asking the station for its
ledger and history, and a station that returns after a gap is asked for its history:
what the live stream missed is filled in, and what both gave is counted once.

Bad payloads - not JSON, a wrong version, a schema violation, an envelope naming
another station than its key - are refused and counted (``bad``), never raised.
"""

from __future__ import annotations

import collections
import contextlib
import json
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from . import protocol as p
from .ledger import LEVELS, Ledger, Shifts, add_levels

RECOVER_TIMEOUT_S = 2.0
FIFO_DEPTH = 8192  # samples queued before Zenoh's reader waits for us
DRAINED = ("rula", "levels")  # the channels read from a FIFO (the rest: callbacks)
# What the counts are made of. The time at each action level comes from the run-length
# encoding of the scored frames (``levels``: a message when a level run ends, and a
# heartbeat a second), the same totals as counting every frame (``rula``, ~100 a second
# per station: EVERY_FRAME, ``fleet --every-frame``). The 100 Hz samples, skeleton
# frames, angles and (by default) the scored frames are for whoever wants them (a live
# view, a recording with --all-channels): Zenoh does not send a key nobody subscribes
# to, so by default they never leave the station.
COUNTED = ("levels", "decisions", "robot", "fault", "status")
EVERY_FRAME = ("rula", "decisions", "robot", "fault", "status")


@dataclass
class StationState:
    site: str
    name: str
    worker: str = ""
    online: bool = False
    silent: bool = False
    boot: str = ""
    boots: dict[str, Ledger] = field(default_factory=dict)
    restarts: int = 0  # boots after the first one seen
    left: int = 0  # times it went offline
    returned: int = 0
    last_rx: float | None = None  # monotonic receive time of its last message
    last_status: dict[str, Any] = field(default_factory=dict)
    recovered: int = 0  # boots whose ledger came back from the station
    _pending: dict[str, list[p.Envelope]] = field(default_factory=dict, repr=False)


@dataclass(frozen=True)
class Totals:
    """Per station or per worker, summed over boots (what the view and report show)."""

    name: str
    level_s: list[float]
    window_s: list[float]
    shift_s: list[float]
    decisions: int
    shift_decisions: int
    faults: int
    active_faults: list[str]
    gaps: int
    received: int
    duplicates: int
    online: bool = True
    silent: bool = False
    restarts: int = 0
    left: int = 0
    worker: str = ""
    action_level: int = 0  # of the station's last scored frame (its status); 0 = none

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


class FleetService:
    """Watch ``site`` on ``zsession``; :meth:`snapshot` for the view, :meth:`close`."""

    def __init__(self, zsession: Any, site: str, *, window_s: float = 600.0,
                 shifts: Shifts | None = None, silent_after_s: float = 1.0,
                 recover: bool = True, recorder: Any = None,
                 channels: tuple[str, ...] = COUNTED,
                 wall: Callable[[], float] = time.time,
                 mono: Callable[[], float] = time.monotonic) -> None:
        self.z = zsession
        self.site = p.check_name("site", site)
        self.window_s = window_s
        self.shifts = shifts or Shifts()
        self.silent_after_s = silent_after_s
        self.recover = recover
        self.recorder = recorder
        self.wall = wall
        self.mono = mono
        self.stations: dict[str, StationState] = {}
        self.bad = 0
        self.bad_reasons: collections.Counter[str] = collections.Counter()
        self.last_bad = ""
        self.received = 0
        self.events: collections.deque[tuple[float, str]] = collections.deque(maxlen=500)
        self.events_total = 0
        self.on_update: Callable[[p.Envelope], None] | None = None  # after each message
        self._lock = threading.RLock()
        self._stop = threading.Event()
        unknown = set(channels) - set(p.CHANNELS)
        if unknown:
            raise ValueError(f"unknown channels {sorted(unknown)}")
        self.channels = tuple(channels)
        # Which of a ledger's two exposure counts the totals read: the frames' if the
        # service hears them (not both: the same seconds twice), else the runs'.
        self.exposure = "rula" if "rula" in self.channels else "levels"
        # One subscriber per channel: a key of no channel is not subscribed to, so it
        # never reaches the service. The scored frames (``rula``: 100 a second per
        # station, nearly all the traffic) go into a FIFO that one thread of ours
        # drains, not to a callback: a callback takes the interpreter lock on one of
        # Zenoh's reader threads for every message, and with many links those threads
        # hand the lock to each other at every message (bench/bench_fleet.py). A full
        # FIFO blocks Zenoh's reader: back-pressure to the stations (they put with
        # BLOCK), no loss. The few other messages keep their callbacks.
        import zenoh

        self._subs = []
        self._drains = []
        for c in self.channels:
            k = f"{p.ROOT}/{site}/*/{c}"
            if c in DRAINED:
                sub = zsession.declare_subscriber(k, zenoh.handlers.FifoChannel(FIFO_DEPTH))
                self._drains.append(threading.Thread(
                    target=self._drain, args=(sub.handler,), name=f"fleet-rx-{c}",
                    daemon=True))
            else:
                sub = zsession.declare_subscriber(k, self._on_sample)
            self._subs.append(sub)
        for th in self._drains:
            th.start()
        self._live = zsession.liveliness().declare_subscriber(
            f"{p.ROOT}/{site}/*/alive", self._on_alive, history=True)
        self._thread = threading.Thread(target=self._watch, name="fleet-watch", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ input
    def _refuse(self, why: str) -> None:
        with self._lock:
            self.bad += 1
            self.bad_reasons[why.split(":")[0][:60]] += 1
            self.last_bad = why[:200]

    def _drain(self, handler: Any) -> None:
        """Hand every sample of one subscriber's FIFO to :meth:`_on_sample`, until the
        subscriber is undeclared (Zenoh closes the FIFO) or the session closes."""
        while True:
            try:
                sample = handler.recv()  # blocks without the interpreter lock
            except Exception:  # closed: the service or the session is stopping
                return
            while sample is not None:
                self._on_sample(sample)
                try:
                    sample = handler.try_recv()  # what queued meanwhile, without waiting
                except Exception:
                    return

    def _on_sample(self, sample: Any) -> None:
        try:
            env = p.decode(str(sample.key_expr), sample.payload.to_bytes())
        except p.PayloadError as e:
            self._refuse(str(e))
            return
        except Exception as e:  # never let a message stop the service
            self._refuse(f"{type(e).__name__}: {e}")
            return
        self.ingest(env, live=True)

    def _event(self, text: str) -> None:
        self.events.append((self.wall(), text))
        self.events_total += 1  # a view shows each once (the deque forgets)

    def _station(self, name: str) -> StationState:
        st = self.stations.get(name)
        if st is None:
            st = self.stations[name] = StationState(self.site, name)
        return st

    def ingest(self, env: p.Envelope, live: bool = False) -> bool:
        """Count one message; False if it was a duplicate or is held for recovery."""
        if env.site != self.site:
            self._refuse(f"site {env.site!r} is not {self.site!r}")
            return False
        start_recovery = False
        with self._lock:
            st = self._station(env.station)
            if live:
                st.last_rx = self.mono()
                if st.silent:
                    st.silent = False
                    self._event(f"{env.station}: heard again")
            if env.worker:
                st.worker = env.worker
            led = st.boots.get(env.boot)
            if led is None and env.boot in st._pending:
                st._pending[env.boot].append(env)
                return False
            if led is None:
                if st.boots:
                    st.restarts += 1
                    self._event(f"{env.station}: restarted (boot {env.boot})")
                else:
                    self._event(f"{env.station}: first heard (boot {env.boot})")
                st.boot = env.boot
                if self.recover and live:
                    st._pending[env.boot] = [env]
                    start_recovery = True
                else:
                    led = st.boots[env.boot] = Ledger(self.site, env.station, env.boot,
                                                      env.worker, self.shifts,
                                                      exposure=self.exposure)
            if led is not None:
                fresh = led.add(env)
                if fresh:
                    self.received += 1
                    if env.channel == "status":
                        st.last_status = dict(env.msg)
                    if env.channel == "fault" and env.msg["active"]:
                        self._event(f"{env.station}: fault {env.msg['kind']} "
                                    f"{env.msg['detail']}".rstrip())
        if start_recovery:
            threading.Thread(target=self._recover, args=(env.station, env.boot),
                             name=f"fleet-recover-{env.station}", daemon=True).start()
            return False
        if led is not None and fresh:
            if self.recorder is not None:
                self.recorder.message(env)
            if self.on_update is not None:
                self.on_update(env)
        return led is not None and fresh

    def _on_alive(self, sample: Any) -> None:
        try:
            parts = str(sample.key_expr).split("/")
            name = parts[2]
            p.check_name("station", name)
        except (IndexError, ValueError):
            self._refuse(f"liveliness token {str(sample.key_expr)[:80]!r}")
            return
        put = "PUT" in str(sample.kind)
        backfill = False
        with self._lock:
            st = self._station(name)
            if put and not st.online:
                st.online = True
                if st.left:
                    st.returned += 1
                    backfill = True
                self._event(f"{name}: online")
            elif not put and st.online:
                st.online = False
                st.left += 1
                self._event(f"{name}: left")
        if backfill and self.recover:
            threading.Thread(target=self._backfill, args=(name,), daemon=True).start()

    def _watch(self) -> None:
        while not self._stop.wait(0.1):
            now = self.mono()
            with self._lock:
                for st in self.stations.values():
                    if (not st.silent and st.last_rx is not None
                            and now - st.last_rx > self.silent_after_s):
                        st.silent = True
                        self._event(f"{st.name}: silent for {self.silent_after_s:g} s")
                    for led in st.boots.values():
                        led.prune(self.wall(), max(self.window_s, 60.0) + 60.0)

    # ------------------------------------------------------------------ recovery
    def _get(self, name: str, what: str, params: str = "") -> list[bytes]:
        return self._get_key(p.query_key(self.site, name, what), params)

    def _get_key(self, want: str, params: str = "") -> list[bytes]:
        """The replies sent under ``want`` itself (access control keeps a station's
        replies to its own keys; anything else is not its answer)."""
        sel = want + (f"?{params}" if params else "")
        import zenoh

        out = []
        # NONE: Zenoh's default consolidation keeps only the latest reply per key, and a
        # history comes as several replies under one key (chunks of 200 KiB). BLOCK: the
        # replies inherit the query's congestion control, and DROP loses chunks when
        # the link's queue is full.
        for r in self.z.get(sel, timeout=RECOVER_TIMEOUT_S,
                            consolidation=zenoh.ConsolidationMode.NONE,
                            congestion_control=zenoh.CongestionControl.BLOCK):
            ok = r.ok
            if ok is not None and str(ok.key_expr) == want:
                out.append(ok.payload.to_bytes())
        return out

    def _history(self, name: str) -> list[p.Envelope]:
        return self._envelopes(self._get(name, "history",
                                         "channels=" + ",".join(self.channels)), name)

    def _envelopes(self, chunks: list[bytes], name: str, source: str = "history"
                   ) -> list[p.Envelope]:
        """The envelopes of ``name`` in history replies (JSON arrays), each checked."""
        envs = []
        for chunk in chunks:
            try:
                items = json.loads(chunk)
                if not isinstance(items, list):
                    raise p.PayloadError(f"{source} reply is not a list")
            except (ValueError, RecursionError) as e:
                self._refuse(f"{source} of {name}: {e}")
                continue
            for item in items:
                try:
                    env = p.decode(None, json.dumps(item).encode())
                except p.PayloadError as e:
                    self._refuse(f"{source} of {name}: {e}")
                    continue
                if env.channel not in self.channels:
                    continue  # not asked for (a station may answer with more)
                if env.station != name:
                    self._refuse(f"{source} of {name} holds {env.station}'s messages")
                    continue
                envs.append(env)
        return envs

    def _recover(self, name: str, boot: str) -> None:
        """A boot seen for the first time: start from the station's own ledger (what it
        published before we listened), then what arrived meanwhile."""
        led: Ledger | None = None
        try:
            for chunk in self._get(name, "ledger"):
                try:
                    cand = Ledger.from_json(json.loads(chunk), self.shifts, self.exposure)
                except ValueError as e:
                    self._refuse(f"ledger of {name}: {e}")
                    continue
                if (cand.site, cand.station, cand.boot) == (self.site, name, boot):
                    led = cand
            history = self._history(name) if led is not None else []
        except Exception as e:  # the station went away meanwhile: start from scratch
            self._refuse(f"recovering {name}: {type(e).__name__}: {e}")
            history = []
        with self._lock:
            st = self._station(name)
            pending = st._pending.pop(boot, [])
            recovered = led is not None
            if led is None:
                led = Ledger(self.site, name, boot, st.worker, self.shifts,
                             exposure=self.exposure)
            st.boots[boot] = led
        done: set[tuple[str, int]] = set()
        for env in [*history, *pending]:
            if env.boot != boot or (env.channel, env.seq) in done:
                continue
            done.add((env.channel, env.seq))
            if not self.ingest(env) and self.recorder is not None:
                # Counted by the station's ledger before we listened: not new to the
                # totals, but new to the file, so a report of the file sees it once.
                self.recorder.message(env)
        if recovered:  # counted, and in the recording: done
            with self._lock:
                st.recovered += 1
                self._event(f"{name}: ledger recovered ({led.received()} messages)")

    def _backfill(self, name: str) -> None:
        """A station back after a gap: what it kept and we missed."""
        for env in self._history(name):
            self.ingest(env)

    def recover_all(self) -> int:
        """At start: ask every station of the site for its ledger and history now (not
        only when it next speaks). Returns how many stations answered."""
        names = set()
        for r in self.z.get(f"{p.ROOT}/{self.site}/*/query/identity",
                            timeout=RECOVER_TIMEOUT_S):
            ok = r.ok
            if ok is None:
                continue
            try:
                site, name, _ = str(ok.key_expr).split("/")[1:4]
                ident = json.loads(ok.payload.to_bytes())
                boot = str(ident["boot"])
                p.check_name("station", name)
                p.check_name("boot", boot)
            except (ValueError, KeyError, TypeError) as e:
                self._refuse(f"identity reply: {e}")
                continue
            with self._lock:
                st = self._station(name)
                if boot in st.boots or boot in st._pending:
                    continue
                st._pending[boot] = []
                st.boot = boot
            names.add(name)
            self._recover(name, boot)
        return len(names)

    def recover_storage(self) -> int:
        """Ask the site's Zenoh storage (``fleet --storage``, if there is one) for every
        station boot it keeps, and count what it gives back: the boots of stations that
        are gone or restarted, and whatever the live stream missed. Anything counted
        already (live, or from a station's own ledger) is a duplicate and is not counted
        again. Returns how many boots the storage listed."""
        from .storage import storage_key

        rows: list[Any] = []
        for chunk in self._get_key(storage_key(self.site, "boots")):
            try:
                rows = json.loads(chunk)
                if not isinstance(rows, list):
                    raise ValueError("not a list")
            except (ValueError, RecursionError) as e:
                self._refuse(f"storage boots: {e}")
                rows = []
        n = 0
        for row in rows:
            try:
                name = p.check_name("station", row["station"])
                boot = p.check_name("boot", row["boot"])
            except (KeyError, TypeError, ValueError) as e:
                self._refuse(f"storage boots: {e}")
                continue
            n += 1
            params = f"station={name};boot={boot};channels=" + ",".join(self.channels)
            for env in self._envelopes(self._get_key(storage_key(self.site, "history"),
                                                     params), name, "storage"):
                if env.boot == boot:
                    self.ingest(env)
        if n:
            self._event(f"storage: {n} station boot(s) given back")
        return n

    # ------------------------------------------------------------------ reading
    def _totals(self, name: str, ledgers: list[Ledger], st: StationState | None,
                now: float) -> Totals:
        shift = self.shifts.label(now)
        lv, win, sh = [0.0] * LEVELS, [0.0] * LEVELS, [0.0] * LEVELS
        dec = sdec = faults = gaps = rec = dup = 0
        active: set[str] = set()
        for led in ledgers:
            lv = add_levels(lv, led.level_s)
            win = add_levels(win, led.window(now, self.window_s))
            sh = add_levels(sh, led.by_shift.get(shift, [0.0] * LEVELS))
            dec += led.decisions
            sdec += led.decisions_by_shift.get(shift, 0)
            faults += led.faults
            gaps += led.gaps()
            rec += led.received()
            dup += led.duplicates
        if st is not None and st.boot in st.boots:
            active = set(st.boots[st.boot].active_faults)
        return Totals(name, lv, win, sh, dec, sdec, faults, sorted(active), gaps, rec, dup,
                      online=st.online if st else True, silent=st.silent if st else False,
                      restarts=st.restarts if st else 0, left=st.left if st else 0,
                      worker=st.worker if st else name,
                      action_level=int(st.last_status.get("action_level", 0)) if st else 0)

    def station_totals(self) -> list[Totals]:
        now = self.wall()
        with self._lock:
            return [self._totals(n, list(st.boots.values()), st, now)
                    for n, st in sorted(self.stations.items())]

    def worker_totals(self) -> list[Totals]:
        now = self.wall()
        with self._lock:
            by: dict[str, list[Ledger]] = collections.defaultdict(list)
            for st in self.stations.values():
                for led in st.boots.values():
                    by[led.worker or f"({st.name})"].append(led)
            return [self._totals(w, leds, None, now) for w, leds in sorted(by.items())]

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            return {"site": self.site, "wall": self.wall(), "shift": self.shifts.label(
                self.wall()), "window_s": self.window_s,
                "stations": [t.to_json() for t in self.station_totals()],
                "workers": [t.to_json() for t in self.worker_totals()],
                "counts": self.exposure,  # time at level from "levels" or "rula"
                "received": self.received, "bad": self.bad,
                "bad_reasons": dict(self.bad_reasons), "last_bad": self.last_bad,
                "events": list(self.events)[-20:], "events_total": self.events_total}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        for s in (*self._subs, self._live):
            with contextlib.suppress(Exception):  # the session may be closed already
                s.undeclare()
        for th in self._drains:  # their FIFOs are closed now: they end
            th.join(timeout=1.0)


def totals_by_name(totals: list[Totals]) -> Mapping[str, Totals]:
    return {t.name: t for t in totals}


__all__ = ["COUNTED", "EVERY_FRAME", "FleetService", "StationState", "Totals", "totals_by_name"]
