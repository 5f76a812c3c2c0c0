"""``ergoglove replay --to``: a recording played back to live consumers at the recorded
pace - the glove's bytes to a port, the skeleton frames to the UDP feed."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

from ergoglove.recording import codec
from ergoglove.recording.reader import Recording

CLI = [sys.executable, "-m", "ergoglove.cli"]


def test_replay_to_a_port_and_udp_at_recorded_speed(synthetic_recording: Path) -> None:
    rec = Recording(synthetic_recording)
    raw = b"".join(codec.raw_bytes(m.data) for m in rec.messages(["/glove/raw"])
                   if m.data.get("event", "data") == "data")
    skeletons = [m.data for m in rec.messages(["/skeleton"])]
    times = [m.t for m in rec.messages(["/glove/raw", "/skeleton"])]
    recorded_s = times[-1] - times[0]

    master, slave = os.openpty()
    tty.setraw(slave)
    got = bytearray()
    stop = threading.Event()

    def read_master() -> None:
        os.set_blocking(master, False)
        while not stop.is_set():
            try:
                got.extend(os.read(master, 65536))
            except BlockingIOError:
                time.sleep(0.005)
            except OSError:
                return

    reader = threading.Thread(target=read_master, daemon=True)
    reader.start()
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    udp.settimeout(0.2)
    frames: list[dict] = []  # type: ignore[type-arg]

    def read_udp() -> None:
        while not stop.is_set():
            try:
                frames.append(json.loads(udp.recv(65536)))
            except TimeoutError:
                continue
            except OSError:
                return

    ureader = threading.Thread(target=read_udp, daemon=True)
    ureader.start()
    speed = 8.0
    t0 = time.monotonic()
    r = subprocess.run(CLI + ["replay", str(synthetic_recording), "--speed", str(speed),
                              "--to", os.ttyname(slave),
                              "--to", f"udp://127.0.0.1:{udp.getsockname()[1]}"],
                       capture_output=True, text=True, timeout=120)
    wall = time.monotonic() - t0
    time.sleep(0.3)
    stop.set()
    reader.join(timeout=2)
    ureader.join(timeout=2)
    os.close(master)
    os.close(slave)
    udp.close()
    assert r.returncode == 0, r.stderr
    assert bytes(got) == raw  # every recorded byte, in order, nothing else
    assert len(frames) == len(skeletons)
    assert [f["t"] for f in frames] == [s["t"] for s in skeletons]
    played_s = float(re.search(r" in ([0-9.]+) s ", r.stderr).group(1))  # type: ignore[union-attr]
    assert played_s >= recorded_s / speed - 0.01  # paced, not as fast as possible
    assert wall >= played_s
    assert f"glove bytes {len(raw)}" in r.stderr
