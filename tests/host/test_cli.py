"""The ergoglove command: --help everywhere, one-line errors without tracebacks, and the
commands against a replayed recording or the simulated glove."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from host_fakes import sample_wire

from ergoglove.cli import main
from ergoglove.discovery import classify

ROOT = Path(__file__).resolve().parents[2]


def run_cli(*args: str, timeout: float = 30) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ergoglove.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


@pytest.mark.parametrize("args", [[], ["sim-glove"], ["stream"], ["identify"], ["offsets"],
                                  ["offsets", "read"], ["offsets", "write"],
                                  ["offsets", "save"], ["ports"]])
def test_help_everywhere(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as ei:
        main([*args, "--help"])
    assert ei.value.code == 0
    assert "usage: ergoglove" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["stream"], "--port"),
    (["stream", "--port", "/dev/does-not-exist"], "cannot open /dev/does-not-exist"),
    (["identify", "--port", "replay:/no/such/file.bin"], "cannot read recording"),
    (["offsets", "write", "--port", "loop://", "/no/such.json"], "cannot read /no/such.json"),
    (["stream", "--port", "loop://", "--count", "-1"], "--count must be >= 0"),
    (["nonsense"], "invalid choice"),
    (["stream", "--port", "loop://", "--timeout", "0.2", "--count", "1"], "no samples"),
])
def test_user_mistakes_give_one_line_and_nonzero_exit(args: list[str], message: str) -> None:
    r = run_cli(*args)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert message in lines[0]
    assert "Traceback" not in r.stderr


def test_identify_timeout_is_one_line(tmp_path: Path) -> None:
    rec = tmp_path / "r.bin"
    rec.write_bytes(b"".join(sample_wire(i, i * 10_000) for i in range(10)))
    r = run_cli("identify", "--port", f"replay:{rec}", "--timeout", "0.2")
    assert r.returncode == 1 and "no answer to IDENTIFY" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_stream_json_from_a_replay(tmp_path: Path) -> None:
    rec = tmp_path / "r.bin"
    rec.write_bytes(b"\x00" + b"".join(sample_wire(i, i * 10_000) for i in range(40) if i != 7))
    r = run_cli("stream", "--port", f"replay:{rec}", "--json", "--count", "20")
    assert r.returncode == 0, r.stderr
    rows = [json.loads(x) for x in r.stdout.splitlines()]
    assert [x["seq"] for x in rows] == [i for i in range(21) if i != 7]
    assert rows[0]["hand"]["quat"] == [1.0, 0.0, 0.0, 0.0] and rows[0]["hand"]["valid"]
    assert "received 20 samples" in r.stderr and "gaps 1" in r.stderr
    assert "CRC errors 0" in r.stderr


def test_sim_glove_serves_a_pty_and_stream_reads_it(tmp_path: Path) -> None:
    sim = ROOT / "build" / "glove-sim"
    if not sim.exists():
        subprocess.run(["make", "glove-sim"], cwd=ROOT, check=True, capture_output=True)
    link = tmp_path / "g"
    p = subprocess.Popen([sys.executable, "-m", "ergoglove.cli", "sim-glove", "--pty",
                          "--link", str(link)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == str(link)
        r = run_cli("stream", "--port", str(link), "--count", "5", "--json")
        assert r.returncode == 0, r.stderr
        assert len(r.stdout.splitlines()) == 5
        r = run_cli("identify", "--port", str(link), "--json")
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["board_name"] == "glove-sim"
        out = tmp_path / "offs.json"
        time.sleep(1.0)  # the simulated BNO055s boot (650 ms) before offsets can be read
        r = run_cli("offsets", "read", "--port", str(link), "--out", str(out))
        assert r.returncode == 0, r.stderr
        r = run_cli("offsets", "write", "--port", str(link), str(out))
        assert r.returncode == 0 and "wrote hand" in r.stdout, r.stderr
        bad = tmp_path / "bad.json"
        bad.write_text('{"format": "ergoglove-offsets", "version": 1, "sensors": {"hand": 3}}')
        r = run_cli("offsets", "write", "--port", str(link), str(bad))
        assert r.returncode == 1 and "sensors.hand must be an object" in r.stderr
    finally:
        p.terminate()
        assert p.wait(5) == 143  # SIGTERM, after stopping glove-sim and its link
    assert not link.exists()


def test_ports_command_runs() -> None:
    r = run_cli("ports", "--json")
    assert r.returncode == 0
    for line in r.stdout.splitlines():
        assert "likely_glove" in json.loads(line)


@pytest.mark.parametrize("device, vid, pid, desc, likely, why", [
    ("/dev/ttyUSB0", 0x10C4, 0xEA60, "CP2102", True, "Silicon Labs CP210x"),
    ("/dev/ttyUSB1", 0x1A86, 0x7523, "USB-Serial", True, "WCH CH340"),
    ("/dev/ttyACM0", 0x303A, 0x1001, "USB JTAG/serial", True, "Espressif native USB"),
    ("/dev/ttyUSB2", 0x0403, 0x6015, "FT231X", True, "FTDI"),
    ("/dev/ttyACM1", 0x0483, 0x5740, "STM32 VCP", True, "STM32 virtual COM port"),
    ("/dev/ttyACM2", 0x2341, 0x0043, "Arduino Uno", True, "USB CDC-ACM"),
    ("/dev/ttyUSB3", 0x067B, 0x2303, "PL2303", False, "unknown USB device"),
    ("/dev/ttyS0", None, None, "ttyS0", False, "not USB"),
])
def test_discovery_heuristic(device: str, vid: int | None, pid: int | None, desc: str,
                             likely: bool, why: str) -> None:
    assert classify(device, vid, pid, desc) == (likely, why)
