"""SIGTERM (``kill``, ``timeout``, a service manager) stops every long-running command as
Ctrl-C does: the summary is written, files are closed whole, and the exit status is the
shell's convention, 128 + 15 = 143. Real ``ergoglove`` processes against glove-sim; the
commands run side by side so the whole file costs about one command's start-up."""

from __future__ import annotations

import os
import pty
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from ergoglove.cli.sim_glove import SimGlove
from ergoglove.recording.reader import Recording
from ergoglove.recording.schema import T_SAMPLES

CLI = [sys.executable, "-m", "ergoglove.cli"]
SIGTERM_EXIT = 128 + signal.SIGTERM


@pytest.fixture()
def gloves(tmp_path: Path) -> Iterator[list[SimGlove]]:
    gs = [SimGlove(link=tmp_path / f"glove{i}") for i in range(3)]
    yield gs
    for g in gs:
        g.stop()


def _env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOGLOVE_")}
    env["XDG_CONFIG_HOME"] = str(tmp_path / "xdg")
    return env


class Proc:
    """A CLI process whose stdout and stderr are collected as they come (a full pipe
    would block it), so a test can wait for a line before signalling it."""

    def __init__(self, args: list[str], tmp_path: Path) -> None:
        self.args = args
        self.p = subprocess.Popen(CLI + args, env=_env(tmp_path), stdin=subprocess.DEVNULL,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.out: list[str] = []
        self.err: list[str] = []
        self._threads = [threading.Thread(target=self._pump, args=(f, buf), daemon=True)
                         for f, buf in ((self.p.stdout, self.out), (self.p.stderr, self.err))]
        for t in self._threads:
            t.start()

    @staticmethod
    def _pump(f: object, buf: list[str]) -> None:
        for line in f:  # type: ignore[attr-defined]
            buf.append(line)

    def wait_for(self, ready: Callable[[], bool], timeout: float = 30) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert self.p.poll() is None, (self.args, self.p.returncode, "".join(self.err))
            assert time.monotonic() < deadline, (self.args, "".join(self.err))
            time.sleep(0.05)

    def terminate(self) -> tuple[int, str, str]:
        self.p.send_signal(signal.SIGTERM)
        try:
            rc = self.p.wait(20)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
            raise
        for t in self._threads:
            t.join(5)
        return rc, "".join(self.out), "".join(self.err)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_sigterm_finishes_every_long_running_command(
        gloves: list[SimGlove], tmp_path: Path) -> None:
    out = tmp_path / "r.mcap"
    fleet_file = tmp_path / "fleet.mcap"
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    # Terminated in this order: the station before the fleet it publishes to.
    procs = {
        "record": Proc(["record", "-p", gloves[0].port, "-o", str(out)], tmp_path),
        "stream": Proc(["stream", "-p", gloves[1].port], tmp_path),
        "monitor": Proc(["monitor", "-p", gloves[2].port, "--frames", "1000",
                         "--interval", "0.3", "--width", "100"], tmp_path),
        "station": Proc(["station", "--name", "s1", "--site", "plant", "--connect", endpoint,
                         "--port", "glove-sim"], tmp_path),
        "fleet": Proc(["fleet", "--site", "plant", "--listen", endpoint, "--record",
                       str(fleet_file), "--interval", "0.3", "--frames", "1000"], tmp_path),
    }
    try:
        procs["record"].wait_for(lambda: any("recording" in x for x in procs["record"].err))
        procs["stream"].wait_for(lambda: len(procs["stream"].out) > 5)
        procs["monitor"].wait_for(lambda: len(procs["monitor"].out) > 5)
        procs["station"].wait_for(lambda: any("publishing" in x for x in procs["station"].out))
        procs["fleet"].wait_for(lambda: any(" s1 " in x for x in procs["fleet"].out))
        time.sleep(0.5)  # the recording holds some samples and their scores
        res = {name: p.terminate() for name, p in procs.items()}
    finally:
        for p in procs.values():
            if p.p.poll() is None:
                p.p.kill()
                p.p.wait()
    for name, (rc, _, err) in res.items():
        assert rc == SIGTERM_EXIT, (name, rc, err)
    _, _, err = res["record"]
    assert "wrote" in err and "stopped: SIGTERM" in err and "link: gaps" in err, err
    _, _, err = res["stream"]
    assert "received" in err and "CRC errors" in err, err
    _, _, err = res["monitor"]
    assert "ergoglove monitor:" in err and "samples" in err, err
    assert fleet_file.stat().st_size > 0
    # the recording reads back whole: footer reached, nothing skipped, and it holds
    # every sample the summary counted
    rec = Recording(out)
    rec.require_session()
    n_samples = sum(1 for m in rec.messages() if m.topic == T_SAMPLES)
    assert rec.complete and rec.damage is None, rec.damage
    summary = res["record"][2]
    said = int(summary.split(" samples,")[0].rsplit(" ", 1)[1])
    assert n_samples == said > 20, summary
    assert (rec.session_end or {}).get("reason") == "SIGTERM", rec.session_end

    # replay --to: plays the recording to a pty at a tenth of its speed; SIGTERM after
    # the first bytes arrive
    master, slave = pty.openpty()
    try:
        rp = Proc(["replay", str(out), "--to", os.ttyname(slave), "--speed", "0.1"],
                  tmp_path)
        r, _, _ = select.select([master], [], [], 30)
        assert r and os.read(master, 4096), "".join(rp.err)
        rc, _, err = rp.terminate()
    finally:
        os.close(master)
        os.close(slave)
    assert rc == SIGTERM_EXIT, err
    assert "played" in err and "interrupted" in err, err
