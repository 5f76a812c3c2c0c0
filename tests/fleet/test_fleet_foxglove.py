"""The fleet in Foxglove: the fleet recording of a real fleet run read back with the mcap
reader (Foxglove's standard schemas, decoded by mcap-protobuf-support), the layout file,
and the live view through foxglove-sdk's WebSocket server."""

from __future__ import annotations

import base64
import json
import struct
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap.records import Schema as McapSchema
from mcap_protobuf.decoder import DecoderFactory
from websockets.sync.client import connect

from ergoglove.fleet.foxglove import TOPICS, FleetFoxgloveLive, layout_json
from ergoglove.robot.screen import ACTION_LEVEL_COLOURS, NO_DATA_COLOUR

REPO = Path(__file__).resolve().parents[2]


def _hex(c: Any) -> str:
    return "#" + "".join(f"{round(255 * v):02x}" for v in (c.r, c.g, c.b))


def _read(path: Path) -> tuple[dict[str, tuple[str, str]], list[tuple[str, int, Any]]]:
    schemas: dict[str, tuple[str, str]] = {}
    out = []
    decoders: dict[str, Any] = {}
    with path.open("rb") as f:
        for schema, ch, msg in make_reader(f).iter_messages(
                topics=[*TOPICS, "/fleet/totals"]):
            schemas[ch.topic] = (schema.name, ch.message_encoding)
            if ch.message_encoding == "protobuf":
                dec = decoders.get(ch.topic)
                if dec is None:
                    dec = decoders[ch.topic] = DecoderFactory().decoder_for("protobuf",
                                                                            schema)
                out.append((ch.topic, msg.log_time, dec(msg.data)))
            else:
                out.append((ch.topic, msg.log_time, json.loads(msg.data)))
    return schemas, out


@pytest.fixture(scope="module")
def recorded(fleet_run: tuple[dict, Path]) -> tuple[dict, list[tuple[str, int, Any]], dict]:
    snap, path = fleet_run
    schemas, msgs = _read(path)
    return schemas, msgs, snap


def test_fleet_recording_holds_the_foxglove_view(recorded: Any) -> None:
    schemas, msgs, snap = recorded
    assert schemas["/fleet/scene"] == ("foxglove.SceneUpdate", "protobuf")
    assert schemas["/fleet/log"] == ("foxglove.Log", "protobuf")
    assert schemas["/fleet/plant"] == ("ergoglove.fleet.Plant", "json")
    assert schemas["/fleet/table"] == ("ergoglove.fleet.Table", "json")
    totals = {t: m for topic, t, m in msgs if topic == "/fleet/totals"}
    scenes = [(t, m) for topic, t, m in msgs if topic == "/fleet/scene"]
    assert len(scenes) == len(totals) >= 3
    coloured = 0
    for t, scene in scenes:  # each scene shows the totals written with it
        rows = {r["name"]: r for r in totals[t]["stations"]}
        assert [e.id for e in scene.entities] == sorted(rows)
        for e in scene.entities:
            r = rows[e.id]
            online = r["online"] and not r["silent"] and r["action_level"] > 0
            want = ACTION_LEVEL_COLOURS[r["action_level"]] if online else NO_DATA_COLOUR
            assert _hex(e.cubes[0].color) == want, (e.id, r["action_level"], r["online"])
            assert e.frame_id == "plant" and e.texts[0].text.startswith(
                f"{e.id} ({r['worker']})")
            coloured += online
    assert coloured > 0  # the stations were seen scored, not only grey
    logs = [m.message for topic, _, m in msgs if topic == "/fleet/log"]
    for _, text in snap["events"]:  # every event, logged once
        assert logs.count(text) == 1, text
    assert any("bench-5: first heard" in x for x in logs)
    last_t = max(totals)
    (table,) = [m for topic, t, m in msgs if topic == "/fleet/table" and t == last_t]
    (plant,) = [m for topic, t, m in msgs if topic == "/fleet/plant" and t == last_t]
    rows = totals[last_t]["stations"]
    assert [r["decisions"] for r in table["stations"]] == [r["decisions"] for r in rows]
    assert plant["shift_al1_min"] == pytest.approx(sum(r["shift_s"][1] for r in rows) / 60)
    assert plant["stations"] == 2


def test_layout_file_is_current_and_shows_recorded_topics(recorded: Any) -> None:
    schemas, _, _ = recorded
    text = (REPO / "docs" / "fleet-foxglove-layout.json").read_text()
    assert text == layout_json(), "regenerate: python -m ergoglove.fleet.foxglove"
    shown = {t for t in TOPICS if t in text}
    assert shown == set(TOPICS) and shown <= set(schemas)


def test_live_fleet_reaches_a_foxglove_client(recorded: Any) -> None:
    _, _, snap = recorded
    live = FleetFoxgloveLive(port=0)
    try:
        ws = connect(f"ws://127.0.0.1:{live.port}", subprotocols=[
            "foxglove.sdk.v1", "foxglove.websocket.v1"], max_size=None, open_timeout=10,
            close_timeout=0.5, legacy=True)
        channels: dict[int, dict[str, Any]] = {}
        got: dict[str, bytes] = {}
        deadline = time.monotonic() + 10
        n = 0
        while time.monotonic() < deadline and len(got) < len(TOPICS):
            if channels:  # once a second in the service, an event in each here
                n += 1
                live.update(snap | {"events": [*snap["events"], (time.time(), f"x: {n}")],
                                    "events_total": snap["events_total"] + n})
            try:
                m = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            if isinstance(m, bytes):
                if m[0] == 0x01:  # messageData: subscription id, log time, payload
                    sub, _ = struct.unpack_from("<IQ", m, 1)
                    got[channels[sub]["topic"]] = m[13:]
                continue
            d = json.loads(m)
            if d.get("op") == "advertise":
                for ch in d["channels"]:
                    channels[ch["id"]] = ch
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": cid, "channelId": cid} for cid in channels]}))
        assert set(got) == set(TOPICS)
        ch = next(c for c in channels.values() if c["topic"] == "/fleet/scene")
        assert ch["schemaName"] == "foxglove.SceneUpdate"
        dec = DecoderFactory().decoder_for("protobuf", McapSchema(
            id=1, name=ch["schemaName"], encoding=ch["schemaEncoding"],
            data=base64.b64decode(ch["schema"])))
        assert [e.id for e in dec(got["/fleet/scene"]).entities] == ["bench-4", "bench-5"]
        assert json.loads(got["/fleet/table"])["stations"][0]["station"] == "bench-4"
    finally:
        ws.close()
        live.close()


def test_scene_greys_stations_offline_silent_or_not_scored() -> None:
    from ergoglove.fleet.foxglove import FleetView

    def row(name: str, level: int, **kw: Any) -> dict[str, Any]:
        return {"name": name, "worker": "w", "action_level": level, "online": True,
                "silent": False, "window_s": [0, 10, 0, 5, 5], "shift_s": [0] * 5,
                "decisions": 0, "gaps": 0, "active_faults": [], **kw}

    snap = {"wall": 1.0e9, "stations": [row("a", 3), row("b", 3, online=False),
                                        row("c", 4, silent=True), row("d", 0)]}
    msg = FleetView().scene(snap)
    sc = msg.get_schema()
    scene = DecoderFactory().decoder_for("protobuf", McapSchema(
        id=1, name=sc.name, encoding=sc.encoding, data=bytes(sc.data)))(msg.encode())
    colours = {e.id: _hex(e.cubes[0].color) for e in scene.entities}
    assert colours == {"a": ACTION_LEVEL_COLOURS[3], "b": NO_DATA_COLOUR,
                       "c": NO_DATA_COLOUR, "d": NO_DATA_COLOUR}
    a = scene.entities[0]
    assert a.cubes[0].size.z == pytest.approx(0.2 + 2.0 * 0.5)  # half the window at AL3-4
    assert "offline" in scene.entities[1].texts[0].text
