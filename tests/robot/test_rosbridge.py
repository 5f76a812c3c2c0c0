"""RosbridgeBaxter over a real WebSocket with the real roslibpy client, against a rosbridge
v2 server (tests/robot/rosbridge_sim_server.py) with the simulated Baxter behind Baxter's
topics. Every fault stops the motion within 100 ms and is reported."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

pytest.importorskip("roslibpy", reason="roslibpy is a dependency: pip install -e .[dev]")
pytest.importorskip("websockets", reason="websockets is a test dependency")

from rosbridge_sim_server import (  # noqa: E402
    ROBOT_EPOCH,
    RosbridgeSimProcess,
    RosbridgeSimServer,
)

from ergoglove.robot import BaxterRobot, IssueCode, MoveState  # noqa: E402
from ergoglove.robot.rosbridge import RosbridgeBaxter, parse_rosbridge_url  # noqa: E402
from ergoglove.robot.safety import COLLABORATIVE_SPEED_MPS  # noqa: E402
from ergoglove.robot.screen import colour_rgb  # noqa: E402

HOLD_Q = BaxterRobot().limb.q  # the simulated arm starts holding the box at the hold pose


@pytest.fixture(scope="module")
def robot_process() -> Iterator[RosbridgeSimProcess]:
    s = RosbridgeSimProcess(HOLD_Q)
    yield s
    s.close()


@pytest.fixture
def server(robot_process: RosbridgeSimProcess) -> RosbridgeSimProcess:
    robot_process.reset()  # a fresh robot for every test: enabled, at the hold pose
    return robot_process


@pytest.fixture
def robot(server: RosbridgeSimProcess) -> Iterator[RosbridgeBaxter]:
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
    server: RosbridgeSimProcess, robot: RosbridgeBaxter,
) -> None:
    assert abs(robot.now() - server.snapshot()["robot_time"]) < 0.1
    assert robot.now() > ROBOT_EPOCH
    np.testing.assert_allclose(robot.measured_q(), HOLD_Q, atol=1e-9)
    assert robot.not_ready() is None


def test_a_move_streams_joint_commands_and_moves_the_box(
    server: RosbridgeSimProcess, robot: RosbridgeBaxter,
) -> None:
    before = robot.workpiece_pose().T_body_box[:3, 3]
    res = robot.move_workpiece([0.0, 0.0, -0.05], stamp=robot.now())
    assert res.accepted, res.reasons
    run(robot, 10.0, until=lambda: not robot.is_moving())
    assert robot.state == MoveState.DONE, robot.faults
    d = robot.workpiece_pose().T_body_box[:3, 3] - before
    np.testing.assert_allclose(d, [0.0, 0.0, -0.05], atol=0.01)
    # streamed at ~100 Hz for the planned duration (not one far target)
    snap = server.snapshot()
    assert snap["commands"] >= 0.5 * 100 * res.planned_duration_s
    # the robot's own limiter was set to this move's peak pace, never above the config
    assert 0.0 < snap["left_speed_ratio"] <= robot.safety.joint_speed_ratio


def test_the_control_loop_ticks_at_its_own_period_however_it_is_stepped(
    server: RosbridgeSimProcess, robot: RosbridgeBaxter,
) -> None:
    """A caller that steps the robot once per event (the demo's loop: many short steps)
    gets the robot's 100 Hz command stream, not a command per step."""
    assert robot.move_workpiece([0.0, 0.0, -0.15], stamp=robot.now()).accepted
    c0 = server.snapshot()["commands"]
    t0 = time.monotonic()
    steps = 0
    while time.monotonic() - t0 < 0.3:
        robot.keepalive(robot.now())
        robot.step(0.001)
        steps += 1
    elapsed = time.monotonic() - t0
    assert robot.is_moving(), robot.faults
    robot.stop()
    time.sleep(0.1)  # the last commands reach the robot
    sent = server.snapshot()["commands"] - c0
    # at most one command per control period (+ the start and the stop's hold)
    assert sent <= elapsed * robot.link.command_rate_hz + 3, (sent, steps, elapsed)


def test_head_screen_card_goes_to_xdisplay(
    server: RosbridgeSimProcess, robot: RosbridgeBaxter,
) -> None:
    robot.display_score(1)
    robot.display_score(1)  # unchanged: not sent again
    deadline = time.monotonic() + 5.0
    while not server.snapshot()["images"] and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.1)
    images = server.snapshot()["images"]
    assert len(images) == 1
    img = images[0]
    assert (img["width"], img["height"], img["encoding"]) == (1024, 600, "bgr8")
    px = np.frombuffer(img["bytes"], np.uint8).reshape(600, 1024, 3)[10, 10]
    assert tuple(int(c) for c in px[::-1]) == colour_rgb(1)


def test_close_ends_the_head_screen_thread_even_while_it_draws_ahead(
    server: RosbridgeSimProcess,
) -> None:
    # Left running into the interpreter's exit, the xdisplay thread drawing a card ahead
    # (matplotlib's FreeType reading its font through a Python callback) was told to exit
    # inside that C++ call: SIGSEGV at a monitor's exit in CI.  close() must end it.
    r = RosbridgeBaxter(server.url)
    drawing = threading.Event()
    card = r._card

    def slow_card(key: Any) -> Any:
        drawing.set()
        time.sleep(0.3)  # a card being drawn when close() comes
        return card(key)

    r._card = slow_card  # type: ignore[method-assign]
    try:
        r.display_score(2)
        assert drawing.wait(5.0)
        th = r._card_thread
        assert th is not None and th.is_alive()
    finally:
        r.close()
    assert not th.is_alive()  # ended before close() returned, not left to the exit
    assert th.name == "xdisplay"


def test_enable_through_the_robots_topic(
    server: RosbridgeSimProcess, robot: RosbridgeBaxter,
) -> None:
    server.disable()
    run(robot, 0.3, feed=False)
    assert robot.not_ready() == "robot disabled"
    res = robot.move_workpiece([0.0, 0.0, -0.02], stamp=robot.now())
    assert not res.accepted and res.has(IssueCode.ROBOT_NOT_READY)
    robot.enable()
    assert server.snapshot()["enabled"]
    run(robot, 0.1, feed=False)
    assert robot.move_workpiece([0.0, 0.0, -0.02], stamp=robot.now()).accepted


def _max_gap(times: list[float]) -> float:
    return max((b - a for a, b in zip(times, times[1:], strict=False)), default=0.0)


def _gaps(server: RosbridgeSimProcess, robot: RosbridgeBaxter) -> str:
    """The longest pause between joint_states, as the robot published them and as the
    adapter received them: the fault tests' timing depends on both staying under 60 ms."""
    snap = server.snapshot()
    sent = _max_gap(snap["published"])
    got = robot.joint_state_max_gap_s()
    rt = "real-time" if snap["realtime"] else "normal priority"
    text = (f"joint_states max gap: published {sent * 1e3:.1f} ms ({rt}), "
            f"received {got * 1e3:.1f} ms")
    print(text)
    return f"({text})"


def _arm_still_after(server: RosbridgeSimProcess, t: float) -> float:
    """Largest joint change between simulator ticks after monotonic time ``t``."""
    hist = [(tm, q) for tm, q, _ in server.snapshot()["history"] if tm >= t]
    steps = [float(np.max(np.abs(b[1] - a[1])))
             for a, b in zip(hist, hist[1:], strict=False)]
    return max(steps, default=0.0)


@pytest.mark.parametrize("fault", ["disable", "estop", "silence_joint_states",
                                   "drop_connections"])
def test_a_fault_stops_the_motion_within_100_ms_and_is_reported(
    server: RosbridgeSimProcess, robot: RosbridgeBaxter, fault: str,
) -> None:
    res = robot.move_workpiece([0.0, 0.0, -0.15], stamp=robot.now())
    assert res.accepted, (res.reasons, _gaps(server, robot))
    run(robot, 0.4)
    assert robot.is_moving(), (robot.faults, _gaps(server, robot))
    t_fault = time.monotonic()
    getattr(server, fault)()
    reported = None
    end = t_fault + 0.6
    while time.monotonic() < end:
        robot.keepalive(robot.now())
        robot.step(0.01)
        if reported is None and robot.faults:
            reported = time.monotonic()
    gaps = _gaps(server, robot)
    assert reported is not None, f"{fault} was not reported {gaps}"
    assert reported - t_fault <= 0.1, f"reported after {reported - t_fault:.3f} s {gaps}"
    assert [f.code for f in robot.faults] == [IssueCode.ROBOT_FAULT], (robot.faults, gaps)
    assert robot.state == MoveState.STOPPED and not robot.is_moving()
    # the arm itself: no motion from 100 ms after the fault on
    assert _arm_still_after(server, t_fault + 0.1) < 1e-9
    res = robot.move_workpiece([0.0, 0.0, -0.02], stamp=robot.now())
    assert not res.accepted and res.has(IssueCode.ROBOT_NOT_READY), res.reasons


def test_a_stalled_receiver_is_not_mistaken_for_a_silent_robot(
    server: RosbridgeSimProcess, robot: RosbridgeBaxter,
) -> None:
    """roslibpy's event loop blocked for 150 ms (this process descheduled, the GIL held):
    joint_states kept coming and wait in the socket. Silence is judged only up to what the
    receiver has verifiably read, so this is no robot fault; the backlog then arrives."""
    assert robot.move_workpiece([0.0, 0.0, -0.15], stamp=robot.now()).accepted
    run(robot, 0.1)
    robot.ros.call_later(0.0, lambda: time.sleep(0.15))  # runs on roslibpy's event loop
    run(robot, 0.3)
    gaps = f"(joint_states max gap received {robot.joint_state_max_gap_s() * 1e3:.1f} ms)"
    assert robot.joint_state_max_gap_s() >= 0.1, gaps  # the stall happened
    assert robot.faults == () and robot.is_moving(), (robot.faults, gaps)


def test_the_watchdog_stops_a_move_when_the_pipeline_goes_silent(
    server: RosbridgeSimProcess, robot: RosbridgeBaxter,
) -> None:
    assert robot.move_workpiece([0.0, 0.0, -0.15], stamp=robot.now()).accepted
    t0 = time.monotonic()
    run(robot, 1.0, until=lambda: not robot.is_moving(), feed=False)
    elapsed = time.monotonic() - t0
    gaps = _gaps(server, robot)
    assert elapsed <= robot.safety.watchdog_s + 0.1, (elapsed, gaps)
    assert [f.code for f in robot.faults] == [IssueCode.WATCHDOG], (robot.faults, gaps)


def test_random_command_sequences_respect_every_bound_on_the_real_robot_path(
    robot_process: RosbridgeSimProcess,
) -> None:
    """The property of test_safety_property.py, for the rosbridge robot: measured on the
    simulated arm behind rosbridge (what the robot did), not on the adapter's plan.

    The arm's motion carries the link's delivery jitter (two commands landing in one servo
    tick), which only the robot's own joint limiter bounds (set per move to the plan's
    peak pace): on the arm's path the workspace and the per-command displacement bound
    hold, and no point or link exceeds the collaborative 0.25 m/s over any 100 ms
    (single 10 ms samples can: see docs/robot.md, "Open")."""
    # Seeded random sequences rather than hypothesis: each example takes seconds of real
    # time, and the WebSocket client draws from the random module, which hypothesis flags.
    rng = np.random.default_rng(17)

    def sequence() -> list:
        out = []
        for _ in range(int(rng.integers(1, 4))):
            r = None if rng.random() < 0.4 else list(rng.uniform(-0.7, 0.7, 3))
            p = None if rng.random() < 0.5 else list(rng.uniform(-2.5, 2.5, 3))
            out.append((list(rng.uniform(-0.3, 0.3, 3)), r, p, float(rng.uniform(0.05, 0.6))))
        return out

    def check(cmds: list) -> None:
        robot_process.reset()
        robot = RosbridgeBaxter(robot_process.url)
        try:
            starts = []
            for t, r, p, seconds in cmds:
                starts.append((time.monotonic(), len(robot_process.snapshot()["history"])))
                robot.move_workpiece(t, r, pivot_body=p, stamp=robot.now())
                run(robot, seconds)
            robot.stop()
            run(robot, 0.05)
            hist = robot_process.snapshot()["history"]
        finally:
            robot.close()
        cfg, kin, wp = robot.safety, robot.kinematics, robot.workpiece
        frames = [kin.joint_frames(q) for _, q, _ in hist]
        pts = [wp.points(f[-1]) for f in frames]
        links = [np.array([f[:3, 3] for f in fr]) for fr in frames]
        vp = vl = 0.0
        w = 10  # 100 ms of simulator ticks
        for i in range(1, len(hist)):
            j = max(0, i - w)
            dt = hist[i][0] - hist[j][0]
            vp = max(vp, float(np.max(np.linalg.norm(pts[i] - pts[j], axis=1))) / dt)
            vl = max(vl, float(np.max(np.linalg.norm(links[i] - links[j], axis=1))) / dt)
            assert np.all(pts[i] >= cfg.workspace_lo - 1e-3)
            assert np.all(pts[i] <= cfg.workspace_hi + 1e-3)
        bounds = [k for _, k in starts] + [len(hist)]
        for a, b in zip(bounds, bounds[1:], strict=False):
            if b > a:
                d = max(float(np.max(np.linalg.norm(pts[i] - pts[a], axis=1)))
                        for i in range(a, b))
                assert d <= cfg.max_translation_m + 2e-3
        assert vp <= COLLABORATIVE_SPEED_MPS and vl <= COLLABORATIVE_SPEED_MPS, (vp, vl)

    for _ in range(3):
        cmds = sequence()
        try:
            check(cmds)
        except AssertionError as e:
            raise AssertionError(f"{e} for the command sequence {cmds}") from e


def test_make_robot_from_the_command_line_spec(server: RosbridgeSimProcess) -> None:
    from ergoglove.robot.factory import make_robot

    assert isinstance(make_robot("baxter-sim"), BaxterRobot)
    real = make_robot(server.url)
    try:
        assert isinstance(real, RosbridgeBaxter) and real.not_ready() is None
    finally:
        real.close()  # type: ignore[attr-defined]
    for bad in ("baxter", "rosbridge://", "http://host:9090", ""):
        with pytest.raises(ValueError, match="robot|rosbridge"):
            make_robot(bad)
