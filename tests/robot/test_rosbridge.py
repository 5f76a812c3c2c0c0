"""RosbridgeBaxter over a real WebSocket with the real roslibpy client, against a rosbridge
v2 server (tests/robot/rosbridge_sim_server.py) with the simulated Baxter behind Baxter's
topics. Every fault stops the motion within 100 ms and is reported."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

pytest.importorskip("roslibpy", reason="roslibpy is a dependency: pip install -e .[dev]")
pytest.importorskip("websockets", reason="websockets is a test dependency")

from rosbridge_sim_server import ROBOT_EPOCH, RosbridgeSimServer  # noqa: E402

from ergoglove.robot import BaxterRobot, IssueCode, MoveState  # noqa: E402
from ergoglove.robot.rosbridge import RosbridgeBaxter, parse_rosbridge_url  # noqa: E402
from ergoglove.robot.screen import colour_rgb  # noqa: E402

HOLD_Q = BaxterRobot().limb.q  # the simulated arm starts holding the box at the hold pose


@pytest.fixture
def server() -> Iterator[RosbridgeSimServer]:
    s = RosbridgeSimServer(left_q=HOLD_Q).start()
    yield s
    s.close()


@pytest.fixture
def robot(server: RosbridgeSimServer) -> Iterator[RosbridgeBaxter]:
    r = RosbridgeBaxter(server.url)
    yield r
    r.close()


def run(robot: RosbridgeBaxter, seconds: float, until: Callable[[], bool] | None = None,
        feed: bool = True) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if feed:
            robot.keepalive(robot.now())
        robot.step(0.01)
        if until is not None and until():
            return


def test_url_parsing() -> None:
    assert parse_rosbridge_url("rosbridge://baxter.local:9090") == ("baxter.local", 9090)
    assert parse_rosbridge_url("rosbridge://10.0.0.2") == ("10.0.0.2", 9090)
    for bad in ("http://x:9090", "rosbridge://", "baxter:9090"):
        with pytest.raises(ValueError):
            parse_rosbridge_url(bad)


def test_no_server_is_a_clear_error() -> None:
    s = RosbridgeSimServer().start()
    url = s.url
    s.close()
    with pytest.raises(ConnectionError, match="rosbridge"):
        from ergoglove.robot.rosbridge import RosbridgeConfig

        RosbridgeBaxter(url, link=RosbridgeConfig(connect_timeout_s=1.0))


def test_robot_time_and_joint_angles_come_from_the_robot(
    server: RosbridgeSimServer, robot: RosbridgeBaxter,
) -> None:
    assert abs(robot.now() - server.robot_time()) < 0.1
    assert robot.now() > ROBOT_EPOCH
    np.testing.assert_allclose(robot.measured_q(), HOLD_Q, atol=1e-9)
    assert robot.not_ready() is None


def test_a_move_streams_joint_commands_and_moves_the_box(
    server: RosbridgeSimServer, robot: RosbridgeBaxter,
) -> None:
    before = robot.workpiece_pose().T_body_box[:3, 3]
    res = robot.move_workpiece([0.0, 0.0, -0.05], stamp=robot.now())
    assert res.accepted, res.reasons
    run(robot, 10.0, until=lambda: not robot.is_moving())
    assert robot.state == MoveState.DONE, robot.faults
    d = robot.workpiece_pose().T_body_box[:3, 3] - before
    np.testing.assert_allclose(d, [0.0, 0.0, -0.05], atol=0.01)
    # streamed at ~100 Hz for the planned duration (not one far target)
    assert server.commands >= 0.5 * 100 * res.planned_duration_s
    assert server.baxter.left.speed_ratio == robot.safety.joint_speed_ratio


def test_head_screen_card_goes_to_xdisplay(
    server: RosbridgeSimServer, robot: RosbridgeBaxter,
) -> None:
    robot.display_score(1)
    robot.display_score(1)  # unchanged: not sent again
    deadline = time.monotonic() + 5.0
    while not server.images and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.1)
    assert len(server.images) == 1
    img = server.images[0]
    assert (img["width"], img["height"], img["encoding"]) == (1024, 600, "bgr8")
    px = np.frombuffer(img["bytes"], np.uint8).reshape(600, 1024, 3)[10, 10]
    assert tuple(int(c) for c in px[::-1]) == colour_rgb(1)


def test_enable_through_the_robots_topic(
    server: RosbridgeSimServer, robot: RosbridgeBaxter,
) -> None:
    server.disable()
    run(robot, 0.3, feed=False)
    assert robot.not_ready() == "robot disabled"
    res = robot.move_workpiece([0.0, 0.0, -0.02], stamp=robot.now())
    assert not res.accepted and res.has(IssueCode.ROBOT_NOT_READY)
    robot.enable()
    assert server.enabled
    run(robot, 0.1, feed=False)
    assert robot.move_workpiece([0.0, 0.0, -0.02], stamp=robot.now()).accepted


def _arm_still_after(server: RosbridgeSimServer, t: float) -> float:
    """Largest joint change between simulator ticks after monotonic time ``t``."""
    hist = [(tm, q) for tm, q, _ in list(server.history) if tm >= t]
    steps = [float(np.max(np.abs(b[1] - a[1])))
             for a, b in zip(hist, hist[1:], strict=False)]
    return max(steps, default=0.0)


@pytest.mark.parametrize("fault", ["disable", "estop", "silence_joint_states",
                                   "drop_connections"])
def test_a_fault_stops_the_motion_within_100_ms_and_is_reported(
    server: RosbridgeSimServer, robot: RosbridgeBaxter, fault: str,
) -> None:
    assert robot.move_workpiece([0.0, 0.0, -0.15], stamp=robot.now()).accepted
    run(robot, 0.4)
    assert robot.is_moving(), robot.faults
    t_fault = time.monotonic()
    getattr(server, fault)()
    reported = None
    end = t_fault + 0.6
    while time.monotonic() < end:
        robot.keepalive(robot.now())
        robot.step(0.01)
        if reported is None and robot.faults:
            reported = time.monotonic()
    assert reported is not None, f"{fault} was not reported"
    assert reported - t_fault <= 0.1, f"reported after {reported - t_fault:.3f} s"
    assert [f.code for f in robot.faults] == [IssueCode.ROBOT_FAULT]
    assert robot.state == MoveState.STOPPED and not robot.is_moving()
    # the arm itself: no motion from 100 ms after the fault on
    assert _arm_still_after(server, t_fault + 0.1) < 1e-9
    res = robot.move_workpiece([0.0, 0.0, -0.02], stamp=robot.now())
    assert not res.accepted and res.has(IssueCode.ROBOT_NOT_READY), res.reasons


def test_the_watchdog_stops_a_move_when_the_pipeline_goes_silent(
    server: RosbridgeSimServer, robot: RosbridgeBaxter,
) -> None:
    assert robot.move_workpiece([0.0, 0.0, -0.15], stamp=robot.now()).accepted
    t0 = time.monotonic()
    run(robot, 1.0, until=lambda: not robot.is_moving(), feed=False)
    assert time.monotonic() - t0 <= robot.safety.watchdog_s + 0.1
    assert [f.code for f in robot.faults] == [IssueCode.WATCHDOG]
