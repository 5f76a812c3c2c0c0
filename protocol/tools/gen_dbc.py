#!/usr/bin/env python3
"""Write protocol/ergoglove.dbc: the CAN frames of SPEC.md section 7 for CAN tools.

    python3 protocol/tools/gen_dbc.py [--node N] [--out PATH] [--check]

A DBC file names fixed identifiers, so it describes one node (default 1, the glove's
default node id); `--node` writes the file for another glove. Generated rather than
hand-edited so that the tables of SPEC.md 7 have one spelling here; the tests decode
every CAN vector with cantools through this file and compare with the host decoder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

Q = 1.0 / 16384.0  # BNO055 quaternion LSB

CALIB = [("mag", 0), ("acc", 2), ("gyr", 4), ("sys", 6)]
SYS_STATUS = {0: "idle", 1: "system_error", 2: "initialising_peripherals",
              3: "system_initialisation", 4: "executing_selftest", 5: "fusion_running",
              6: "running_without_fusion"}
DRIVER_STATE = {0: "off", 1: "power_on", 2: "probe", 3: "configuring", 4: "wait_fusion",
                5: "running", 6: "backoff"}
COMMANDS = {0x81: "IDENTIFY", 0x82: "START", 0x83: "STOP", 0x84: "SET_RATE",
            0x85: "SET_PLACEMENT", 0x86: "READ_OFFSETS", 0x87: "WRITE_OFFSETS",
            0x88: "SAVE_OFFSETS", 0x89: "RESET_SENSOR", 0x8A: "GET_STATUS"}
ERRORS = {1: "BAD_FRAME", 2: "BAD_VERSION", 3: "UNKNOWN_COMMAND", 4: "BAD_LENGTH",
          5: "BAD_VALUE", 6: "SENSOR_UNAVAILABLE", 7: "BUSY", 8: "STORAGE_FAILED"}


def sig(name: str, start: int, size: int, signed: bool = False, scale: float = 1.0,
        lo: float | None = None, hi: float | None = None, unit: str = "",
        mux: str = "", rx: str = "Host") -> str:
    if lo is None:
        lo = -(2 ** (size - 1)) * scale if signed else 0
    if hi is None:
        hi = ((2 ** (size - 1)) - 1) * scale if signed else (2 ** size - 1) * scale
    m = f" {mux}" if mux else ""
    return (f" SG_ {name}{m} : {start}|{size}@1{'-' if signed else '+'} ({scale:.12g},0) "
            f"[{lo:.12g}|{hi:.12g}] \"{unit}\" {rx}")


def build(node: int) -> str:
    out = ['VERSION "ergoglove protocol 1"', "", "NS_ :", "    CM_", "    VAL_", "    BA_DEF_",
           "    BA_", "    SG_MUL_VAL_", "", "BS_:", "", "BU_: Glove Host", ""]
    comments: list[str] = []
    values: list[str] = []

    def msg(function: int, name: str, sender: str, signals: list[str], doc: str) -> int:
        fid = function << 7 | node
        out.append(f"BO_ {fid} {name}: 8 {sender}")
        out.extend(signals)
        out.append("")
        comments.append(f'CM_ BO_ {fid} "{doc}";')
        return fid

    for k, part in ((3, "HAND"), (4, "FOREARM")):
        msg(k, f"QUAT_{part}", "Glove", [
            sig("quat_x", 0, 16, True, Q), sig("quat_y", 16, 16, True, Q),
            sig("quat_z", 32, 16, True, Q), sig("seq8", 48, 8),
            sig("valid", 56, 1), sig("fault", 57, 1), sig("reset_seen", 58, 1),
            sig("configuring", 59, 1)],
            f"{part.lower()} quaternion x, y, z with w >= 0 (w = sqrt(1 - x^2 - y^2 - z^2)); "
            "seq8 pairs it with TIME")
    msg(5, "TIME", "Glove", [
        sig("seq", 0, 16), sig("t_us", 16, 32, unit="us")]
        + [sig(f"calib_hand_{n}", 48 + b, 2) for n, b in CALIB]
        + [sig(f"calib_forearm_{n}", 56 + b, 2) for n, b in CALIB],
        "sample sequence number, device timestamp, CALIB_STAT of both sensors")
    msg(6, "STATUS_GLOVE", "Glove", [
        sig("uptime_ms", 0, 32, unit="ms"), sig("frames_dropped", 32, 16),
        sig("rx_errors", 48, 8), sig("streaming", 56, 8)], "glove status, about 1 Hz")
    for k, part in ((7, "HAND"), (8, "FOREARM")):
        fid = msg(k, f"STATUS_{part}", "Glove", [
            sig("sys_status", 0, 8), sig("sys_err", 8, 8), sig("st_result", 16, 4),
            sig("driver_state", 20, 4), sig("opr_mode", 24, 8), sig("calib_stat", 32, 8),
            sig("i2c_errors", 40, 16), sig("reinit_count", 56, 8)],
            f"{part.lower()} BNO055 status registers and driver counters")
        values.append(f"VAL_ {fid} sys_status " + " ".join(
            f'{k} "{v}"' for k, v in SYS_STATUS.items()) + " ;")
        values.append(f"VAL_ {fid} driver_state " + " ".join(
            f'{k} "{v}"' for k, v in DRIVER_STATE.items()) + " ;")
    msg(9, "IDENTIFY", "Glove", [
        sig("page", 0, 8, mux="M"),
        sig("fw_major", 8, 8, mux="m0"), sig("fw_minor", 16, 8, mux="m0"),
        sig("fw_patch", 24, 8, mux="m0"), sig("protocol_version", 32, 8, mux="m0"),
        sig("rate_hz", 40, 16, unit="Hz", mux="m0"), sig("node_id", 56, 8, mux="m0"),
        sig("hand_chip_id", 8, 8, mux="m1"), sig("hand_sw_rev", 16, 16, mux="m1"),
        sig("hand_placement", 32, 8, mux="m1"), sig("name_len", 40, 8, mux="m1"),
        sig("forearm_chip_id", 8, 8, mux="m2"), sig("forearm_sw_rev", 16, 16, mux="m2"),
        sig("forearm_placement", 32, 8, mux="m2")]
        + [sig(f"name_chars_{p}", 8, 56, mux=f"m{p}") for p in range(3, 8)],
        "firmware and sensor identity, multiplexed by page; pages 3-7 hold the board "
        "name, 7 ASCII bytes each, first character in the lowest byte")
    fid = msg(1, "COMMAND", "Host", [
        sig("command", 0, 8, mux="M", rx="Glove"), sig("token", 8, 8, rx="Glove"),
        sig("rate_hz", 16, 16, unit="Hz", mux="m132", rx="Glove"),
        sig("placement_sensor", 16, 8, mux="m133", rx="Glove"),
        sig("placement", 24, 8, mux="m133", rx="Glove"),
        sig("read_sensor", 16, 8, mux="m134", rx="Glove"),
        sig("write_sensor", 16, 8, mux="m135", rx="Glove"),
        sig("write_segment", 24, 8, mux="m135", rx="Glove"),
        sig("write_data", 32, 32, mux="m135", rx="Glove"),
        sig("save_sensor", 16, 8, mux="m136", rx="Glove"),
        sig("reset_sensor", 16, 8, mux="m137", rx="Glove")],
        "host command; DLC = 1 + the serial body length; WRITE_OFFSETS in 6 segments")
    values.append(f"VAL_ {fid} command " + " ".join(
        f'{k} "{v}"' for k, v in COMMANDS.items()) + " ;")
    fid = msg(2, "RESPONSE", "Glove", [
        sig("kind", 0, 8, mux="M"), sig("token", 8, 8), sig("command", 16, 8),
        sig("error", 24, 8, mux="m5"), sig("detail", 32, 8, mux="m5"),
        sig("offsets_sensor", 24, 8, mux="m4"), sig("offsets_segment", 32, 8, mux="m4"),
        sig("offsets_data", 40, 24, mux="m4")],
        "ACK (kind 4; DLC 3, or 8-frame offsets answers) or NACK (kind 5, DLC 5)")
    values.append(f'VAL_ {fid} kind 4 "ACK" 5 "NACK" ;')
    values.append(f"VAL_ {fid} error " + " ".join(
        f'{k} "{v}"' for k, v in ERRORS.items()) + " ;")
    values.append(f"VAL_ {fid} command " + " ".join(
        f'{k} "{v}"' for k, v in COMMANDS.items()) + " ;")
    return "\n".join(out + comments + [""] + values) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--node", type=int, default=1)
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parent.parent / "ergoglove.dbc")
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args()
    if not 1 <= a.node <= 127:
        ap.error("--node must be 1..127")
    text = build(a.node)
    if a.check:
        if not a.out.exists() or a.out.read_text() != text:
            print(f"{a.out}: differs from gen_dbc.py", file=sys.stderr)
            return 1
        return 0
    a.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
