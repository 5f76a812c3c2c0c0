"""The simulated glove's launcher: start ``build/glove-sim`` (the firmware built for Linux
with two simulated BNO055s) on a pty and hand over its port, for programs, tests, the demo
and the ``ergoglove sim-glove`` command (``cli/sim_glove.py``, which sits above this).
"""

from __future__ import annotations

import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

__all__ = ["GloveSimError", "SimGlove", "find_sim_binary"]


class GloveSimError(OSError):
    """The simulator is missing, not executable, or died while starting: an unusable
    environment (the CLI prints it as one line)."""


REPO_ROOT = Path(__file__).resolve().parents[3]
PACKAGED = Path(__file__).resolve().parents[1] / "_bin" / "glove-sim"  # built into the wheel


def find_sim_binary(explicit: str | None = None) -> Path:
    """``explicit``, $ERGOGLOVE_GLOVE_SIM, the source tree's build/glove-sim, the one the
    wheel carries (ergoglove/_bin/glove-sim), or glove-sim on PATH."""
    if explicit:  # asked for by name: never silently run another simulator instead
        if Path(explicit).is_file() and os.access(explicit, os.X_OK):
            return Path(explicit)
        raise GloveSimError(f"glove simulator {explicit} not found or not executable")
    candidates = [os.environ.get("ERGOGLOVE_GLOVE_SIM"),
                  str(REPO_ROOT / "build" / "glove-sim"), str(PACKAGED), shutil.which("glove-sim")]
    for c in candidates:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return Path(c)
    if (REPO_ROOT / "firmware").is_dir():
        raise GloveSimError("glove simulator not found: run `make glove-sim` (or set "
                            "ERGOGLOVE_GLOVE_SIM)")
    raise GloveSimError(f"glove simulator not found: {PACKAGED} is missing - reinstall "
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
                raise GloveSimError(f"{self.binary} printed no port within {timeout} s")
            chunk = os.read(fd, 1)
            if not chunk:
                self.proc.wait()
                err = self.stderr_text().strip()
                self.stop()
                raise GloveSimError(f"{self.binary} exited: {err or 'no output'}")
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
