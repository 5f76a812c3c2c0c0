"""protocol/ergoglove.dbc against the CAN vectors, decoded by cantools.

The DBC describes node 1; a frame of node n is looked up with its node bits replaced
(SPEC 7.1: id = function << 7 | node).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

ROOT = Path(__file__).resolve().parents[2]
VECTORS = json.loads((ROOT / "protocol/vectors/can.json").read_text())
DB = cantools.database.load_file(str(ROOT / "protocol/ergoglove.dbc"))


def decode(frame: dict) -> tuple[str, dict]:
    msg = DB.get_message_by_frame_id((frame["id"] & ~0x7F) | 1)
    # Short frames (DLC < 8: plain ACK, NACK, last segments) are read as if zero-padded,
    # so that a signal that is partly present (the last segment's data) is still decoded.
    data = bytes.fromhex(frame["data"]).ljust(8, b"\x00")
    return msg.name, msg.decode(data, decode_choices=False, scaling=False)


def by_type(kind: str) -> list[dict]:
    return [v for v in VECTORS["device_to_host"] if v["type"] == kind]


def test_dbc_is_generated_from_the_tool() -> None:
    r = subprocess.run([sys.executable, str(ROOT / "protocol/tools/gen_dbc.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_every_message_of_spec_section_7_is_in_the_dbc() -> None:
    names = {m.name for m in DB.messages}
    assert names == {"COMMAND", "RESPONSE", "QUAT_HAND", "QUAT_FOREARM", "TIME",
                     "STATUS_GLOVE", "STATUS_HAND", "STATUS_FOREARM", "IDENTIFY"}
    assert all(m.frame_id & 0x7F == 1 and m.frame_id < 0x800 for m in DB.messages)


@pytest.mark.parametrize("vec", by_type("sample"), ids=lambda v: v["name"])
def test_samples_decode_to_the_vector_fields(vec: dict) -> None:
    f = vec["fields"]
    names = [decode(fr)[0] for fr in vec["frames"]]
    assert names == ["QUAT_HAND", "QUAT_FOREARM", "TIME"]
    for k in (0, 1):
        _, d = decode(vec["frames"][k])
        w, x, y, z = vec["decoded_quats"][k]
        assert (d["quat_x"], d["quat_y"], d["quat_z"]) == (x, y, z)
        assert d["seq8"] == f["seq"] & 0xFF
        flags = f["sensors"][k]["flags"]
        assert [d["valid"], d["fault"], d["reset_seen"], d["configuring"]] == [
            (flags >> b) & 1 for b in range(4)]
    _, t = decode(vec["frames"][2])
    assert t["seq"] == f["seq"] and t["t_us"] == f["t_us"]
    for k, part in ((0, "hand"), (1, "forearm")):
        cs = f["sensors"][k]["calib_stat"]
        assert [t[f"calib_{part}_{n}"] for n in ("mag", "acc", "gyr", "sys")] == [
            (cs >> b) & 3 for b in (0, 2, 4, 6)]


@pytest.mark.parametrize("vec", by_type("status"), ids=lambda v: v["name"])
def test_status_decodes_to_the_vector_fields(vec: dict) -> None:
    f = vec["fields"]
    (_, g), (_, h), (_, fa) = (decode(fr) for fr in vec["frames"])
    assert g["uptime_ms"] == f["uptime_ms"]
    assert g["frames_dropped"] == f["frames_dropped"] & 0xFFFF
    assert g["rx_errors"] == f["rx_errors"] & 0xFF and g["streaming"] == f["streaming"]
    for d, s in ((h, f["sensors"][0]), (fa, f["sensors"][1])):
        for key in ("sys_status", "sys_err", "opr_mode", "calib_stat"):
            assert d[key] == s[key]
        assert d["st_result"] == s["st_result"] & 0xF
        assert d["driver_state"] == s["driver_state"]
        assert d["i2c_errors"] == s["i2c_errors"] & 0xFFFF
        assert d["reinit_count"] == s["reinit_count"] & 0xFF


@pytest.mark.parametrize("vec", by_type("identify"), ids=lambda v: v["name"])
def test_identify_pages_decode_to_the_vector_fields(vec: dict) -> None:
    f = vec["fields"]
    pages = {d["page"]: d for _, d in (decode(fr) for fr in vec["frames"])}
    assert [pages[0][k] for k in ("fw_major", "fw_minor", "fw_patch")] == f["fw_version"]
    assert pages[0]["rate_hz"] == f["rate_hz"] and pages[0]["node_id"] == f["node_id"]
    assert pages[1]["hand_chip_id"] == f["sensors"][0]["chip_id"]
    assert pages[2]["forearm_sw_rev"] == f["sensors"][1]["sw_rev"]
    name = b"".join(pages[p][f"name_chars_{p}"].to_bytes(7, "little")
                    for p in sorted(pages) if p >= 3)
    assert name[:pages[1]["name_len"]].decode() == f["board_name"]


@pytest.mark.parametrize("vec", VECTORS["host_to_device"], ids=lambda v: v["name"])
def test_commands_decode_to_the_vector_fields(vec: dict) -> None:
    f = vec["fields"]
    decoded = [decode(fr) for fr in vec["frames"]]
    assert {n for n, _ in decoded} == {"COMMAND"}
    d = decoded[0][1]
    assert d["token"] == f["token"]
    if "rate_hz" in f:
        assert d["rate_hz"] == f["rate_hz"]
    if vec["command"] == "write_offsets":
        data = b"".join(dd["write_data"].to_bytes(4, "little") for _, dd in decoded)
        assert data[:22] == bytes.fromhex(f["offsets"])
        assert [dd["write_segment"] for _, dd in decoded] == list(range(6))


def test_offsets_answer_reassembles_from_the_dbc() -> None:
    vec = next(v for v in VECTORS["device_to_host"] if v["name"] == "ack_read_offsets")
    parts = {}
    for fr in vec["frames"]:
        _, d = decode(fr)
        assert d["kind"] == 4
        n = len(bytes.fromhex(fr["data"])) - 5
        parts[d["offsets_segment"]] = d["offsets_data"].to_bytes(3, "little")[:n]
    assert b"".join(parts[i] for i in range(8)) == bytes.fromhex(vec["fields"]["result"])[1:]
