"""The closed loop with a robot on its own clock (a real Baxter): loop time starts at 0
whatever the robot's clock says, stamps go back to the robot's clock, and a late loop
still lets the robot's control loop run - one short step per event, never a negative
one - while the simulated Baxter is stepped on the loop's clock only when it is needed."""

from __future__ import annotations

import dataclasses

import pytest

from ergoglove.experiment import SessionSpec, StudyConfig, build_session
from ergoglove.loop import FREE_RUNNING_SLICE_S, ClosedLoop

EPOCH = 1_700_000_000.0


class FreeRunningClock:
    """Only what ``_step_robot_to`` and the clock use: a clock that runs by itself
    (``lag`` s pass during each call, as on a busy host) and a log of steps."""

    free_running = True

    def __init__(self) -> None:
        self.time = EPOCH
        self.steps: list[float] = []
        self.stamps: list[float] = []

    def now(self) -> float:
        self.time += 1e-4  # the clock moves on between any two reads
        return self.time

    def step(self, dt: float) -> None:
        assert dt > 0.0, dt
        self.steps.append(dt)
        self.time += dt

    def is_moving(self) -> bool:
        return False

    def keepalive(self, stamp: float) -> None:
        self.stamps.append(stamp)


@pytest.fixture(scope="module")
def sensors():  # type: ignore[no-untyped-def]
    sim = build_session(SessionSpec(0, 0, "robot_assisted", 0, 1.75, "male"),  # type: ignore[arg-type]
                        StudyConfig(participants=1, trials=1, seed=3))
    return sim


def test_loop_time_starts_at_zero_on_a_robot_clock(sensors) -> None:  # type: ignore[no-untyped-def]
    robot = FreeRunningClock()
    loop = ClosedLoop(robot, sensors.sensors, sensors.config)  # type: ignore[arg-type]
    assert 0.0 <= loop.t < 0.01
    loop._step_robot_to(0.5)  # blocks (here: steps) until the robot's clock is there
    assert 0.5 <= loop.t < 0.51 and robot.steps and all(s > 0 for s in robot.steps)


def test_a_late_loop_still_gives_a_free_running_robot_its_ticks(sensors) -> None:  # type: ignore[no-untyped-def]
    robot = FreeRunningClock()
    loop = ClosedLoop(robot, sensors.sensors, sensors.config)  # type: ignore[arg-type]
    robot.time += 1.0  # the loop fell 1 s behind its events
    for te in (0.1, 0.2, 0.3):
        robot.steps.clear()
        loop._step_robot_to(te)
        assert robot.steps == [pytest.approx(FREE_RUNNING_SLICE_S, abs=2e-4)]


def test_the_simulated_robot_is_stepped_on_the_loops_clock(sensors) -> None:  # type: ignore[no-untyped-def]
    sim = sensors.robot
    assert not sim.free_running
    loop = ClosedLoop(sim, sensors.sensors, dataclasses.replace(sensors.config))
    t = loop.t
    loop._step_robot_to(t)  # an event at the loop's time: no step at all
    assert loop.t == t and loop.ticks == 0
    loop._step_robot_to(t + 0.05)  # holding: the loop's clock moves, the robot is not stepped
    assert loop.t == pytest.approx(t + 0.05, abs=1e-12) and loop.ticks == 0
    loop._sync_robot()  # ... until it is needed: then one exact step brings it level
    assert sim.now() == pytest.approx(t + 0.05, abs=1e-12) and loop.ticks == 1


@pytest.mark.parametrize("spec", ["baxter", "http://x:9090", "rosbridge://", "ws://h:x"])
def test_demo_refuses_a_bad_robot_spec_in_one_line(spec: str) -> None:
    from ergoglove.demo import DemoError, DemoOptions

    with pytest.raises(DemoError, match=r"^--robot must be baxter-sim \| rosbridge://"):
        DemoOptions(robot=spec)
    assert DemoOptions(robot="rosbridge://baxter.local:9090").robot.endswith(":9090")
