#!/usr/bin/env python3
"""Turn protocol/vectors/*.json into C arrays for the firmware's cmocka tests.

Usage: vectors_to_c.py VECTORS_DIR OUT.inc
The output defines egv_crc[], egv_cobs[], egv_messages[], egv_commands[], egv_invalid[],
egv_streams[], the CAN tables, egv_flag_sequences[] and their counts, typed by
firmware/tests/eg_vectors.h. Only a change of representation: every value comes from the JSON.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

CMD_IDS = {"identify": 0x81, "start": 0x82, "stop": 0x83, "set_rate": 0x84,
           "set_placement": 0x85, "read_offsets": 0x86, "write_offsets": 0x87,
           "save_offsets": 0x88, "reset_sensor": 0x89, "get_status": 0x8A}


class Out:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.n = 0

    def blob(self, hexstr: str) -> tuple[str, int]:
        data = bytes.fromhex(hexstr)
        self.n += 1
        name = f"egv_b{self.n}"
        body = ",".join(str(b) for b in data) or "0"
        self.lines.append(f"static const uint8_t {name}[] = {{{body}}};")
        return name, len(data)


def c_str(s: str) -> str:
    return json.dumps(s)


def sample_init(f: dict) -> str:
    sens = ",".join(
        "{{%s},%d,%d}" % (",".join(str(q) for q in s["quat"]), s["calib_stat"], s["flags"])
        for s in f["sensors"])
    return f"{{{f['seq']}u,{f['t_us']}u,{{{sens}}}}}"


def status_init(f: dict) -> str:
    sens = ",".join(
        "{%d,%d,%d,%d,%d,%d,%du,%d,%d,%d}" % (
            s["sys_status"], s["sys_err"], s["st_result"], s["opr_mode"], s["calib_stat"],
            s["driver_state"], s["i2c_errors"], s["reinit_count"], s["backoff_count"],
            s["health"])
        for s in f["sensors"])
    return (f"{{{f['uptime_ms']}u,{f['frames_dropped']}u,{f['rx_errors']},{f['streaming']},"
            f"{{{sens}}},{f['clock_source']},{f.get('nacks_suppressed', 0)}}}")


def identify_init(f: dict) -> str:
    sens = ",".join("{%d,%d,%d}" % (s["chip_id"], s["sw_rev"], s["placement"])
                    for s in f["sensors"])
    name = f["board_name"]
    return (f"{{{{{','.join(map(str, f['fw_version']))}}},{f['protocol_version']},"
            f"{f['rate_hz']},{f['node_id']},{{{sens}}},{len(name)},{c_str(name)},"
            f"{{{','.join(str(s['health']) for s in f['sensors'])}}},{f['clock_source']}}}")



def c_table(rows: list[str], ctype: str, name: str, items: list[str]) -> None:
    """One const array of the include, from its C initialisers."""
    rows.append("static const %s %s[] = {%s};" % (ctype, name, ",".join(items)))

def main() -> int:
    vdir, out_path = Path(sys.argv[1]), Path(sys.argv[2])
    o = Out()
    rows: list[str] = []

    crc = json.loads((vdir / "crc.json").read_text())["vectors"]
    items = []
    for v in crc:
        b, n = o.blob(v["input"])
        items.append(f"{{{b},{n},{v['crc']}}}")
    c_table(rows, "egv_crc_t", "egv_crc", items)

    items = []
    for v in json.loads((vdir / "cobs.json").read_text())["vectors"]:
        d, dn = o.blob(v["decoded"])
        e, en = o.blob(v["encoded"])
        items.append(f"{{{c_str(v['name'])},{d},{dn},{e},{en}}}")
    c_table(rows, "egv_cobs_t", "egv_cobs", items)

    msgs = json.loads((vdir / "messages.json").read_text())
    items = []
    for v in msgs["device_to_host"]:
        w, wn = o.blob(v["wire"])
        f, kind = v["fields"], v["type"]
        fields = [f".name={c_str(v['name'])}", f".kind=EGV_{kind.upper()}",
                  f".wire={w}", f".wire_len={wn}"]
        if kind == "sample":
            fields.append(f".sample={sample_init(f)}")
        elif kind == "status":
            fields.append(f".status={status_init(f)}")
        elif kind == "identify":
            fields.append(f".identify={identify_init(f)}")
        elif kind == "ack":
            r, rn = o.blob(f["result"])
            fields += [f".token={f['token']}", f".command={f['command']}", f".result={r}",
                       f".result_len={rn}"]
        elif kind == "nack":
            fields += [f".token={f['token']}", f".command={f['command']}",
                       f".error={f['error']}", f".detail={f['detail']}"]
        items.append("{%s}" % ",".join(fields))
    c_table(rows, "egv_message_t", "egv_messages", items)

    items = []
    for v in msgs["host_to_device"]:
        w, wn = o.blob(v["wire"])
        f = v["fields"]
        offs = bytes.fromhex(f.get("offsets", ""))
        offs_init = ",".join(str(b) for b in offs) or "0"
        cmd = (f"{{.type={CMD_IDS[v['command']]},.token={f['token']},.sensor={f.get('sensor', 0)},"
               f".placement={f.get('placement', 0)},.rate_hz={f.get('rate_hz', 0)},"
               f".offsets={{{offs_init}}}}}")
        items.append(f"{{{c_str(v['name'])},{cmd},{w},{wn}}}")
    c_table(rows, "egv_command_t", "egv_commands", items)

    items = []
    for v in json.loads((vdir / "invalid_commands.json").read_text())["vectors"]:
        w, wn = o.blob(v["wire"])
        r, rn = o.blob(v["response_wire"])
        items.append(f"{{{c_str(v['name'])},{w},{wn},{r},{rn}}}")
    c_table(rows, "egv_invalid_t", "egv_invalid", items)

    items = []
    for i, v in enumerate(json.loads((vdir / "streams.json").read_text())["vectors"]):
        w, wn = o.blob(v["wire"])
        e = v["expect"]
        blobs = [o.blob(h) for h in e["framed"]]
        o.lines.append("static const uint8_t *const egv_s%d_f[] = {%s};"
                       % (i, ",".join(b for b, _ in blobs) or "0"))
        o.lines.append("static const size_t egv_s%d_n[] = {%s};"
                       % (i, ",".join(str(n) for _, n in blobs) or "0"))
        c = e["counters"]
        items.append(
            f"{{{c_str(v['name'])},{'true' if v['start_synchronised'] else 'false'},{w},{wn},"
            f"{len(e['framed'])},{c['crc_errors']},{c['truncated']},{c['oversize']},"
            f"{c['bad_version']},{e['framing_dropped_bytes']},{len(blobs)},"
            f"egv_s{i}_f,egv_s{i}_n}}")
    c_table(rows, "egv_stream_t", "egv_streams", items)

    can = json.loads((vdir / "can.json").read_text())
    rows.append(f"#define egv_can_node {can['node']}")
    by_name = {m["name"]: m for m in msgs["device_to_host"]}

    def can_frames(frames: list[dict]) -> str:
        o.n += 1
        name = f"egv_cf{o.n}"
        items = []
        for f in frames:
            data = bytes.fromhex(f["data"])
            items.append("{%d,%d,{%s}}" % (f["id"], len(data), ",".join(map(str, data)) or "0"))
        o.lines.append(f"static const egv_can_frame_t {name}[] = {{{','.join(items)}}};")
        return f"{name},{len(frames)}"

    items = []
    for v in can["device_to_host"]:
        f, kind = v["fields"], v["type"]
        fields = [f".name={c_str(v['name'])}", f".kind=EGV_{kind.upper()}"]
        fr = can_frames(v["frames"]).split(",")
        fields += [f".frames={fr[0]}", f".n_frames={fr[1]}"]
        if kind == "sample":
            fields.append(f".sample={sample_init(f)}")
            dq = ",".join("{%s}" % ",".join(map(str, q)) for q in v["decoded_quats"])
            fields.append(f".decoded_quats={{{dq}}}")
        elif kind == "status":
            fields.append(f".status={status_init(f)}")
        elif kind == "identify":
            fields.append(f".identify={identify_init(f)}")
        elif kind == "ack":
            r, rn = o.blob(f["result"])
            fields += [f".token={f['token']}", f".command={f['command']}", f".result={r}",
                       f".result_len={rn}",
                       f".identify={identify_init(by_name['identify_glove_sim']['fields'])}",
                       f".status={status_init(by_name['status_typical']['fields'])}"]
        elif kind == "nack":
            fields += [f".token={f['token']}", f".command={f['command']}",
                       f".error={f['error']}", f".detail={f['detail']}"]
        items.append("{%s}" % ",".join(fields))
    c_table(rows, "egv_can_message_t", "egv_can_messages", items)

    items = []
    for v in can["host_to_device"]:
        f = v["fields"]
        offs = bytes.fromhex(f.get("offsets", ""))
        offs_init = ",".join(str(b) for b in offs) or "0"
        cmd = (f"{{.type={CMD_IDS[v['command']]},.token={f['token']},.sensor={f.get('sensor', 0)},"
               f".placement={f.get('placement', 0)},.rate_hz={f.get('rate_hz', 0)},"
               f".offsets={{{offs_init}}}}}")
        items.append(f"{{{c_str(v['name'])},{cmd},{can_frames(v['frames'])}}}")
    c_table(rows, "egv_can_command_t", "egv_can_commands", items)

    def one(f: dict) -> str:
        data = bytes.fromhex(f["data"])
        return "{%d,%d,{%s}}" % (f["id"], len(data), ",".join(map(str, data)) or "0")

    items = [f"{{{c_str(v['name'])},{one(v['frame'])},{one(v['response'])}}}"
             for v in can["invalid_commands"]]
    c_table(rows, "egv_can_invalid_t", "egv_can_invalid", items)

    items = [f"{{{c_str(v['name'])},{can_frames(v['frames'])},{can_frames(v['responses'])}}}"
             for v in can["segmented_sequences"]]
    c_table(rows, "egv_can_segmented_t", "egv_can_segmented", items)

    items = []
    for i, v in enumerate(json.loads((vdir / "sensor_flags.json").read_text())["sequences"]):
        w, wn = o.blob(v["wire"])
        o.lines.append("static const egv_flag_step_t egv_fs%d[] = {%s};" % (i, ",".join(
            "{%d,%s,%s,%s,%d}" % (s["driver_state"], str(s["transfer_failed"]).lower(),
                                  str(s["read_valid"]).lower(), str(s["reset_seen"]).lower(),
                                  s["flags"]) for s in v["steps"])))
        e = v["expect"]
        items.append(f"{{{c_str(v['name'])},{c_str(v['scenario'])},{v['sensor']},egv_fs{i},"
                     f"{len(v['steps'])},{w},{wn},{c_str(e['phases'])},"
                     f"{e['reset_seen_samples']},{c_str(e['reset_seen_phase'])}}}")
    c_table(rows, "egv_flag_sequence_t", "egv_flag_sequences", items)

    for arr in ("egv_crc", "egv_cobs", "egv_messages", "egv_commands", "egv_invalid",
                "egv_streams", "egv_can_messages", "egv_can_commands", "egv_can_invalid",
                "egv_can_segmented", "egv_flag_sequences"):
        rows.append(f"#define {arr}_count (sizeof {arr} / sizeof {arr}[0])")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text("/* generated by protocol/tools/vectors_to_c.py: do not edit */\n"
                        + "\n".join(o.lines + rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
