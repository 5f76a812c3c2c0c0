"""Stations as separate processes (``ergoglove station`` on glove-sim with the simulated
camera), the fleet service in the test's process, all on 127.0.0.1."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fleet_helpers import endpoint, fleet_session, free_port, wait_until

from ergoglove.fleet.service import FleetService

REPO = Path(__file__).resolve().parents[2]
GLOVE_SIM = REPO / "build" / "glove-sim"

pytestmark = pytest.mark.skipif(
    not GLOVE_SIM.exists() and os.environ.get("CI") != "true",
    reason="needs build/glove-sim (make glove-sim)")


def _station(port: int, name: str, worker: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "ergoglove.cli", "station", "-q", "--name", name,
         "--worker", worker, "--site", "plant", "--connect", endpoint(port),
         "--port", "glove-sim", "--skeleton", "sim", "--duration", "60"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=REPO)


def test_killed_station_reported_within_2s_and_stations_never_mix() -> None:
    port = free_port()
    fz = fleet_session(port)
    fleet = FleetService(fz, "plant")
    procs = [_station(port, "line-1", "w-ada"), _station(port, "line-2", "w-bo")]
    try:
        def scored(name: str) -> float:
            return sum(t.level_s[1] + t.level_s[2] + t.level_s[3] + t.level_s[4]
                       for t in fleet.station_totals() if t.name == name)
        assert wait_until(lambda: scored("line-1") > 0.5 and scored("line-2") > 0.5, 30), (
            [p.poll() for p in procs], fleet.events)
        os.kill(procs[0].pid, signal.SIGKILL)  # no goodbye: the process just ends
        killed = time.monotonic()
        assert wait_until(lambda: not fleet.stations["line-1"].online
                          or fleet.stations["line-1"].silent, 2.0)
        reported = time.monotonic() - killed
        assert reported < 2.0
        before = scored("line-2")
        assert wait_until(lambda: scored("line-2") > before + 0.5, 10)  # the other goes on
        assert not fleet.stations["line-2"].silent and fleet.stations["line-2"].online
        workers = {t.name: t for t in fleet.worker_totals()}
        assert set(workers) == {"w-ada", "w-bo"}
        for name, worker in (("line-1", "w-ada"), ("line-2", "w-bo")):
            st = fleet.stations[name]
            assert {led.worker for led in st.boots.values()} == {worker}
            assert {led.station for led in st.boots.values()} == {name}
        assert fleet.bad == 0
        assert fleet.station_totals()[1].gaps == 0
        # The fleet vanishes while line-2 streams (its session and links close mid-put);
        # line-2 keeps its session, and Ctrl-C ends it the CLI's way: 130, no traceback
        # (its close used to fail with Zenoh's "Already borrowed" and exit 1).
        fleet.close()
        fz.close()
        time.sleep(0.5)
        procs[1].send_signal(signal.SIGINT)
        _, err = procs[1].communicate(timeout=15)
        assert procs[1].returncode == 130, err.decode()[-2000:]
        assert b"Traceback" not in err and b"Already borrowed" not in err
    finally:
        for pr in procs:
            if pr.poll() is None:
                pr.send_signal(signal.SIGINT)
        for pr in procs:
            try:
                pr.wait(10)
            except subprocess.TimeoutExpired:
                pr.kill()
                pr.wait()
        fleet.close()
        fz.close()
