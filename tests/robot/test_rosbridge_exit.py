"""roslibpy's event loop (Twisted's reactor on a daemon thread) is stopped before the
process ends, so no thread is inside Twisted while the interpreter finalises (a daemon
thread in a C call then is told to exit there: what crashed a monitor at its exit, in
the head-screen thread, tests/robot/test_rosbridge.py).

Each case runs in a subprocess: the reactor cannot be started twice in one process."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("roslibpy", reason="roslibpy is a dependency: pip install -e .[dev]")

START = """
import sys, threading, time
from roslibpy.comm.comm_autobahn import TwistedEventLoopManager
from twisted.internet import reactor
TwistedEventLoopManager().run()
deadline = time.monotonic() + 5
while not reactor.running and time.monotonic() < deadline:
    time.sleep(0.01)
assert reactor.running
loop = [t for t in threading.enumerate() if getattr(t, "_target", None) == reactor.run]
assert len(loop) == 1
"""


def _run(body: str) -> str:
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(START + body)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_stop_event_loop_ends_the_reactor_and_its_thread() -> None:
    out = _run("""
from ergoglove.robot.rosbridge import stop_event_loop
print(stop_event_loop(), reactor.running, loop[0].is_alive())
""")
    assert out.split() == ["True", "False", "False"]


def test_stop_event_loop_without_a_reactor_is_a_no_op() -> None:
    p = subprocess.run([sys.executable, "-c",
                        "from ergoglove.robot.rosbridge import stop_event_loop; "
                        "import sys; print(stop_event_loop(), "
                        "'twisted.internet.reactor' in sys.modules)"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["True", "False"]  # nothing started, nothing imported


def test_the_command_run_as_a_program_stops_it() -> None:
    # main() with no argv is the process's own run (python -m ergoglove.cli, the
    # console script): it stops the loop on the way out, whatever the command
    out = _run("""
import ergoglove.robot.rosbridge
from ergoglove.cli import main
sys.argv = ["ergoglove", "ports"]
rc = main()
print(rc, reactor.running, loop[0].is_alive())
""")
    assert out.split()[-3:] == ["0", "False", "False"]


def test_a_call_from_a_test_leaves_it_running() -> None:
    # main([...]) is a caller's (the tests'): the loop may still be needed in-process
    out = _run("""
import ergoglove.robot.rosbridge
from ergoglove.cli import main
rc = main(["ports"])
print(rc, reactor.running, loop[0].is_alive())
""")
    assert out.split()[-3:] == ["0", "True", "True"]
