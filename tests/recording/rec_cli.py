"""Running the real ``ergoglove`` command line in a subprocess.

Until the lead lists record/replay/plot/report in ``cli.SUBCOMMANDS``, the runner adds
the ones that are missing before calling ``ergoglove.cli.main`` (a no-op afterwards)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUNNER = (
    "import sys, ergoglove.cli as c\n"
    "for m in ('record', 'replay', 'plot', 'report'):\n"
    "    if m not in c.SUBCOMMANDS: c.SUBCOMMANDS.append(m)\n"
    "sys.exit(c.main(sys.argv[1:]))\n"
)


def cmd(*args: str) -> list[str]:
    return [sys.executable, "-c", RUNNER, *args]


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT / "host") + os.pathsep + e.get("PYTHONPATH", "")
    return e


def run(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd(*args), capture_output=True, text=True, timeout=timeout,
                          env=env(), cwd=ROOT)


def popen(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env(), cwd=ROOT)


def assert_clean_error(p: subprocess.CompletedProcess[str], code: int | None = None) -> None:
    """A user mistake: non-zero exit, one line on stderr, no traceback."""
    assert p.returncode != 0, p
    if code is not None:
        assert p.returncode == code, p
    assert "Traceback" not in p.stderr, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
