"""``ergoglove info FILE.mcap [--json]``: what a recording holds, as ``mcap info`` and
``ros2 bag info`` tell: duration, channels and message counts, the settings and the
calibration it was scored with, the glove's identity, the link's gaps and errors, and
what could not be read."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import Any

from ._common import CliError


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "info", help="what a recording holds (duration, channels, settings, glove)",
        description="Read a recording once and print its duration, every channel with its "
        "message count, the settings and calibration it was scored with, the glove's "
        "identity (when the glove announced itself in the recorded bytes), the link's "
        "gaps, CRC errors and dropped bytes, and any part of the file that could not be "
        "read.")
    p.add_argument("recording", metavar="FILE.mcap", help="the recording")
    p.add_argument("--json", action="store_true",
                   help="print the same as one JSON object on stdout")
    p.set_defaults(run=run)


def describe(path: str) -> dict[str, Any]:
    from ..protocol import Ack, Identify, MalformedError, Receiver, Sample
    from ..protocol.commands import Cmd
    from ..recording import RecordingError, codec
    from ..recording.reader import Recording
    from ..recording.schema import T_RAW
    from ..stream.tracker import SampleTracker

    try:
        rec = Recording(path)
        session = rec.require_session()
        counts: dict[str, int] = {}
        first_t = last_t = None
        receiver, tracker = Receiver(), SampleTracker()
        identify: Identify | None = None
        samples = gaps = 0
        for m in rec.messages():
            counts[m.topic] = counts.get(m.topic, 0) + 1
            t = m.data.get("t")
            if isinstance(t, int | float):
                first_t = t if first_t is None else first_t
                last_t = t
            if m.topic == T_RAW and m.data.get("event", "data") == "data":
                for msg in receiver.feed(codec.raw_bytes(m.data)):
                    if isinstance(msg, Sample):
                        s = tracker.add(msg, float(m.data["t"]))
                        gaps += s.gap if samples else 0
                        samples += 1
                    elif isinstance(msg, Identify):  # announced at power-up
                        identify = identify or msg
                    elif isinstance(msg, Ack) and msg.command == Cmd.IDENTIFY:
                        with contextlib.suppress(MalformedError):  # record asks for it
                            identify = identify or msg.identify()
    except (RecordingError, codec.RecordError) as e:
        raise CliError(str(e)) from None
    cal = session.get("calibration") or {}
    cfg = session.get("config") or {}
    notes = session.get("notes") or {}
    ident = None
    if identify is not None:
        ident = {"board": identify.board_name,
                 "firmware": ".".join(str(v) for v in identify.fw_version),
                 "protocol": identify.protocol_version, "rate_hz": identify.rate_hz,
                 "node_id": identify.node_id}
    return {
        "file": str(path), "bytes": Path(path).stat().st_size,
        "created": session.get("created"), "command": session.get("command"),
        "duration_s": (last_t - first_t) if first_t is not None and last_t is not None
        else 0.0,
        "complete": rec.complete, "skipped": list(rec.skipped),
        "channels": dict(sorted(counts.items())),
        "glove_port": session.get("glove_port"),
        "skeleton_source": session.get("skeleton_source"),
        "glove": ident,
        "link": {"samples": samples, "gaps": gaps, **receiver.counters.as_dict()},
        "calibration": {"person": cal.get("person"), "arm": cal.get("arm"),
                        "source": session.get("calibration_source")},
        "assistant": {k: (cfg.get("assistant") or {}).get(k)
                      for k in ("threshold", "hysteresis_deg", "transient_s")},
        "smoothing": cfg.get("smoothing"),
        "settings": notes.get("settings"),
        "versions": session.get("versions"),
    }


def run(a: argparse.Namespace) -> int:
    d = describe(a.recording)
    if a.json:
        print(json.dumps(d, sort_keys=True))
        return 0
    out = sys.stdout
    w = max(len(t) for t in d["channels"]) if d["channels"] else 10
    print(f"file:        {d['file']} ({d['bytes'] / 1e6:.2f} MB)", file=out)
    print(f"created:     {d['created']}", file=out)
    print(f"duration:    {d['duration_s']:.2f} s", file=out)
    print(f"messages:    {sum(d['channels'].values())}", file=out)
    print("channels:", file=out)
    for topic, n in d["channels"].items():
        print(f"  {topic:<{w}}  {n:>8}", file=out)
    g = d["glove"]
    print("glove:       " + (f"{g['board']} firmware {g['firmware']}, protocol "
                             f"{g['protocol']}, {g['rate_hz']} Hz, node {g['node_id']}"
                             if g else "not announced in the recorded bytes"), file=out)
    print(f"port:        {d['glove_port']}; skeleton: {d['skeleton_source'] or 'none'}",
          file=out)
    lk = d["link"]
    print(f"link:        {lk['samples']} samples, gaps {lk['gaps']}, CRC errors "
          f"{lk['crc_errors']}, dropped bytes {lk['dropped_bytes']}", file=out)
    c = d["calibration"]
    print(f"calibration: {c['person']} ({c['arm']} arm), from {c['source']}", file=out)
    s = d["assistant"]
    print(f"assistant:   threshold {s['threshold']}, hysteresis {s['hysteresis_deg']} deg, "
          f"transient {s['transient_s']} s", file=out)
    st = d["settings"]
    if st:
        print(f"settings:    file {st.get('file') or 'none'}", file=out)
        for k, v in (st.get("values") or {}).items():
            print(f"  {k} = {json.dumps(v)}  ({(st.get('sources') or {}).get(k)})", file=out)
    if d["skipped"]:
        print("damage:", file=out)
        for line in d["skipped"]:
            print(f"  {line}", file=out)
    elif not d["complete"]:
        print("damage:      none found, but the file ends without its summary", file=out)
    return 0
