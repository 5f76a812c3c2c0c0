"""Nothing lost, nothing mislabelled: the real CLI against glove-sim. A port has one
reader (stale input discarded on open: tests/host/test_transport.py), outputs are not
overwritten without --force, no data is an error that says why, Ctrl-C exits 130 after
the summary."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from ergoglove.cli.sim_glove import SimGlove
from ergoglove.transport.serial import lock_holder

CLI = [sys.executable, "-m", "ergoglove.cli"]


@pytest.fixture(scope="module")
def glove(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SimGlove]:
    g = SimGlove(link=tmp_path_factory.mktemp("glove") / "glove")
    yield g
    g.stop()


def _env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOGLOVE_")}
    env["XDG_CONFIG_HOME"] = str(tmp_path / "xdg")
    return env


def _run(args: list[str], tmp_path: Path, timeout: float = 60
         ) -> subprocess.CompletedProcess[str]:
    return subprocess.run(CLI + args, env=_env(tmp_path), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def test_a_second_reader_is_told_who_has_the_port(glove: SimGlove, tmp_path: Path) -> None:
    first = subprocess.Popen(CLI + ["stream", "-p", glove.port, "-q"], env=_env(tmp_path),
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20
        while lock_holder(glove.port) != first.pid:  # until the first one has opened it
            assert time.monotonic() < deadline and first.poll() is None
            time.sleep(0.05)
        r = _run(["stream", "-p", glove.port, "-n", "5", "-q"], tmp_path)
        assert r.returncode == 1, r.stderr
        assert f"in use by PID {first.pid}" in r.stderr
        assert r.stderr.strip().count("\n") == 0
    finally:
        first.send_signal(signal.SIGINT)
        _, err = first.communicate(timeout=20)
    # Ctrl-C: 130, after a summary that counts what arrived
    assert first.returncode == 130, err
    assert "received" in err and "gaps 0" in err and "CRC errors 0" in err


def test_record_does_not_overwrite_without_force(glove: SimGlove, tmp_path: Path) -> None:
    out = tmp_path / "existing.mcap"
    out.write_bytes(b"precious")
    r = _run(["record", "-p", glove.port, "-o", str(out), "-d", "0.5", "-q"], tmp_path)
    assert r.returncode == 1 and "--force" in r.stderr and str(out) in r.stderr
    assert out.read_bytes() == b"precious"
    r = _run(["record", "-p", glove.port, "-o", str(out), "-d", "0.5", "-q", "--force"],
             tmp_path)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes() != b"precious"
    for args in (["report", str(out), "-o", str(out)],
                 ["replay", str(out), "--out", str(tmp_path / "keep.mcap")]):
        (tmp_path / "keep.mcap").write_bytes(b"keep")
        r = _run(args + ["-q"], tmp_path)
        assert r.returncode == 1 and "--force" in r.stderr, (args, r.stderr)
    assert (tmp_path / "keep.mcap").read_bytes() == b"keep"


def test_no_data_exits_non_zero_with_a_scheme_hint(glove: SimGlove, tmp_path: Path) -> None:
    out = tmp_path / "r.mcap"
    r = _run(["record", "-p", glove.port, "-o", str(out), "-d", "0.5", "-q"], tmp_path)
    assert r.returncode == 0, r.stderr
    r = _run(["stream", "-p", f"replay:{out}", "-q"], tmp_path)
    assert r.returncode == 1
    assert f"use mcap:{out}" in r.stderr
    r = _run(["stream", "-p", f"mcap:{out}", "-q"], tmp_path)
    assert r.returncode == 0, r.stderr
    # a port that is open but silent: record and monitor say so and fail
    silent = tmp_path / "silent.bin"
    silent.write_bytes(b"")
    r = _run(["record", "-p", f"replay:{silent}", "-o", str(tmp_path / "s.mcap"), "-q"],
             tmp_path)
    assert r.returncode == 1 and "no samples from" in r.stderr, r.stderr
    r = _run(["monitor", "-p", f"replay:{silent}", "--frames", "1", "--interval", "0.2"],
             tmp_path)
    assert r.returncode == 1 and "no samples from" in r.stderr, r.stderr


def test_version(tmp_path: Path) -> None:
    from ergoglove import __version__
    r = _run(["--version"], tmp_path)
    assert r.returncode == 0 and r.stdout.strip().startswith(f"ergoglove {__version__}")
