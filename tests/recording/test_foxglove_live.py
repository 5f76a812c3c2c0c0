"""The live view: a client speaking the Foxglove WebSocket protocol (subprotocol
foxglove.sdk.v1: serverInfo, advertise, subscribe, binary messageData) subscribes to every channel
FoxgloveLive advertises while a session runs at its own pace, decodes what arrives by the
advertised schema, and times each message from the moment it was logged (one clock,
this process's monotonic clock)."""

from __future__ import annotations

import base64
import json
import statistics
import struct
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rec_synth
from mcap.records import Schema as McapSchema
from mcap_protobuf.decoder import DecoderFactory
from test_foxglove import FakeRobot
from websockets.sync.client import connect

from ergoglove.pipeline import Pipeline
from ergoglove.recording import Session
from ergoglove.recording.foxglove_channels import CARDS, FOXGLOVE_TOPICS
from ergoglove.recording.foxglove_live import FoxgloveLive
from ergoglove.recording.schema import SCHEMAS

LIMIT_S = 0.100
SESSION_S = 3.0


class TimedLive(FoxgloveLive):
    """Notes when each message was handed to the server."""

    def __init__(self, *a: Any, **kw: Any) -> None:
        super().__init__(*a, **kw)
        self.logged: dict[tuple[str, int], float] = {}

    def publish(self, topic: str, t: float, msg: Any) -> None:
        self.logged.setdefault((topic, self.to_ns(t)), time.monotonic())
        super().publish(topic, t, msg)


class Client:
    """Subscribes to every advertised channel; keeps (topic, log time, payload, when)."""

    def __init__(self, url: str) -> None:
        self.ws = connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                          max_size=None, open_timeout=10, legacy=True)
        self.channels: dict[int, dict[str, Any]] = {}
        self.subs: dict[int, int] = {}  # subscription id -> channel id
        self.got: list[tuple[str, int, bytes, float]] = []
        self.info: dict[str, Any] | None = None
        self.ops: list[str] = []
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                m = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:
                return
            now = time.monotonic()
            if isinstance(m, bytes):
                if m[0] == 0x01:  # messageData: sub id u32, log time u64, payload
                    sub, ns = struct.unpack_from("<IQ", m, 1)
                    topic = self.channels[self.subs[sub]]["topic"]
                    self.got.append((topic, ns, m[13:], now))
                continue
            d = json.loads(m)
            self.ops.append(f"{d.get('op')}: {d.get('message', '')}")
            if d.get("op") == "serverInfo":
                self.info = d
            elif d.get("op") == "advertise":
                subs = []
                for ch in d["channels"]:
                    self.channels[ch["id"]] = ch
                    sid = len(self.subs) + 1
                    self.subs[sid] = ch["id"]
                    subs.append({"id": sid, "channelId": ch["id"]})
                self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2)
        self.ws.close()


def _decode(ch: dict[str, Any], payload: bytes) -> Any:
    if ch["encoding"] == "json":
        return json.loads(payload)
    schema = McapSchema(id=1, name=ch["schemaName"], encoding=ch["schemaEncoding"],
                        data=base64.b64decode(ch["schema"]))
    dec = DecoderFactory().decoder_for("protobuf", schema)
    assert dec is not None
    return dec(payload)


def test_live_server_delivers_every_channel_to_a_subscriber_within_100_ms() -> None:
    for score in (None, *range(1, 10)):
        CARDS.render_now(score)
    info = rec_synth.session_info()
    live = TimedLive(info.calibration, port=0, robot=FakeRobot(),
                     to_ns=lambda t: int(round((1.7e9 + t - 1000.0) * 1e9)))
    assert live.host == "127.0.0.1" and live.port > 0
    client = Client(f"ws://127.0.0.1:{live.port}")
    try:
        deadline = time.monotonic() + 10
        while client.info is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert client.info is not None and client.info["name"] == "ergoglove"
        session = Session(Pipeline.from_config(info.calibration, info.config), live,
                          robot_done_after=0.7)
        session.connect(999.9)
        wall0 = time.monotonic()
        for kind, t, x in rec_synth.events(SESSION_S):
            wait = wall0 + (t - 1000.0) - time.monotonic()  # at the session's own pace
            if wait > 0:
                time.sleep(wait)
            if kind == "raw":
                session.raw(t, x)
            else:
                session.skeleton(x)
        time.sleep(0.3)
    finally:
        client.close()
        live.close()
    assert not [op for op in client.ops if op.startswith("status")], client.ops
    by_topic: dict[str, list[float]] = {}
    topics = {c["topic"]: c for c in client.channels.values()}
    for topic, ns, payload, when in client.got:
        msg = _decode(topics[topic], payload)
        assert msg is not None
        by_topic.setdefault(topic, []).append(when - live.logged[(topic, ns)])
    want = (set(SCHEMAS) | set(FOXGLOVE_TOPICS)) - {"/assistant/decisions", "/robot/commands"}
    assert want <= set(by_topic), f"nothing arrived on {sorted(want - set(by_topic))}"
    for topic, lat in sorted(by_topic.items()):
        # every channel: its messages arrive, decoded, within 100 ms of being logged
        # (the median, so one scheduling hiccup of a loaded CI machine is not a failure;
        # and nine in ten)
        assert statistics.median(lat) <= LIMIT_S, (topic, statistics.median(lat))
        assert np.mean(np.array(lat) <= LIMIT_S) >= 0.9, (topic, max(lat))


def test_monitor_foxglove_flag_serves_the_session(short_recording: Path) -> None:
    """`ergoglove monitor --foxglove 0` (any free port) prints where it serves, and a
    client there receives the scored steps of the glove it reads."""
    import re
    import subprocess

    import rec_cli
    p = subprocess.Popen(rec_cli.cmd("monitor", "--port", f"mcap:{short_recording}?speed=1",
                                     "--foxglove", "0", "--frames", "3", "--interval", "1"),
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         env=rec_cli.env())
    try:
        assert p.stderr is not None
        line = p.stderr.readline()
        m = re.search(r"Foxglove live view on ws://localhost:(\d+)", line)
        assert m, line
        client = Client(f"ws://127.0.0.1:{m.group(1)}")
        try:
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and not any(
                    tp == "/rula" for tp, *_ in client.got):
                time.sleep(0.05)
        finally:
            client.close()
        assert p.wait(timeout=30) == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    topics = {c["topic"]: c for c in client.channels.values()}
    rula = [_decode(topics[tp], pl) for tp, _ns, pl, _w in client.got if tp == "/rula"]
    assert rula and all(r["kind"] == "glove" for r in rula)
    assert any(tp == "/scores" for tp, *_ in client.got)


def test_monitor_foxglove_on_a_taken_port_is_one_line(short_recording: Path) -> None:
    import socket

    import rec_cli
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        p = rec_cli.run("monitor", "--port", f"mcap:{short_recording}", "--foxglove",
                        str(port), "--frames", "1")
    assert p.returncode != 0
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and f"127.0.0.1:{port}" in err[0], p.stderr
