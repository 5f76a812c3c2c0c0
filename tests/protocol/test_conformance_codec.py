"""The conformance kit's own CRC and COBS (written from SPEC §1.1-1.2, independent of the
host library) agree with the shared vectors, and its receiver counts what §1.3 counts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from ergoglove import conformance as kit

VECTORS = Path(__file__).resolve().parents[2] / "protocol" / "vectors"


def test_crc_matches_vectors() -> None:
    v = json.loads((VECTORS / "crc.json").read_text())
    assert kit.crc16(b"123456789") == v["check"]
    for x in v["vectors"]:
        assert kit.crc16(bytes.fromhex(x["input"])) == x["crc"], x


def test_cobs_matches_vectors() -> None:
    for x in json.loads((VECTORS / "cobs.json").read_text())["vectors"]:
        dec, enc = bytes.fromhex(x["decoded"]), bytes.fromhex(x["encoded"])
        assert kit.cobs_encode(dec) == enc, x["name"]
        assert kit.cobs_decode(enc) == dec, x["name"]


def test_receiver_counts_rejected_runs() -> None:
    link = kit.Link("unused")
    good = kit.cobs_encode(kit.frame(kit.T_NACK, b"\x00\x00\x01\x01"))
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0x01
    link._run_done(good, 0.0, True)
    link._run_done(bytes(bad_crc), 0.0, False)
    link._run_done(b"\x09\x01", 0.0, False)
    link._run_done(b"\x55" * 259, 0.0, False)
    link._run_done(kit.cobs_encode(kit.frame(1, bytes(26), version=2)), 0.0, False)
    assert [(f.type, f.after_lone_zero) for f in link.frames] == [(kit.T_NACK, True)]
    assert link.errors == {"oversize": 1, "truncated": 1, "crc_errors": 1,
                           "bad_version": 1}


def test_module_entry_point_bad_port_is_one_line() -> None:
    r = subprocess.run([sys.executable, "-m", "ergoglove.conformance", "--port",
                        "/nonexistent/tty"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "error" in r.stderr, r.stderr
