"""The site's Zenoh storage: what the stations published, kept where a fleet service that
starts late (or restarts) can ask for it, also for stations that are gone.

A Zenoh storage is a subscriber that keeps what it hears plus a queryable that answers
from it (zenohd's storage manager). This one runs in ``ergoglove fleet --storage``, a
Zenoh *router* session the stations and the fleet service both connect to, so it hears
everything and routes between them whichever of them comes and goes. It keeps the
counted channels (``service.COUNTED`` and ``EVERY_FRAME``) of every station boot for
``keep_s`` (a shift by default), at most ``max_bytes`` (the oldest go first), checks
every message as the fleet does (refused and counted: a storage must not hand forged
data to the fleet), and answers under ``ergoglove/<site>/_storage/`` (``_`` starts no
station name):

- ``boots``: a JSON array of ``{station, boot, worker, first_wall, last_wall, messages}``;
- ``history?station=S;boot=B[;seconds=N][;channels=a,b]``: that boot's envelopes as JSON
  arrays, in replies of at most 200 KiB (as a station's own history).
"""

from __future__ import annotations

import collections
import contextlib
import json
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from . import protocol as p

STORAGE_CHUNK = "_storage"
KEEP_S = 8 * 3600.0
MAX_BYTES = 512 * 1024 * 1024
REPLY_CHUNK = 200 * 1024


def storage_key(site: str, what: str) -> str:
    return f"{p.ROOT}/{site}/{STORAGE_CHUNK}/{what}"


class FleetStorage:
    def __init__(self, zsession: Any, site: str, *, keep_s: float = KEEP_S,
                 max_bytes: int = MAX_BYTES, channels: tuple[str, ...] | None = None,
                 wall: Callable[[], float] = time.time) -> None:
        from .service import COUNTED, EVERY_FRAME

        self.site = p.check_name("site", site)
        self.keep_s = keep_s
        self.max_bytes = max_bytes
        self.wall = wall
        # both ways of counting: a fleet service of either kind backfills from it
        self.channels = tuple(channels or dict.fromkeys((*COUNTED, *EVERY_FRAME)))
        # (station, boot) -> deque of (wall, channel, bytes); insertion order = arrival
        self.boots: dict[tuple[str, str], collections.deque[tuple[float, str, bytes]]] = {}
        self.workers: dict[tuple[str, str], str] = {}
        self.bytes = 0
        self.stored = 0
        self.dropped = 0  # forgotten for keep_s / max_bytes
        self.bad = 0
        self._next_prune = 0.0
        self.bad_reasons: collections.Counter[str] = collections.Counter()
        self._lock = threading.Lock()
        self._subs = [zsession.declare_subscriber(f"{p.ROOT}/{site}/*/{c}", self._on_sample)
                      for c in self.channels]
        self._queryables = [
            zsession.declare_queryable(storage_key(site, w), self._answer(w))
            for w in ("boots", "history")]

    def _on_sample(self, sample: Any) -> None:
        data = sample.payload.to_bytes()
        try:
            env = p.decode(str(sample.key_expr), data)
        except p.PayloadError as e:
            with self._lock:
                self.bad += 1
                self.bad_reasons[str(e).split(":")[0][:60]] += 1
            return
        except Exception as e:  # never let a message stop the storage
            with self._lock:
                self.bad += 1
                self.bad_reasons[type(e).__name__] += 1
            return
        self.store(env, data)

    def store(self, env: p.Envelope, data: bytes) -> None:
        k = (env.station, env.boot)
        with self._lock:
            q = self.boots.get(k)
            if q is None:
                q = self.boots[k] = collections.deque()
            q.append((env.wall, env.channel, data))
            if env.worker:
                self.workers[k] = env.worker
            self.bytes += len(data)
            self.stored += 1
            now = self.wall()
            if self.bytes > self.max_bytes or now >= self._next_prune:
                self._next_prune = now + 1.0  # the age limit at most once a second
                self._prune(now)

    def _prune(self, now: float) -> None:
        """The oldest first, across boots, while over ``keep_s`` or ``max_bytes``."""
        while self.boots:
            k, q = min(self.boots.items(), key=lambda kv: kv[1][0][0] if kv[1] else -1.0)
            if not q:
                del self.boots[k]
                self.workers.pop(k, None)
                continue
            if q[0][0] >= now - self.keep_s and self.bytes <= self.max_bytes:
                return
            _, _, d = q.popleft()
            self.bytes -= len(d)
            self.dropped += 1

    # ------------------------------------------------------------------ queries
    def _answer(self, what: str) -> Callable[[Any], None]:
        k = storage_key(self.site, what)

        def answer(q: Any) -> None:
            try:
                for chunk in self.reply_chunks(what, p.query_params(str(q.parameters))):
                    q.reply(k, chunk)
            except (ValueError, TypeError, KeyError) as e:
                q.reply_err(f"{what}: {e}".encode())
        return answer

    def reply_chunks(self, what: str, params: Mapping[str, str]) -> list[bytes]:
        if what == "boots":
            with self._lock:
                rows = [{"station": s, "boot": b, "worker": self.workers.get((s, b), ""),
                         "first_wall": q[0][0], "last_wall": q[-1][0], "messages": len(q)}
                        for (s, b), q in sorted(self.boots.items()) if q]
            return [json.dumps(rows).encode()]
        station = p.check_name("station", params["station"])
        boot = p.check_name("boot", params["boot"])
        seconds = float(params.get("seconds", self.keep_s))
        if not seconds >= 0:
            raise ValueError("seconds must be >= 0")
        chans = set(filter(None, params.get("channels", "").split(","))) or set(self.channels)
        with self._lock:
            since = self.wall() - seconds
            items = [d for w, c, d in self.boots.get((station, boot), ()) if w >= since
                     and c in chans]
        return p.json_array_chunks(items, REPLY_CHUNK)

    def close(self) -> None:
        for x in (*self._subs, *self._queryables):
            with contextlib.suppress(Exception):  # the session may be closed already
                x.undeclare()


__all__ = ["KEEP_S", "STORAGE_CHUNK", "FleetStorage", "storage_key"]
