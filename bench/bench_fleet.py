"""Many stations into one fleet service: Zenoh vs plain UDP JSON, in the same run.

    python bench/bench_fleet.py [--stations 1,10,50,200] [--seconds 5] [--json FILE]
                                [--no-doc] [--station-procs K]

Each simulated station publishes what a real station publishes for a real session (the
synthetic session of tests/recording: 100 Hz glove samples, 30 Hz skeleton frames, the
angles and RULA of every scored frame, decisions, robot events), paced at the session's
own rate, each message in the fleet envelope (docs/fleet.md) with its own station name,
boot and sequence numbers. The receiving side does the same work in both cases: decode
and check every envelope of the channels the fleet counts (``fleet.service.COUNTED``:
RULA, decisions, robot, fault, status) and count it in the station's ledger. The
stations run in their own process (K of them with ``--station-procs K``): real stations
are other machines and do not share the fleet's interpreter lock. Zenoh: stations
publish every channel on up to 10 Zenoh peer sessions per process connected over
tcp/127.0.0.1 to the fleet service's session (``FleetService``, the real one); Zenoh
sends a key only where it is subscribed, so the samples, skeleton frames and angles cost
the station a put and never cross the link. Baseline: the same envelope bytes as UDP
datagrams on 127.0.0.1 (the transport of the existing skeleton feed), one socket per
sending session, into one receiving socket; its stations send only the counted
channels (a feed built for the fleet would not send what nobody reads).

Measured, on one clock (``time.time``, the machine's real-time clock, read by the
stations' processes and the fleet's alike): throughput (messages counted per second),
p99 latency from a message's publish to the moment the fleet has counted it, messages
not counted 2 s after the last publish (lost, or still queued behind a receiver that
cannot keep up: both fail "no message lost"), CPU seconds of the receiving process and
of the stations' processes per station-second, and the resident memory the receiver
grew by. Stations and fleet share the machine's 2 cores: when the stations cannot keep
the pace, the achieved rate is what is reported.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import os
import socket
import statistics
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import orjson

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "host"))
sys.path.insert(0, str(ROOT / "tests" / "recording"))

import rec_synth  # noqa: E402

from common import Figure, report  # noqa: E402
from ergoglove.fleet import protocol as p  # noqa: E402
from ergoglove.fleet.ledger import Ledger, LevelRuns  # noqa: E402
from ergoglove.fleet.service import COUNTED, EVERY_FRAME  # noqa: E402
from ergoglove.fleet.station import EXPRESS, LEVELS_HEARTBEAT_S  # noqa: E402
from ergoglove.pipeline import Pipeline  # noqa: E402
from ergoglove.recording import Session, codec  # noqa: E402
from ergoglove.recording import schema as rs  # noqa: E402

SITE = "bench"
MAX_SESSIONS = 10
CMD = "python bench/bench_fleet.py"


# --------------------------------------------------------------------------- data
class _Timeline:
    """(session-time offset, channel, msg JSON bytes) of one real session, in order."""

    def __init__(self, seconds: float) -> None:
        self.items: list[tuple[float, str, bytes]] = []
        # the station's levels channel, as StationPublisher makes it (its 10 s buckets
        # on the session clock here: the messages are built once for every station)
        self._runs: dict[str, LevelRuns] = {}
        self._next_beat = LEVELS_HEARTBEAT_S
        self.glove_frames: list[tuple[float, float]] = []  # (offset, data time t)
        info = rec_synth.session_info()
        session = Session(Pipeline.from_config(info.calibration, info.config), self,
                          robot_done_after=0.7)
        self._t0 = 1000.0
        self._now = self._t0
        session.connect(999.9)
        for kind, t, x in rec_synth.events(seconds, t0=self._t0):
            self._now = t
            if kind == "raw":
                session.raw(t, x)
            else:
                session.skeleton(x)

    def _add(self, channel: str, msg: dict[str, Any]) -> None:
        self.items.append((self._now - self._t0, channel,
                           json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()))

    # the Session sink
    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        pass

    def sample(self, s: Any, t: float | None) -> None:
        self._add("samples", codec.sample_json(s, t))

    def skeleton(self, sk: Any, source_time: float | None = None) -> None:
        self._add("skeleton", codec.skeleton_json(sk, source_time))

    def step(self, step: Any) -> None:
        off = self._now - self._t0
        if off >= self._next_beat:  # the station's heartbeat, once a second
            self._next_beat += LEVELS_HEARTBEAT_S
            for runs in self._runs.values():
                hb = runs.heartbeat()
                if hb is not None:
                    self._add("levels", hb)
        for topic, msg in codec.step_messages(step):
            channel = {v: k for k, v in p.RECORDED.items()}[topic]
            self._add(channel, msg)
            if channel == "rula":
                runs = self._runs.setdefault(msg["kind"], LevelRuns(msg["kind"]))
                level = int(msg["scores"].get("action_level", 0)) if msg["valid"] else 0
                for run in runs.frame(float(msg["t"]), min(max(level, 0), 4), self._now):
                    self._add("levels", run)
                if msg["kind"] == "glove":
                    self.glove_frames.append((off, float(msg["t"])))

    def robot(self, t: float, kind: str, decision_id: int | None, **kw: Any) -> None:
        self._add("robot", codec.robot_json(t, kind, decision_id, **kw))


def _envelope(station: str, boot: str, channel: str, seq: int, wall: float,
              msg: bytes) -> bytes:
    # The bytes Envelope.encode() would give (keys in its order), built without
    # re-encoding the payload for every station.
    return (b'{"format":"ergoglove-fleet","v":1,"site":"' + SITE.encode()
            + b'","station":"' + station.encode() + b'","worker":"w-' + station.encode()
            + b'","boot":"' + boot.encode() + b'","channel":"' + channel.encode()
            + b'","seq":' + str(seq).encode() + b',"wall":' + repr(wall).encode()
            + b',"msg":' + msg + b"}")


def phase(k: int) -> float:
    """Station ``k``'s session starts this long after the run's start: real stations do
    not run in lock-step, so their heartbeats and level changes do not all come in one
    burst (spread over one heartbeat period, the golden ratio's way)."""
    return (k * 0.6180339887) % 1.0 * LEVELS_HEARTBEAT_S


def _publish(items: list[tuple[float, str, bytes]], stations: range, seconds: float,
             send: Callable[[int, str, str, bytes], None], counted: tuple[str, ...],
             only: tuple[str, ...] | None = None) -> tuple[int, float, float]:
    """Pace ``stations`` through the timeline, each from its own :func:`phase`; returns
    (messages sent on the ``counted`` channels, elapsed, start). ``only``: the channels
    sent at all (default every one)."""
    names = {k: f"st{k:03d}" for k in stations}
    seqs = {k: dict.fromkeys(p.CHANNELS, 0) for k in stations}
    items = [it for it in items if it[0] <= seconds and (only is None or it[1] in only)]
    sched = sorted((off + phase(k), k, n) for k in stations
                   for n, (off, _, _) in enumerate(items))
    start = time.time()
    sent = 0
    i = 0
    while i < len(sched):
        delay = start + sched[i][0] - time.time()
        if delay > 0:
            time.sleep(delay)
        now = time.time()
        while i < len(sched) and start + sched[i][0] <= now:  # everything due now
            _, k, n = sched[i]
            _, channel, msg = items[n]
            seq = seqs[k][channel]
            seqs[k][channel] = seq + 1
            send(k, names[k], channel, _envelope(names[k], "b" + names[k], channel, seq,
                                                 time.time(), msg))
            sent += channel in counted
            i += 1
    return sent, time.time() - start, start


def _stations_process(conn: Any, transport: str, where: str, stations: range,
                      seconds: float, items: list[tuple[float, str, bytes]],
                      counted: tuple[str, ...]) -> None:
    """A process of simulated stations (real stations are other machines: they do not
    share the fleet's interpreter lock). Both ends stamp and read ``time.time()``, the
    machine's one real-time clock. Sends (sent, elapsed, put CPU, process CPU)."""
    socks: list[socket.socket] = []
    sessions: list[Any] = []
    pub_cpu = [0.0]
    if transport == "zenoh":
        import zenoh

        from ergoglove.fleet.zconfig import make_config

        sessions = [zenoh.open(make_config(connect=[where]))
                    for _ in range(min(len(stations), MAX_SESSIONS))]
        block = zenoh.CongestionControl.BLOCK
        pubs = {k: {c: sessions[k % len(sessions)].declare_publisher(
            p.key(SITE, f"st{k:03d}", c), congestion_control=block,
            express=c in EXPRESS) for c in p.CHANNELS}  # as StationPublisher declares them
            for k in stations}

        def send(k: int, name: str, ch: str, data: bytes) -> None:
            t0 = time.thread_time()
            pubs[k][ch].put(data)
            pub_cpu[0] += time.thread_time() - t0
        only = None
        time.sleep(1.0)  # links and the fleet's subscriptions in place
    else:
        host, port = where.rsplit(":", 1)
        addr = (host, int(port))
        socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                 for _ in range(min(len(stations), MAX_SESSIONS))]

        def send(k: int, name: str, ch: str, data: bytes) -> None:
            t0 = time.thread_time()
            socks[k % len(socks)].sendto(data, addr)
            pub_cpu[0] += time.thread_time() - t0
        only = counted  # a feed built for the fleet would not send what nobody reads
    conn.send("ready")
    conn.recv()  # go
    cpu0 = _cpu()
    sent, elapsed, start = _publish(items, stations, seconds, send, counted, only)
    conn.send((sent, elapsed, pub_cpu[0], _cpu() - cpu0, start))
    conn.recv()  # the receiver has counted: links may close
    for z in sessions:
        z.close()
    for s_ in socks:
        s_.close()


class _Stations:
    """``procs`` processes sharing ``n`` stations: start, :meth:`go`, :meth:`finish`
    (their summed figures), :meth:`close`."""

    def __init__(self, transport: str, where: str, timeline: _Timeline, n: int,
                 seconds: float, procs: int, counted: tuple[str, ...]) -> None:
        ctx = multiprocessing.get_context("spawn")  # no fork of a process with Zenoh in
        procs = max(1, min(procs, n))
        self.conns, self.procs = [], []
        self.parts: list[range] = []
        self.starts: dict[int, float] = {}  # station -> when its process began to publish
        for i in range(procs):
            part = range(n * i // procs, n * (i + 1) // procs)
            a, b = ctx.Pipe()
            pr = ctx.Process(target=_stations_process, daemon=True,
                             args=(b, transport, where, part, seconds, timeline.items,
                                   counted))
            self.parts.append(part)
            pr.start()
            self.conns.append(a)
            self.procs.append(pr)
        for c in self.conns:
            if not c.poll(60):
                raise SystemExit("bench: a stations process did not start")
            c.recv()

    def go(self) -> None:
        for c in self.conns:
            c.send("go")

    def finish(self) -> tuple[int, float, float, float]:
        """(sent, elapsed, put CPU s, stations' process CPU s)"""
        res = [c.recv() for c in self.conns]
        for part, r in zip(self.parts, res, strict=True):
            self.starts.update({k: r[4] + phase(k) for k in part})
        return (sum(r[0] for r in res), max(r[1] for r in res), sum(r[2] for r in res),
                sum(r[3] for r in res))

    def close(self) -> None:
        for c in self.conns:
            with contextlib.suppress(OSError):
                c.send("bye")
        for pr in self.procs:
            pr.join(10)
            if pr.is_alive():
                pr.kill()


def replace_block_in(path: Path, begin: str, end: str, body: str) -> None:
    """Put ``body`` between the markers of ``path`` (the text around them untouched)."""
    text = path.read_text()
    if begin not in text or end not in text:
        raise SystemExit(f"{path}: markers {begin} / {end} missing")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{begin}\n{body}\n{end}{tail}")


def _rss_kib() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def _cpu() -> float:
    t = os.times()
    return t.user + t.system


class _Result:
    def __init__(self, sent: int, counted: int, elapsed: float, lat: list[float],
                 cpu: float, rss_kib: int, n: int, seconds: float, stations_cpu: float,
                 pub_cpu: float, rx_cpu: float = float("nan"),
                 data_lag: tuple[float, float, int] = (float("nan"),) * 2 + (0,)) -> None:
        # the data-time lag of the fleet's time-at-level: p50, p99 ms, frames not reached
        self.lag_p50_ms, self.lag_p99_ms, self.unreached = data_lag
        self.sent, self.counted, self.elapsed = sent, counted, elapsed
        # CPU seconds per second of run: the fleet's process, its receive callbacks
        # (decode + ledger, on Zenoh's threads), the stations' processes, their puts
        self.cpu_per_s = cpu / elapsed if elapsed > 0 else float("nan")
        self.rx_per_s = rx_cpu / elapsed if elapsed > 0 else float("nan")
        self.stations_per_s = stations_cpu / elapsed if elapsed > 0 else float("nan")
        self.pub_per_s = pub_cpu / elapsed if elapsed > 0 else float("nan")
        self.lost = sent - counted
        lat = sorted(lat)
        self.p50_ms = 1e3 * statistics.median(lat) if lat else float("nan")
        self.p99_ms = 1e3 * lat[min(len(lat) - 1, int(0.99 * len(lat)))] if lat else float(
            "nan")
        self.throughput = counted / elapsed if elapsed > 0 else 0.0
        self.cpu_per_station = cpu / (n * seconds)  # the receiving side's
        self.stations_cpu_per_station = stations_cpu / (n * seconds)
        self.rss_mib = rss_kib / 1024


def _wait_counted(counted: Callable[[], int], sent: int) -> None:
    deadline = time.time() + 2.0
    while counted() < sent and time.time() < deadline:
        time.sleep(0.01)


def _covers(env: p.Envelope) -> float | None:
    """The data time (glove frames) up to which counting ``env`` brings the totals."""
    m = env.msg
    if m.get("kind") != "glove":
        return None
    if env.channel == "levels":
        return float(m["t1"])
    return float(m["t"]) if env.channel == "rula" else None


def data_lag(events: list[tuple[float, str, float]], timeline: _Timeline,
             starts: dict[int, float], seconds: float) -> tuple[float, float, int]:
    """How far the fleet's time-at-level is behind each station's own clock: for every
    glove frame a station published (at its due time, ``start + offset``: a late sender
    only makes this larger), the time until the fleet has counted a message whose data
    reaches that frame's time (a frame itself, or a level run/heartbeat with ``t1`` at or
    after it). Frames in the last heartbeat period are left out (the run stops there and
    no heartbeat follows). Returns (p50 ms, p99 ms, frames never reached)."""
    import numpy as np

    by: dict[str, list[tuple[float, float]]] = {}
    for when, station, t in events:
        by.setdefault(station, []).append((when, t))
    frames = [(off, t) for off, t in timeline.glove_frames
              if off <= seconds - LEVELS_HEARTBEAT_S - 0.2]
    offs = np.array([f[0] for f in frames])
    ts = np.array([f[1] for f in frames])
    lags, unreached = [], 0
    for k, start in starts.items():
        ev = sorted(by.get(f"st{k:03d}", []))
        if not ev:
            unreached += len(frames)
            continue
        when = np.array([e[0] for e in ev])
        cover = np.maximum.accumulate(np.array([e[1] for e in ev]))
        i = np.searchsorted(cover, ts - 1e-9)  # the first count reaching each frame
        ok = i < len(when)
        unreached += int((~ok).sum())
        lags.append(when[i[ok]] - (start + offs[ok]))
    if not lags:
        return float("nan"), float("nan"), unreached
    lag = np.concatenate(lags)
    return (1e3 * float(np.percentile(lag, 50)), 1e3 * float(np.percentile(lag, 99)),
            unreached)


def run_zenoh(timeline: _Timeline, n: int, seconds: float, procs: int,
              channels: tuple[str, ...] = COUNTED) -> _Result:
    import zenoh

    from ergoglove.fleet.service import FleetService
    from ergoglove.fleet.zconfig import make_config

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ep = f"tcp/127.0.0.1:{port}"
    rx_cpu: list[float] = []

    class _Timed(FleetService):
        """The real service, its receive callback's CPU time kept (thread CPU clock)."""

        def _on_sample(self, sample: Any) -> None:
            t0 = time.thread_time()
            super()._on_sample(sample)
            rx_cpu.append(time.thread_time() - t0)

    fz = zenoh.open(make_config(listen=[ep]))
    fleet = _Timed(fz, SITE, recover=False, channels=channels)
    lat: list[float] = []
    events: list[tuple[float, str, float]] = []

    def on_update(env: p.Envelope) -> None:
        now = time.time()
        lat.append(now - env.wall)
        c = _covers(env)
        if c is not None:
            events.append((now, env.station, c))
    fleet.on_update = on_update
    stations = _Stations("zenoh", ep, timeline, n, seconds, procs, channels)
    try:
        rss0, cpu0 = _rss_kib(), _cpu()
        rx_cpu.clear()
        stations.go()
        sent, elapsed, pub_cpu, st_cpu = stations.finish()
        _wait_counted(lambda: fleet.received, sent)
        cpu, rss = _cpu() - cpu0, _rss_kib() - rss0
        counted = fleet.received
    finally:
        stations.close()
        fleet.close()
        fz.close()
    return _Result(sent, counted, elapsed, lat, cpu, rss, n, seconds, st_cpu, pub_cpu,
                   sum(rx_cpu), data_lag(events, timeline, stations.starts, seconds))


def stage_costs(timeline: _Timeline, seconds: float,
                counted: tuple[str, ...] = EVERY_FRAME) -> dict[str, float]:
    """Microseconds per counted message of each step of the fleet's receive path, on
    the real session's messages (one thread, nothing else running in this process)."""
    envs = [_envelope("st000", "bst000", c, i, 1.0, m)
            for i, (t, c, m) in enumerate(timeline.items) if t <= seconds and c in counted]
    keys = [p.key(SITE, "st000", c) for t, c, _ in timeline.items
            if t <= seconds and c in counted]
    reps = max(1, 3000 // max(1, len(envs)))

    def per(fn: Callable[[], None]) -> float:
        t0 = time.thread_time()
        for _ in range(reps):
            fn()
        return 1e6 * (time.thread_time() - t0) / (reps * len(envs))

    parse = per(lambda: [orjson.loads(e) for e in envs])
    decode = per(lambda: [p.decode(k, e) for k, e in zip(keys, envs, strict=True)])
    decoded = [p.decode(k, e) for k, e in zip(keys, envs, strict=True)]
    msgs = [(e.channel, e.msg) for e in decoded]
    walk = per(lambda: [rs.validate(m, p.SCHEMAS[c], c) for c, m in msgs])

    def ledger() -> None:
        led = Ledger(SITE, "st000", "bst000", "w")
        for e in decoded:
            led.add(e)
    return {"json_parse_us": parse, "decode_us": decode, "schema_us": decode - parse,
            "ledger_us": per(ledger), "walk_us": walk}


def run_udp(timeline: _Timeline, n: int, seconds: float, procs: int,
            channels: tuple[str, ...] = COUNTED) -> _Result:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.1)
    host, port = rx.getsockname()
    ledgers: dict[tuple[str, str], Ledger] = {}
    lat: list[float] = []
    events: list[tuple[float, str, float]] = []
    counted = [0]
    stop = threading.Event()
    lock = threading.Lock()

    def receive() -> None:
        while not stop.is_set():
            try:
                data = rx.recv(65536)
            except TimeoutError:
                continue
            try:
                env = p.decode(None, data)
            except p.PayloadError:
                continue
            with lock:  # what the fleet service does per message: a lock, a ledger
                led = ledgers.get((env.station, env.boot))
                if led is None:
                    led = ledgers[(env.station, env.boot)] = Ledger(SITE, env.station,
                                                                    env.boot, env.worker)
                if led.add(env):
                    counted[0] += 1
                    now = time.time()
                    lat.append(now - env.wall)
                    c = _covers(env)
                    if c is not None:
                        events.append((now, env.station, c))

    th = threading.Thread(target=receive, daemon=True)
    th.start()
    stations = _Stations("udp", f"{host}:{port}", timeline, n, seconds, procs, channels)
    try:
        rss0, cpu0 = _rss_kib(), _cpu()
        stations.go()
        sent, elapsed, pub_cpu, st_cpu = stations.finish()
        _wait_counted(lambda: counted[0], sent)
        cpu, rss = _cpu() - cpu0, _rss_kib() - rss0
    finally:
        stations.close()
        stop.set()
        th.join()
        rx.close()
    return _Result(sent, counted[0], elapsed, lat, cpu, rss, n, seconds, st_cpu, pub_cpu,
                   data_lag=data_lag(events, timeline, stations.starts, seconds))


MODES = (("levels", COUNTED), ("every frame", EVERY_FRAME))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stations", default="1,10,50,200")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--no-doc", action="store_true", help="do not rewrite docs/fleet.md")
    ap.add_argument("--station-procs", type=int, default=1,
                    help="processes the simulated stations are spread over (default 1)")
    ap.add_argument("--modes", default="levels,every frame",
                    help="what the fleet counts: levels, every frame (default both)")
    a = ap.parse_args()
    ns = [int(x) for x in a.stations.split(",")]
    modes = [m for m in MODES if m[0] in {x.strip() for x in a.modes.split(",")}]
    if not ns or min(ns) < 1 or not a.seconds > 0 or a.station_procs < 1 or not modes:
        raise SystemExit("--stations: positive counts; --seconds > 0; --station-procs >= 1;"
                         " --modes: levels and/or every frame")
    timeline = _Timeline(a.seconds + 0.5)
    per_station = sum(1 for t, _, _ in timeline.items if t <= a.seconds) / a.seconds
    rate = {name: sum(1 for t, c, _ in timeline.items if t <= a.seconds and c in chans
                      ) / a.seconds for name, chans in modes}
    load = os.getloadavg()[0]
    costs = stage_costs(timeline, a.seconds)
    rows = []
    figures = []
    cmd = f"{CMD} --stations {a.stations} --seconds {a.seconds:g}" + (
        f" --station-procs {a.station_procs}" if a.station_procs != 1 else "") + (
        f" --modes '{a.modes}'" if len(modes) != len(MODES) else "")
    for n in ns:
        for mode, chans in modes:
            z = run_zenoh(timeline, n, a.seconds, a.station_procs, chans)
            u = run_udp(timeline, n, a.seconds, a.station_procs, chans)
            rows.append((n, mode, z, u))
            print(f"N={n} {mode}: zenoh {z.throughput:,.0f} msg/s p99 {z.p99_ms:.2f} ms "
                  f"data lag p99 {z.lag_p99_ms:.0f} ms lost {z.lost} cpu/station "
                  f"{z.cpu_per_station:.4f}; udp {u.throughput:,.0f} msg/s p99 "
                  f"{u.p99_ms:.2f} ms lost {u.lost} cpu/station {u.cpu_per_station:.4f}",
                  flush=True)
            figures += [
                Figure(f"fleet ({mode}) p99 publish->count latency, {n} stations",
                       z.p99_ms, "ms", "UDP JSON", u.p99_ms, "lower", cmd),
                Figure(f"fleet ({mode}) p99 data-time lag of time-at-level, {n} stations",
                       z.lag_p99_ms, "ms", "UDP JSON", u.lag_p99_ms, "lower", cmd),
                Figure(f"fleet ({mode}) messages counted per second, {n} stations",
                       z.throughput, "msg/s", "UDP JSON", u.throughput, "higher", cmd),
                Figure(f"fleet ({mode}) CPU per station-second, {n} stations",
                       z.cpu_per_station, "CPU s", "UDP JSON", u.cpu_per_station, "lower",
                       cmd),
            ]
    report(figures, a.json)
    slopes = []
    for mode, _ in modes:
        mr = [(n, z, u) for n, m, z, u in rows if m == mode]
        if len(mr) >= 2:
            (n0, z0, u0), (n1, z1, u1) = mr[0], mr[-1]
            slopes.append(f"Cost per station ({mode}) from N={n0} to N={n1}: Zenoh "
                          f"{z0.cpu_per_station * 1e3:.2f} -> {z1.cpu_per_station * 1e3:.2f} "
                          f"ms CPU per station-second, UDP JSON "
                          f"{u0.cpu_per_station * 1e3:.2f} -> {u1.cpu_per_station * 1e3:.2f}.")
    load_end = os.getloadavg()[0]  # this run's own load is in it: 1-2 on 2 cores
    rates = ", ".join(f"{r:,.1f} on the channels counted for {m}" for m, r in rate.items())
    lines = [f"Measured by `{cmd}` ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"{os.cpu_count()} cores, load average {load:.1f} when it started, "
             f"{load_end:.1f} at the end"
             + (": other work on the machine, the figures are to be rerun on a quiet one"
                if load > (os.cpu_count() or 1) else "") + "). One station "
             f"publishes {per_station:,.0f} messages/s ({rates}: the \"sent\" and \"not "
             "counted\" columns). *p99 ms*: a counted message's publish -> the fleet has "
             "counted it. *data lag p99 ms*: a glove frame's publish -> the fleet's "
             "time-at-level reaches its time (a level run or heartbeat covering it, or the "
             "frame itself).", "",
             "| N | counts | transport | sent | not counted 2 s after | counted/s | p50 ms | "
             "p99 ms | data lag p50 ms | data lag p99 ms | fleet CPU s per station-s | "
             "stations' CPU s per station-s | fleet RSS growth MiB |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, mode, z, u in rows:
        for name, r in (("Zenoh", z), ("UDP JSON", u)):
            lines.append(f"| {n} | {mode} | {name} | {r.sent} | {r.lost} | "
                         f"{r.throughput:,.0f} | {r.p50_ms:.2f} | {r.p99_ms:.2f} | "
                         f"{r.lag_p50_ms:.0f} | {r.lag_p99_ms:.0f} | "
                         f"{r.cpu_per_station:.4f} | "
                         f"{r.stations_cpu_per_station:.4f} | {r.rss_mib:.1f} |")
    if slopes:
        lines += ["", *slopes]
    lines += ["", "Where the time goes (Zenoh; CPU seconds per second of run, of the 2 cores "
              "shared by the fleet's process and the stations'): the fleet's process, its "
              "receive path (decode, schema check, ledger) and the rest of it (Zenoh's "
              "own threads), the stations' processes and their `put` calls. Per counted "
              "message of the every-frame mix, measured alone in the same run: JSON parse "
              f"{costs['json_parse_us']:.1f} us, envelope and schema check "
              f"{costs['schema_us']:.1f} us, ledger {costs['ledger_us']:.1f} us (the generic "
              f"schema walk it replaces: {costs['walk_us']:.1f} us).", "",
              "| N | counts | fleet CPU/s | receive CPU/s | rest of the fleet | "
              "stations CPU/s | put CPU/s | p99 ms |",
              "|---|---|---|---|---|---|---|---|"]
    for n, mode, z, _ in rows:
        rest = z.cpu_per_s - z.rx_per_s
        lines.append(f"| {n} | {mode} | {z.cpu_per_s:.2f} | {z.rx_per_s:.2f} | {rest:.2f} | "
                     f"{z.stations_per_s:.2f} | {z.pub_per_s:.2f} | {z.p99_ms:.2f} |")
    if not a.no_doc:
        replace_block_in(ROOT / "docs" / "fleet.md", "<!-- fleet-bench:begin -->",
                         "<!-- fleet-bench:end -->", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
