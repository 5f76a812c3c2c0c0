"""A station: a live session that also publishes everything it sees over Zenoh.

:class:`StationPublisher` is a ``recording.Session`` sink (like the monitor's state and
the MCAP writer), so a station publishes exactly what a recording of the same session
would hold, through the same codec. It also watches for faults (glove silent, a BNO055
fault flag, decoder errors, the skeleton source failing) and publishes each within
``FAULT_TICK_S`` of it appearing, sends a status twice a second, holds a Zenoh
liveliness token (gone the moment the process or its link is), keeps the last
``history_s`` seconds of its messages and its own :class:`~.ledger.Ledger`, and answers
the queries of docs/fleet.md: identity, settings, calibration, history, ledger.
"""

from __future__ import annotations

import collections
import json
import math
import threading
import time
import uuid
from collections.abc import Callable, Mapping
from typing import Any

from ..ergonomics.skeleton import Skeleton
from ..pipeline import Step
from ..recording import codec
from ..stream.types import GloveSample
from . import protocol as p
from .ledger import Ledger, LevelRuns, Shifts

STATUS_PERIOD_S = 0.5
FAULT_TICK_S = 0.1
EXPRESS = ("levels", "decisions", "robot", "fault", "status")  # sparse: never batched
LEVELS_HEARTBEAT_S = 1.0  # the open level run is published this often
GLOVE_SILENT_S = 0.5  # no sample for this long: the glove is silent (monitor's rule too)
HISTORY_CHUNK = 200 * 1024  # bytes of envelopes per history reply (under MAX_PAYLOAD)


class StationPublisher:
    """Publish a session under ``ergoglove/<site>/<station>/...`` on ``zsession``.

    ``inner``: another sink fed the same calls (a monitor state, a recording writer).
    ``identity``/``settings``/``calibration``: what the queries of those names answer.
    ``counters``: returns the session's counters for the status (samples, decoder
    errors...). ``skeleton_error``: returns the skeleton source's error text, if any.
    """

    def __init__(self, zsession: Any, site: str, station: str, *, worker: str = "",
                 identity: Mapping[str, Any] | None = None,
                 settings: Mapping[str, Any] | None = None,
                 calibration: Mapping[str, Any] | None = None,
                 history_s: float = 300.0, inner: Any = None,
                 counters: Callable[[], Mapping[str, int]] | None = None,
                 skeleton_error: Callable[[], str] | None = None,
                 shifts: Shifts | None = None,
                 wall: Callable[[], float] = time.time,
                 mono: Callable[[], float] = time.monotonic,
                 boot: str | None = None) -> None:
        self.site = p.check_name("site", site)
        self.station = p.check_name("station", station)
        self.worker = p.check_name("worker", worker) if worker else ""
        self.boot = boot or uuid.uuid4().hex[:16]
        self.z = zsession
        self.inner = inner
        self.history_s = history_s
        self.wall = wall
        self.mono = mono
        self.counters = counters
        self.skeleton_error = skeleton_error
        self.identity = {"site": site, "station": station, "worker": self.worker,
                         "boot": self.boot, "format": p.FORMAT, "version": p.VERSION,
                         **dict(identity or {})}
        self.settings = dict(settings or {})
        self.calibration = dict(calibration or {})
        self.ledger = Ledger(site, station, self.boot, self.worker, shifts or Shifts())
        self.published = 0
        self.samples = 0
        self.skeletons = 0
        self.steps = 0
        self.decisions = 0
        self.glove_gaps = 0
        self.action_level = 0
        self.assistant = ""
        self.ended = ""
        self.active: dict[str, str] = {}  # fault kind -> detail
        self.started = mono()
        self._last_sample: float | None = None
        self._sensor_fault = ""
        self._decoder_errors = 0
        self._decoder_errors_at = -math.inf
        self._seq: dict[str, int] = collections.defaultdict(int)
        self._history: collections.deque[tuple[float, str, bytes]] = collections.deque()
        self._lock = threading.Lock()
        # The level runs of the scored frames (the ``levels`` channel), per kind; its own
        # lock, taken before _lock, so a heartbeat and a frame's run end keep their order.
        self._runs: dict[str, LevelRuns] = {}
        self._runs_lock = threading.Lock()
        self._stop = threading.Event()
        self._closed = False  # set under _lock by close(): no put after it
        self.put_errors = 0
        self.last_put_error = ""
        import zenoh

        # BLOCK, not Zenoh's default DROP for puts: a full queue to a slow fleet waits
        # rather than losing what the counts are made of (the session thread is not the
        # glove's reader: the transport buffers meanwhile). The few messages a second
        # the fleet counts by default go ``express`` (Zenoh sends them at once instead of
        # batching them with others); the 100 Hz channels are batched.
        self._pubs = {c: zsession.declare_publisher(
            p.key(site, station, c), congestion_control=zenoh.CongestionControl.BLOCK,
            express=c in EXPRESS) for c in p.CHANNELS}
        self._queryables = [
            zsession.declare_queryable(p.query_key(site, station, w), self._answer(w))
            for w in p.QUERIES]
        self._token = zsession.liveliness().declare_token(p.alive_key(site, station))
        self._thread = threading.Thread(target=self._watch, name=f"station-{station}",
                                        daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ publishing
    def publish(self, channel: str, msg: dict[str, Any]) -> p.Envelope:
        """Number, keep (ledger, history) and put one message. A put that fails (the
        session closing, a link gone) loses nothing the fleet can ask back: the message
        is in the history and the ledger, and the session goes on (counted in
        ``put_errors``). After :meth:`close` nothing is put any more."""
        with self._lock:
            seq = self._seq[channel]
            self._seq[channel] = seq + 1
            env = p.Envelope(self.site, self.station, self.worker, self.boot, channel, seq,
                             self.wall(), msg)
            data = env.encode()
            self.ledger.add(env)
            h = self._history
            h.append((env.wall, channel, data))
            while h and h[0][0] < env.wall - self.history_s:
                h.popleft()
            self.published += 1
            if self._closed:
                return env
            # Under the lock: the order on the wire is the order of the seq numbers, and
            # close() undeclares no publisher while a put is in it (Zenoh refuses with
            # "Already borrowed").
            try:
                self._pubs[channel].put(data)
            except Exception as e:  # zenoh.ZError, RuntimeError from the binding
                self.put_errors += 1
                self.last_put_error = f"{type(e).__name__}: {e}"[:200]
        return env

    # ------------------------------------------------------------------ Sink
    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        if self.inner is not None:
            self.inner.raw(t, data, event)

    def sample(self, s: GloveSample, t: float | None) -> None:
        if self.inner is not None:
            self.inner.sample(s, t)
        self.samples += 1
        self.glove_gaps += s.gap
        self._last_sample = self.mono()
        bad = [n for n, r in zip(("hand", "forearm"), s.sensors, strict=True) if r.fault]
        self._sensor_fault = ", ".join(bad)
        self.publish("samples", codec.sample_json(s, t))

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> None:
        if self.inner is not None:
            self.inner.skeleton(sk, source_time)
        self.skeletons += 1
        self.publish("skeleton", codec.skeleton_json(sk, source_time))

    def step(self, step: Step) -> None:
        if self.inner is not None:
            self.inner.step(step)
        self.steps += 1
        self.action_level = int(step.frame.scores.action_level) if step.frame.valid else 0
        self.assistant = step.status
        if step.decision is not None:
            self.decisions += 1
        for topic, msg in codec.step_messages(step):
            channel = _CHANNEL_OF[topic]
            if channel != "rula":
                self.publish(channel, msg)
                continue
            with self._runs_lock:
                env = self.publish(channel, msg)
                runs = self._runs.get(msg["kind"])
                if runs is None:
                    runs = self._runs[msg["kind"]] = LevelRuns(msg["kind"])
                level = int(msg["scores"].get("action_level", 0)) if msg["valid"] else 0
                for run in runs.frame(float(msg["t"]), min(max(level, 0), 4), env.wall):
                    self.publish("levels", run)

    def levels_heartbeat(self, close: bool = False) -> None:
        """Publish every open level run so far (``close``: as closed, the session is
        ending)."""
        with self._runs_lock:
            for runs in self._runs.values():
                run = runs.close() if close else runs.heartbeat()
                if run is not None:
                    self.publish("levels", run)

    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> None:
        if self.inner is not None:
            self.inner.robot(t, kind, decision_id, command=command, result=result,
                             simulated=simulated)
        self.publish("robot", codec.robot_json(t, kind, decision_id, command=command,
                                               result=result, simulated=simulated))

    # ------------------------------------------------------------------ faults, status
    def _fault(self, kind: str, active: bool, detail: str = "") -> None:
        if active == (kind in self.active) and (not active or self.active[kind] == detail):
            return
        if active:
            self.active[kind] = detail
        else:
            self.active.pop(kind, None)
        self.publish("fault", {"t": self.wall(), "kind": kind, "active": active,
                               "detail": detail[:200]})

    def check_faults(self) -> None:
        now = self.mono()
        last = self._last_sample
        silent_for = now - (self.started if last is None else last)
        self._fault("glove_silent", silent_for > GLOVE_SILENT_S,
                    "no glove sample yet" if last is None else "no glove sample")
        self._fault("sensor_fault", bool(self._sensor_fault),
                    f"BNO055 fault: {self._sensor_fault}" if self._sensor_fault else "")
        c = dict(self.counters()) if self.counters is not None else {}
        errs = sum(int(c.get(k, 0)) for k in ("crc_errors", "truncated", "oversize",
                                              "bad_version", "unknown_type", "malformed"))
        if errs > self._decoder_errors:
            self._decoder_errors_at = now
        # Raised on a new error, held for a second after the last one (no flapping).
        recent = now - self._decoder_errors_at < 1.0
        self._fault("decoder_errors", recent, f"{errs} decoder errors" if recent else "")
        self._decoder_errors = errs
        sk = self.skeleton_error() if self.skeleton_error is not None else ""
        self._fault("skeleton_error", bool(sk), sk or "")

    def status(self) -> dict[str, Any]:
        return {"t": self.wall(), "uptime_s": self.mono() - self.started,
                "samples": self.samples, "skeletons": self.skeletons, "steps": self.steps,
                "decisions": self.decisions, "glove_gaps": self.glove_gaps,
                "decoder_errors": self._decoder_errors, "faults": sorted(self.active),
                "action_level": self.action_level, "assistant": self.assistant,
                "ended": self.ended}

    def _watch(self) -> None:
        next_status = self.mono()
        next_levels = self.mono() + LEVELS_HEARTBEAT_S
        while not self._stop.wait(FAULT_TICK_S):
            try:
                self.check_faults()
                if self.mono() >= next_status:
                    next_status += STATUS_PERIOD_S
                    self.publish("status", self.status())
                if self.mono() >= next_levels:
                    next_levels += LEVELS_HEARTBEAT_S
                    self.levels_heartbeat()
            except Exception:  # a closed Zenoh session (stopping, or closed under us)
                if self._stop.is_set() or self.z.is_closed():
                    return
                raise

    # ------------------------------------------------------------------ queries
    def _answer(self, what: str) -> Callable[[Any], None]:
        k = p.query_key(self.site, self.station, what)

        def answer(q: Any) -> None:
            try:
                params = p.query_params(str(q.parameters))
                for chunk in self.reply_chunks(what, params):
                    q.reply(k, chunk)  # always our own key: the ACL allows only that
            except (ValueError, TypeError) as e:
                q.reply_err(f"{what}: {e}".encode())
        return answer

    def reply_chunks(self, what: str, params: Mapping[str, str]) -> list[bytes]:
        if what == "identity":
            return [json.dumps(self.identity).encode()]
        if what == "settings":
            return [json.dumps(self.settings).encode()]
        if what == "calibration":
            return [json.dumps(self.calibration).encode()]
        if what == "ledger":
            with self._lock:
                return [json.dumps(self.ledger.to_json()).encode()]
        if what == "history":
            seconds = float(params.get("seconds", self.history_s))
            if not seconds >= 0:
                raise ValueError("seconds must be >= 0")
            chans = set(filter(None, params.get("channels", "").split(","))) or set(
                p.CHANNELS)
            with self._lock:
                since = self.wall() - seconds
                items = [d for w, c, d in self._history if w >= since and c in chans]
            return p.json_array_chunks(items, HISTORY_CHUNK)
        raise ValueError(f"unknown query {what!r}")

    # ------------------------------------------------------------------ end
    def close(self, reason: str = "stopped") -> None:
        """Say why the session ended, then leave (the token goes with it). Safe while
        other threads still publish (a session thread that has not stopped yet) and
        when the fleet or the link vanished meanwhile: what comes after is kept in the
        history, not put; a publisher or a queryable Zenoh cannot undeclare any more
        (its session closed) is left to the session's close."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.ended = reason
        self.levels_heartbeat(close=True)
        self._fault("session_ended", True, reason)
        self.publish("status", self.status())
        with self._lock:
            self._closed = True  # no put from now on: the undeclares below are alone
        for x in (self._token, *self._queryables, *self._pubs.values()):
            try:
                x.undeclare()
            except Exception as e:  # the session closed under us: nothing to undeclare
                self.last_put_error = f"undeclare: {type(e).__name__}: {e}"[:200]


_CHANNEL_OF = {t: c for c, t in p.RECORDED.items()}

__all__ = ["StationPublisher"]
