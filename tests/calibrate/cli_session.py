"""Run the real ``ergoglove calibrate`` against glove-sim with a simulated person who
follows the printed instructions (``simperson.LiveSender``)."""

from __future__ import annotations

import os
import select
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from simperson import LiveSender, SimPerson, free_udp_port

from ergoglove.cli.sim_glove import SimGlove

ROOT = Path(__file__).resolve().parents[2]


def env(tmp: Path) -> dict[str, str]:
    e = {k: v for k, v in os.environ.items() if not k.startswith("ERGOGLOVE_")}
    e["PYTHONPATH"] = str(ROOT / "host") + os.pathsep + e.get("PYTHONPATH", "")
    e["XDG_CONFIG_HOME"] = str(tmp / "xdg")  # no per-user config from the machine
    e["HOME"] = str(tmp)
    return e


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ergoglove.cli", *args]


def start_glove(store: Path | None, *, motion: bool = True) -> tuple[SimGlove, int | None]:
    """glove-sim on a pty; with ``motion`` its --motion-udp port (second stdout line)."""
    args = ["--motion-udp", "0"] if motion else []
    if store is not None:
        args += ["--store", str(store)]
    sim = SimGlove(args)
    if not motion:
        return sim, None
    assert sim.proc.stdout is not None
    fd = sim.proc.stdout.fileno()
    line = b""
    deadline = time.monotonic() + 5.0
    while not line.endswith(b"\n"):
        r, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0))
        if not r:
            sim.stop()
            raise TimeoutError("glove-sim printed no motion port")
        line += os.read(fd, 1)
    return sim, int(line.split()[-1])


@dataclass
class Run:
    returncode: int
    stdout: str
    stderr: str
    elapsed_s: float
    stages_seen: list[str] = field(default_factory=list)


def run_with_person(tmp: Path, port: str, motion_port: int | None, *args: str,
                    who: SimPerson | None = None, send_skeleton: bool = True,
                    timeout: float = 40.0) -> Run:
    """``ergoglove calibrate --port PORT --skeleton udp://... ARGS --headless``; the person
    takes the posture each "Posture i/n: ... (STAGE)" line names."""
    who = who or SimPerson(seed=3)
    sk_port = free_udp_port()
    # Without the skeleton, frames go to a port nobody listens on: the camera is "off".
    sender = LiveSender(who, ("127.0.0.1", sk_port if send_skeleton else free_udp_port()),
                        motion_port)
    cmd = cli("calibrate", "--port", port, "--skeleton", f"udp://127.0.0.1:{sk_port}",
              "--headless", *args)
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env(tmp), cwd=tmp)
    sender.start()
    out: list[str] = []
    stages: list[str] = []

    def follow() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            out.append(line)
            if line.startswith("Posture "):
                stage = line.split("(")[1].split(")")[0]
                stages.append(stage)
                sender.stage = stage

    reader = threading.Thread(target=follow, daemon=True)
    reader.start()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    finally:
        reader.join(timeout=2.0)
        sender.stop()
    assert proc.stderr is not None
    err = proc.stderr.read()  # small: a line or two, so it cannot block the child
    return Run(proc.returncode, "".join(out), err, time.monotonic() - t0, stages)
