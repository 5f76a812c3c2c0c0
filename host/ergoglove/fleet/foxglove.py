"""The fleet in Foxglove: the service's totals as Foxglove's standard messages, written
into the fleet recording beside ``/fleet/totals`` and served live by foxglove-sdk's
WebSocket server (``ergoglove fleet --foxglove PORT``). Layout:
``docs/fleet-foxglove-layout.json`` (``python -m ergoglove.fleet.foxglove`` writes it).

- ``/fleet/scene`` (``foxglove.SceneUpdate``): the plant floor, one block per station in
  frame ``plant`` (rows of 10, 3 m apart, by name), coloured by the RULA action level of
  its last scored frame (the robot screen's colours; grey: not scored, offline or
  silent), as tall as its share of the rolling window at action level 3-4, labelled
  with its name, worker, level and faults.
- ``/fleet/log`` (``foxglove.Log``): the service's events (online, left, silent,
  restarted, faults), each once.
- ``/fleet/plant`` (JSON, ``ergoglove.fleet.Plant``): plant-wide minutes at each action
  level in the rolling window, stations online, active faults: for the Plot panel.
- ``/fleet/table`` (JSON, ``ergoglove.fleet.Table``): one row per station: for the Table
  panel.
"""

from __future__ import annotations

import json
import threading
from typing import Any

from foxglove import messages as fm

from ..robot.screen import ACTION_LEVEL_COLOURS, NO_DATA_COLOUR
from .recording import T_LOG, T_PLANT, T_SCENE, T_TABLE, VIEW_TOPICS

TOPICS = VIEW_TOPICS
FRAME = "plant"
PER_ROW = 10
SPACING_M = 3.0
BLOCK_M = 1.6
WARN_WORDS = ("fault", "left", "silent", "restarted")

_N = {"type": "number"}
PLANT_SCHEMA: dict[str, Any] = {
    "type": "object", "title": "ergoglove.fleet.Plant: plant-wide minutes per action level",
    "properties": {**{f"window_al{k}_min": _N for k in range(5)},
                   **{f"shift_al{k}_min": _N for k in range(5)},
                   "stations": {"type": "integer"}, "online": {"type": "integer"},
                   "active_faults": {"type": "integer"}, "refused": {"type": "integer"}}}
TABLE_SCHEMA: dict[str, Any] = {
    "type": "object", "title": "ergoglove.fleet.Table: one row per station",
    "properties": {"stations": {"type": "array", "items": {"type": "object", "properties": {
        "station": {"type": "string"}, "worker": {"type": "string"},
        "state": {"type": "string"}, "action_level": {"type": "integer"},
        "window_scored_min": _N, "window_al34_pct": _N, "shift_scored_min": _N,
        "decisions": {"type": "integer"}, "faults": {"type": "string"},
        "gaps": {"type": "integer"}, "restarts": {"type": "integer"}}}}}}
JSON_SCHEMAS = {T_PLANT: ("ergoglove.fleet.Plant", PLANT_SCHEMA),
                T_TABLE: ("ergoglove.fleet.Table", TABLE_SCHEMA)}
PROTO_TYPES: dict[str, Any] = {T_SCENE: fm.SceneUpdate, T_LOG: fm.Log}


def _rgb(hex_colour: str, a: float = 1.0) -> fm.Color:
    h = hex_colour.lstrip("#")
    return fm.Color(r=int(h[0:2], 16) / 255, g=int(h[2:4], 16) / 255,
                    b=int(h[4:6], 16) / 255, a=a)


def _stamp(wall: float) -> fm.Timestamp:
    ns = max(0, int(round(wall * 1e9)))
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _state(r: dict[str, Any]) -> str:
    return "offline" if not r.get("online", True) else "silent" if r.get("silent") else \
        "online"


def _al34_share(v: list[float]) -> float:
    scored = sum(v[1:])
    return (v[3] + v[4]) / scored if scored > 0 else 0.0


class FleetView:
    """``messages(snapshot)``: what one fleet snapshot shows, as (topic, wall, message);
    each event is logged once across calls."""

    def __init__(self) -> None:
        self._events_seen = 0

    def scene(self, snap: dict[str, Any]) -> fm.SceneUpdate:
        stamp = _stamp(float(snap["wall"]))
        entities = []
        for i, r in enumerate(sorted(snap["stations"], key=lambda r: r["name"])):
            level = int(r.get("action_level", 0))
            state = _state(r)
            live = state == "online" and level in ACTION_LEVEL_COLOURS
            colour = _rgb(ACTION_LEVEL_COLOURS[level] if live else NO_DATA_COLOUR)
            x, y = (i % PER_ROW) * SPACING_M, -(i // PER_ROW) * SPACING_M
            h = 0.2 + 2.0 * _al34_share([float(v) for v in r["window_s"]])
            faults = ", ".join(r.get("active_faults") or []) or "no fault"
            text = (f"{r['name']} ({r.get('worker') or '-'})\n"
                    f"{'AL' + str(level) if level else 'not scored'} - {state} - {faults}")
            entities.append(fm.SceneEntity(
                timestamp=stamp, frame_id=FRAME, id=r["name"], frame_locked=True,
                cubes=[fm.CubePrimitive(
                    pose=fm.Pose(position=fm.Vector3(x=x, y=y, z=h / 2),
                                 orientation=fm.Quaternion(x=0, y=0, z=0, w=1)),
                    size=fm.Vector3(x=BLOCK_M, y=BLOCK_M, z=h), color=colour)],
                texts=[fm.TextPrimitive(
                    pose=fm.Pose(position=fm.Vector3(x=x, y=y, z=h + 0.4),
                                 orientation=fm.Quaternion(x=0, y=0, z=0, w=1)),
                    billboard=True, font_size=14, scale_invariant=True,
                    color=fm.Color(r=1, g=1, b=1, a=1), text=text)]))
        return fm.SceneUpdate(entities=entities)

    def logs(self, snap: dict[str, Any]) -> list[tuple[str, float, fm.Log]]:
        events = snap.get("events") or []
        total = int(snap.get("events_total", len(events)))
        new = min(len(events), max(0, total - self._events_seen))
        out = []
        if total - self._events_seen > new:  # more than the snapshot holds came at once
            out.append((T_LOG, float(snap["wall"]), fm.Log(
                timestamp=_stamp(float(snap["wall"])), level=fm.LogLevel.Warning,
                message=f"{total - self._events_seen - new} events not shown",
                name="fleet")))
        for wall, text in events[len(events) - new:]:
            name, _, what = str(text).partition(": ")
            level = (fm.LogLevel.Warning if any(w in what for w in WARN_WORDS)
                     else fm.LogLevel.Info)
            out.append((T_LOG, float(wall), fm.Log(timestamp=_stamp(float(wall)), level=level,
                                                   message=str(text), name=name)))
        self._events_seen = total
        return out

    @staticmethod
    def plant(snap: dict[str, Any]) -> dict[str, Any]:
        rows = snap["stations"]
        out: dict[str, Any] = {}
        for key, name in (("window_s", "window"), ("shift_s", "shift")):
            for k in range(5):
                out[f"{name}_al{k}_min"] = sum(float(r[key][k]) for r in rows) / 60
        out.update(stations=len(rows), online=sum(1 for r in rows if _state(r) == "online"),
                   active_faults=sum(len(r.get("active_faults") or []) for r in rows),
                   refused=int(snap.get("bad", 0)))
        return out

    @staticmethod
    def table(snap: dict[str, Any]) -> dict[str, Any]:
        rows = []
        for r in sorted(snap["stations"], key=lambda r: r["name"]):
            w = [float(v) for v in r["window_s"]]
            rows.append({"station": r["name"], "worker": r.get("worker") or "-",
                         "state": _state(r), "action_level": int(r.get("action_level", 0)),
                         "window_scored_min": round(sum(w[1:]) / 60, 2),
                         "window_al34_pct": round(100 * _al34_share(w), 1),
                         "shift_scored_min": round(sum(float(v) for v in r["shift_s"][1:])
                                                   / 60, 2),
                         "decisions": int(r["decisions"]),
                         "faults": ", ".join(r.get("active_faults") or []),
                         "gaps": int(r["gaps"]), "restarts": int(r.get("restarts", 0))})
        return {"stations": rows}

    def messages(self, snap: dict[str, Any]) -> list[tuple[str, float, Any]]:
        wall = float(snap["wall"])
        return [(T_SCENE, wall, self.scene(snap)), *self.logs(snap),
                (T_PLANT, wall, self.plant(snap)), (T_TABLE, wall, self.table(snap))]


class FleetFoxgloveLive:
    """The same messages, live: foxglove-sdk's WebSocket server (``port=0``: any free
    port, ``self.port`` tells). ``OSError`` (one line) if the port cannot be bound."""

    def __init__(self, *, port: int = 8765, host: str = "127.0.0.1") -> None:
        import foxglove

        self.view = FleetView()
        self.context = foxglove.Context()  # our own: nothing else logs to this server
        self._lock = threading.Lock()
        self._channels: dict[str, Any] = {}
        for topic, (name, schema) in JSON_SCHEMAS.items():
            self._channels[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=name, encoding="jsonschema",
                                              data=json.dumps(schema).encode()),
                message_encoding="json", context=self.context)
        for topic, kind in PROTO_TYPES.items():
            self._channels[topic] = foxglove.Channel(
                topic, schema=kind.get_schema(), message_encoding="protobuf",
                context=self.context)
        self.sent = dict.fromkeys(self._channels, 0)
        try:
            self.server = foxglove.start_server(name="ergoglove fleet", host=host,
                                                port=port, context=self.context)
        except Exception as e:  # the SDK raises its own error type for a bound port
            raise OSError(f"cannot serve Foxglove on {host}:{port}: {e}") from None
        self.port = int(self.server.port)

    def update(self, snap: dict[str, Any]) -> None:
        with self._lock:
            for topic, wall, msg in self.view.messages(snap):
                data = (json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
                        if isinstance(msg, dict) else msg.encode())
                self._channels[topic].log(data, log_time=int(wall * 1e9))
                self.sent[topic] += 1

    def close(self) -> None:
        with self._lock:
            for ch in self._channels.values():
                ch.close()
            self._channels.clear()
        self.server.stop()


def layout_json() -> str:
    """``docs/fleet-foxglove-layout.json``, built with foxglove-sdk's ``foxglove.layouts``:
    the plant floor in 3D, the per-station table, plant-wide minutes per action level over
    time, and the log."""
    import foxglove.layouts as fl

    three = fl.ThreeDeePanel(title="plant floor: one block per station", config=fl.ThreeDeeConfig(
        fixed_frame=FRAME, follow_tf=FRAME,
        topics={T_SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True)}))
    table = fl.TablePanel(title="stations", config=fl.TableConfig(
        topic_path=f"{T_TABLE}.stations"))
    series = [fl.PlotSeries(value=f"{T_PLANT}.window_al{k}_min", label=f"AL{k} (window, min)",
                            line_interpolation="step") for k in (1, 2, 3, 4)]
    plot = fl.PlotPanel(title="plant: minutes per action level in the window",
                        config=fl.PlotConfig(paths=series, min_y_value=0, show_legend=True))
    log = fl.LogPanel(title="stations: online, left, restarts, faults", config=fl.LogConfig(
        topic_to_render=T_LOG, show_name=True))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1.0, content=table), fl.SplitItem(proportion=1.0, content=plot),
        fl.SplitItem(proportion=1.0, content=log)])
    root = fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1.4, content=three), fl.SplitItem(proportion=1.0, content=right)])
    return json.dumps(json.loads(fl.Layout(content=root).to_json()), indent=1) + "\n"


if __name__ == "__main__":
    import sys
    from pathlib import Path
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/fleet-foxglove-layout.json")
    out.write_text(layout_json())
    print(f"wrote {out}")


__all__ = ["TOPICS", "FleetFoxgloveLive", "FleetView", "layout_json"]
