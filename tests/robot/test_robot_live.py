"""``ergoglove monitor --robot SPEC``: a live session's decisions reach a robot - the simulated
Baxter, or a Baxter behind rosbridge (tests/robot/rosbridge_sim_server.py over a real
WebSocket, the real roslibpy client) - with session times converted to the robot's clock at
the boundary (``robot.live.RobotClockOffset``)."""

from __future__ import annotations

import functools
import math
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from ergoglove.robot import BaxterRobot
from ergoglove.robot.live import RobotLink

ROOT = Path(__file__).resolve().parents[2]
GLOVE_SIM = ROOT / "build" / "glove-sim"


class _Session:
    """What RobotLink needs of a recording.Session: it records and is told."""

    def __init__(self) -> None:
        self.commands: list[tuple[float, int, Any]] = []
        self.done: list[tuple[int, bool]] = []

    def robot_command(self, t: float, decision_id: int, command: Any = None,
                      result: Any = None) -> None:
        self.commands.append((t, decision_id, result))

    def robot_done(self, t: float, decision_id: int, *, cancel: bool = False) -> None:
        self.done.append((decision_id, cancel))


def _step(t: float, decision: Any = None) -> Any:
    frame = SimpleNamespace(valid=True, arm_score=3)
    return SimpleNamespace(t=t, frame=frame, decision=decision)


def _decision(t: float) -> Any:
    resp = SimpleNamespace(translation_m=(0.0, 0.0, 0.03), rotation_axis=None,
                           rotation_deg=None)
    return SimpleNamespace(id=1, t=t, response=resp)


def test_session_times_reach_the_robot_on_its_own_clock() -> None:
    # The session's clock (monotonic, ~hours) and the simulated Baxter's (0 at start) are
    # far apart: a decision stamped in session time must arrive as fresh robot data.
    robot = BaxterRobot()
    session = _Session()
    link = RobotLink(robot, session, show_score=False).start()
    try:
        assert abs(link.time.offset + time.monotonic()) < 1.0
        t_frame = time.monotonic() - 0.05
        link.on_step(_step(t_frame, _decision(t_frame)))
        deadline = time.monotonic() + 10.0
        while not session.done and time.monotonic() < deadline:
            link.on_step(_step(time.monotonic()))  # fresh frames keep the watchdog fed
            time.sleep(0.02)
    finally:
        link.close()
    assert link.error is None
    (_, did, res), = session.commands
    # Judged on the robot's clock, like with like: at least the 50 ms the frame had aged
    # (a session stamp taken as a robot stamp would be hours in the future: refused).
    assert res.accepted, res.reasons
    assert 0.04 <= res.data_age_s < 0.5  # less at most the robot clock's last step
    assert [d for d, _ in session.done] == [1]  # the session was told how it ended


def test_a_move_without_fresh_data_is_stopped_and_the_session_told() -> None:
    robot = BaxterRobot()
    session = _Session()
    link = RobotLink(robot, session, show_score=False).start()
    try:
        t_frame = time.monotonic()
        link.on_step(_step(t_frame, _decision(t_frame)))
        deadline = time.monotonic() + 5.0
        while not session.done and time.monotonic() < deadline:
            time.sleep(0.02)  # no frames: the robot's watchdog must stop the move
    finally:
        link.close()
    assert session.done == [(1, True)]
    assert robot.faults and "fresh data" in robot.faults[-1].message


def _cli(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    # faulthandler: a crash of the monitor prints every thread's stack into stderr, which
    # the failing assertion shows (a SIGSEGV at its exit was seen twice in CI runs)
    return subprocess.run([sys.executable, "-m", "ergoglove.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PYTHONFAULTHANDLER": "1"})


@pytest.mark.parametrize("spec", ["baxter", "rosbridge://", "http://x:9090", "ws://h:x"])
def test_a_bad_robot_spec_is_one_line(spec: str) -> None:
    from ergoglove.cli._common import CliError
    from ergoglove.cli.monitor import _make_robot

    with pytest.raises(CliError) as e:
        _make_robot(spec)
    assert "\n" not in str(e.value) and spec in str(e.value)


def test_monitor_with_a_bad_robot_spec_says_so_in_one_line(
        capsys: pytest.CaptureFixture[str]) -> None:
    from ergoglove.cli import main

    assert main(["monitor", "--port", "loop://", "--robot", "baxter"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "--robot must be baxter-sim | rosbridge://HOST:9090" in err


def test_an_unreachable_rosbridge_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("roslibpy", reason="roslibpy is a dependency: pip install -e .[dev]")
    from ergoglove.cli._common import CliError
    from ergoglove.cli.monitor import _make_robot
    from ergoglove.robot import rosbridge

    monkeypatch.setattr(rosbridge, "RosbridgeConfig",
                        functools.partial(rosbridge.RosbridgeConfig, connect_timeout_s=0.5))
    with pytest.raises(CliError) as e:
        _make_robot("rosbridge://127.0.0.1:1")  # port 1: nothing listens
    assert "no rosbridge at rosbridge://127.0.0.1:1" in str(e.value)
    assert "\n" not in str(e.value)


needs_glove_sim = pytest.mark.skipif(
    not GLOVE_SIM.exists() and os.environ.get("CI") != "true",
    reason="build/glove-sim not built (make glove-sim)")


def _rosbridge_sim_server() -> Any:
    """tests/robot/rosbridge_sim_server.py, or the test skipped without its libraries."""
    pytest.importorskip("roslibpy", reason="roslibpy is a dependency: pip install -e .[dev]")
    pytest.importorskip("websockets", reason="websockets is a test dependency")
    sys.path.insert(0, str(Path(__file__).parent))
    import rosbridge_sim_server

    return rosbridge_sim_server


def _monitor_args(port: str, robot_url: str) -> list[str]:
    """The monitor over glove-sim with the simulated camera, a few frames, a robot."""
    return ["monitor", "--port", port, "--skeleton", "sim", "--frames", "3",
            "--interval", "1.0", "--width", "120", "--robot", robot_url]


@needs_glove_sim
def test_monitor_robot_rosbridge_moves_the_arm() -> None:
    sim_server = _rosbridge_sim_server()
    from ergoglove.cli.sim_glove import SimGlove

    # The server runs in this process; the monitor (and its roslibpy) in its own.
    server = sim_server.RosbridgeSimServer(BaxterRobot().limb.q).start()
    try:
        with SimGlove(["--noise", "0.001"]) as sim:
            p = _cli(*_monitor_args(sim.port, server.url))
        with server._lock:
            history = list(server.history)
            commands = server.commands
            images = len(server.images)
            robot_time = server.robot_time()
    finally:
        server.close()
    assert p.returncode == 0, p.stderr
    m = re.search(r"robot: (\d+) commands, (\d+) accepted", p.stderr)
    assert m is not None, p.stderr
    sent, accepted = int(m[1]), int(m[2])
    assert sent >= 1 and accepted >= 1, p.stderr  # decisions reached the robot and were taken
    assert commands > 0  # JointCommands streamed over the WebSocket
    q = np.array([h[1] for h in history])
    assert float(np.max(np.abs(q - q[0]))) > 1e-3  # and the arm behind rosbridge moved
    assert images >= 1  # the head-screen card was shown
    assert robot_time > sim_server.ROBOT_EPOCH and math.isfinite(robot_time)


@needs_glove_sim
def test_monitor_with_a_robot_leaves_no_thread_of_its_own_running() -> None:
    # A daemon thread still running when the interpreter finalises is told to exit
    # wherever it is: the head-screen thread, left drawing a card inside matplotlib's
    # C++, crashed the monitor at its exit (SIGSEGV, three CI runs).  Every thread the
    # command starts ends before it returns; only Twisted's reactor may stay (roslibpy
    # cannot restart it in a process; the program's own exit stops it: cli.main).  A
    # guard for any thread left behind; the head-screen thread's own case, caught every
    # time, is test_rosbridge.py's close-while-drawing test (here only when the race
    # falls that way: 1 run in 3 with close()'s join removed).
    sim_server = _rosbridge_sim_server()
    from twisted.internet import reactor

    from ergoglove.cli import main
    from ergoglove.cli.sim_glove import SimGlove

    def ours(t: threading.Thread) -> bool:
        target = getattr(t, "_target", None)
        return (target != reactor.run  # type: ignore[attr-defined]
                # the test server's connection threads (websockets' sync server)
                and not getattr(target, "__module__", "").startswith("websockets"))

    server = sim_server.RosbridgeSimServer(BaxterRobot().limb.q).start()
    before = set(threading.enumerate())  # the test server's own threads among them
    try:
        with SimGlove(["--noise", "0.001"]) as sim:
            rc = main(_monitor_args(sim.port, server.url))
        left = [t.name for t in threading.enumerate()
                if t not in before and t.is_alive() and ours(t)]  # as main() returned
    finally:
        server.close()
    assert rc == 0
    assert left == []


def test_a_failing_robot_is_shown_and_reported() -> None:
    class Broken(BaxterRobot):
        def move_workpiece(self, *a: Any, **k: Any) -> Any:
            raise RuntimeError("servo bus fault")

    shown: list[str] = []
    link = RobotLink(Broken(), _Session(), show_score=False, on_status=shown.append).start()
    try:
        t = time.monotonic()
        link.on_step(_step(t, _decision(t)))
        deadline = time.monotonic() + 5.0
        while link.error is None and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        link.close()
    assert isinstance(link.error, RuntimeError)
    assert shown and shown[-1] == "robot link failed: servo bus fault"
