"""``ergoglove sim-glove``: start the simulated glove (the firmware built for Linux) and
print the port it serves. :class:`SimGlove` is the same launcher for programs and tests.
"""

from __future__ import annotations

import argparse
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

from ._common import CliError, Renamed

REPO_ROOT = Path(__file__).resolve().parents[3]
PACKAGED = Path(__file__).resolve().parents[1] / "_bin" / "glove-sim"  # built into the wheel


def find_sim_binary(explicit: str | None = None) -> Path:
    """``explicit``, $ERGOGLOVE_GLOVE_SIM, the source tree's build/glove-sim, the one the
    wheel carries (ergoglove/_bin/glove-sim), or glove-sim on PATH."""
    if explicit:  # asked for by name: never silently run another simulator instead
        if Path(explicit).is_file() and os.access(explicit, os.X_OK):
            return Path(explicit)
        raise CliError(f"glove simulator {explicit} not found or not executable")
    candidates = [os.environ.get("ERGOGLOVE_GLOVE_SIM"),
                  str(REPO_ROOT / "build" / "glove-sim"), str(PACKAGED), shutil.which("glove-sim")]
    for c in candidates:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return Path(c)
    if (REPO_ROOT / "firmware").is_dir():
        raise CliError("glove simulator not found: run `make glove-sim` (or set "
                       "ERGOGLOVE_GLOVE_SIM)")
    raise CliError(f"glove simulator not found: {PACKAGED} is missing - reinstall "
                   "ergoglove from its wheel or source (pip builds it), or set "
                   "ERGOGLOVE_GLOVE_SIM")


class SimGlove:
    """A running ``glove-sim --pty``: ``port`` is the pty path (or the ``link`` symlink,
    which survives --link-drop). ``stop()`` sends SIGTERM and waits."""

    def __init__(self, args: Sequence[str] = (), binary: str | Path | None = None,
                 link: str | Path | None = None, startup_timeout: float = 5.0) -> None:
        self.binary = find_sim_binary(str(binary) if binary else None)
        self.link = Path(link) if link else None
        # --die-with-parent: a launcher killed outright (SIGKILL) leaves no orphan glove
        cmd = [str(self.binary), "--pty", "--die-with-parent", *args]
        if self.link is not None:
            cmd += ["--link", str(self.link)]
        self.cmd = cmd
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the process
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self._stderr,
                                     stdin=subprocess.DEVNULL)
        self.started_at = time.monotonic()
        self.pty = self._read_port(startup_timeout)

    def _read_port(self, timeout: float) -> str:
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        line = b""
        deadline = time.monotonic() + timeout
        while not line.endswith(b"\n"):
            left = deadline - time.monotonic()
            r, _, _ = select.select([fd], [], [], max(left, 0))
            if not r:
                self.stop()
                raise CliError(f"{self.binary} printed no port within {timeout} s")
            chunk = os.read(fd, 1)
            if not chunk:
                self.proc.wait()
                err = self.stderr_text().strip()
                self.stop()
                raise CliError(f"{self.binary} exited: {err or 'no output'}")
            line += chunk
        return line.decode().split()[-1]

    @property
    def port(self) -> str:
        return str(self.link) if self.link is not None else self.pty

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        return self.proc.returncode

    def stderr_text(self) -> str:
        """What the simulator wrote on stderr so far."""
        self._stderr.seek(0)
        return self._stderr.read().decode(errors="replace")

    def __enter__(self) -> SimGlove:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()


PASSTHROUGH = ["--rate", "--seq0", "--t0-us", "--seed", "--noise", "--motion-hand",
               "--motion-forearm", "--link-drop", "--truth", "--store", "--duration",
               "--board"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("sim-glove", help="start the simulated glove and print its port",
                       description="Start build/glove-sim (the firmware built for Linux with "
                       "two simulated BNO055s). With --pty, print the pty it serves and run "
                       "until Ctrl-C; without, speak the protocol on stdin/stdout.")
    p.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal")
    p.add_argument("--link", help="keep a symlink at this path to the pty")
    p.add_argument("--glove-sim", "--binary", dest="binary", metavar="PATH", action=Renamed,
                   help="the simulator executable (default: build/glove-sim; --binary is "
                        "the deprecated spelling)")
    p.add_argument("--node", "--node-id", dest="node_id", metavar="N", action=Renamed,
                   help="CAN node id 1..127 (glove-sim's --node-id; default: no CAN, 1 "
                        "with --slcan)")
    p.add_argument("--slcan", action="store_true",
                   help="serve as a SLCAN (Lawicel) USB-CAN adapter with the glove behind "
                        "it: read it with --can slcan:PORT --node N")
    p.add_argument("--gloves", metavar="N", help="with --slcan: N gloves on the bus")
    for opt in PASSTHROUGH:
        p.add_argument(opt, metavar=opt.lstrip("-").upper().replace("-", "_"),
                       help="passed to glove-sim (see glove-sim --help)")
    p.add_argument("--fault", action="append", default=[],
                   metavar="SENSOR:KIND:AT[:DUR]", help="inject a fault (repeatable)")
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    args: list[str] = []
    for opt in PASSTHROUGH:
        v = getattr(a, opt.lstrip("-").replace("-", "_"))
        if v is not None:
            args += [opt, v]
    for f in a.fault:
        args += ["--fault", f]
    if a.node_id is not None:
        args += ["--node-id", a.node_id]
    if a.slcan:
        args.append("--slcan")
    if a.gloves is not None:
        args += ["--gloves", a.gloves]
    binary = find_sim_binary(a.binary)
    if not a.pty:
        if a.link:
            raise CliError("--link needs --pty")
        os.execv(binary, [str(binary), *args])  # stdin/stdout become the link
    sim = SimGlove(args, binary=binary, link=a.link)
    print(sim.port, flush=True)
    stop = False

    def on_term(signum: int, frame: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_term)
    try:
        while not stop and sim.alive():
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    rc = sim.stop()
    if rc not in (0, -signal.SIGTERM) and not stop:
        print(f"ergoglove sim-glove: simulator exited with status {rc}", file=sys.stderr)
        return 1
    return 0
