"""``RobotLink``: a robot attached to a live session (``ergoglove monitor --robot SPEC``).

The session's steps come in on the session's clock (``time.monotonic()`` for a live glove);
the robot judges every stamp on its own clock (``now()``: the simulated Baxter's integrated
time, or a real Baxter's ROS time, ~1.7e9 s since 1970). The two are never mixed: at
connection the link learns one fixed offset, ``robot.now() - clock()``, and converts at
this boundary only - session data times to robot stamps for ``move_workpiece`` and
``keepalive``, so the robot's data-age checks and watchdog compare robot time with robot
time. A fixed offset is exact for the simulated robot (stepped by the wall clock that
measured it) and, for a real robot, off only by the two clocks' drift (tens of ppm: a few
ms in a working hour, well inside ``max_data_age_s``).

A decision becomes a robot move the way the demo's loop makes one (``loop.ClosedLoop``):
the response's translation and rotation (axis x degrees) in the body frame, stamped with
the data time of the frame it came from, the command and the robot's answer recorded in
the session, and the session told when the robot finished or gave up (refused, stopped,
watchdog, a robot fault), so the assistant issues nothing new meanwhile. Valid frames feed
the robot's own data watchdog and its head-screen card.

Everything that touches the robot runs in one thread (``robot-link``), which also runs the
robot's control loop (``step``) paced to the wall clock; the session's thread only queues.
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .interface import MoveState, RobotInterface

__all__ = ["RobotClockOffset", "RobotLink"]

CONTROL_PERIOD_S = 0.01  # the demo loop's dt_s: one control step of the robot
MAX_STEP_S = 0.05  # a longer pause of this thread is stepped in pieces (the loop's bound)
MIN_STEP_S = 1e-3  # at least one control tick per pass (a real robot's command stream)
CARD_PERIOD_S = 0.25  # the head-screen card is re-drawn at most this often (~40 ms each)


class RobotClockOffset:
    """Session time <-> robot time, by one offset learnt at connection."""

    def __init__(self, robot: RobotInterface, clock: Callable[[], float]) -> None:
        self.offset = float(robot.now()) - float(clock())

    def to_robot(self, t_session: float) -> float:
        return float(t_session) + self.offset

    def to_session(self, t_robot: float) -> float:
        return float(t_robot) - self.offset


class RobotLink:
    """Drive ``robot`` from a session's steps; ``session`` gets ``robot_command`` and
    ``robot_done`` (a ``recording.Session``). Call :meth:`start`, pass :meth:`on_step` to
    the session, and :meth:`close` at the end."""

    def __init__(self, robot: RobotInterface, session: Any, *,
                 clock: Callable[[], float] = time.monotonic, threshold: int = 2,
                 show_score: bool = True,
                 on_status: Callable[[str], None] | None = None) -> None:
        self.robot = robot
        self.session = session
        self.clock = clock
        self.threshold = threshold
        self.show_score = show_score
        self.on_status = on_status
        self.time = RobotClockOffset(robot, clock)
        self.commands = 0
        self.accepted = 0
        self.done = 0
        self.cancelled = 0
        self.error: BaseException | None = None
        self._executing: int | None = None
        self._faults_seen = 0
        self._shown: object = ()
        self._want: int | None = None
        self._shown_t = -math.inf
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="robot-link", daemon=True)

    # ---- the session's side (its thread: queue only) ---------------------------------------

    def on_step(self, step: Any) -> None:
        self._queue.put(step)

    def start(self) -> RobotLink:
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the robot's motion and the thread, then close the robot if it can be."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        try:
            self.robot.stop()
        finally:
            close = getattr(self.robot, "close", None)
            if close is not None:
                close()

    def summary(self) -> str:
        faults = [i.message for i in self.robot.faults]
        text = (f"robot: {self.commands} commands, {self.accepted} accepted, "
                f"{self.done} done, {self.cancelled} cancelled, {len(faults)} faults")
        return text + (f" (last: {faults[-1]})" if faults else "")

    # ---- the robot's thread -------------------------------------------------------------------

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                t0 = self.clock()
                self._advance()  # drains the queue once the robot's clock is at now
                self._check_done()
                self._card()
                self._status()
                left = CONTROL_PERIOD_S - (self.clock() - t0)
                if left > 0:
                    time.sleep(left)
        except Exception as e:  # reported by the caller; the robot is stopped in close()
            self._stop.set()
            with contextlib.suppress(Exception):
                self.robot.stop()
            if self.on_status is not None:
                self.on_status(f"robot link failed: {e}")
            self.error = e

    def _advance(self) -> None:
        """Bring the robot's clock to the wall clock's now. The simulated Baxter's clock
        moves only by ``step``; a real robot's runs by itself while its ``step`` blocks,
        so it is the robot's clock, not this thread's pace, that says how much is left
        (a slow pass of this loop never makes the next one block longer)."""
        target = self.time.to_robot(self.clock())
        while True:
            dt = min(max(target - self.robot.now(), MIN_STEP_S), MAX_STEP_S)
            self.robot.step(dt)
            self._drain()  # the watchdog's data between pieces of a long catch-up
            if self.robot.now() >= target - 1e-9:
                return

    def _drain(self) -> None:
        while True:
            try:
                step = self._queue.get_nowait()
            except queue.Empty:
                return
            frame = step.frame
            if frame.valid:
                with contextlib.suppress(ValueError):  # a stamp ahead feeds nothing
                    self.robot.keepalive(self.time.to_robot(step.t))
            self._want = frame.arm_score if frame.valid else None
            if step.decision is not None:
                self._command(step.decision)

    def _command(self, d: Any) -> None:
        r = d.response
        tr = np.zeros(3) if r.translation_m is None else np.asarray(r.translation_m, float)
        rot = None
        if r.rotation_axis is not None and r.rotation_deg is not None:
            rot = np.asarray(r.rotation_axis, float) * math.radians(r.rotation_deg)
        if self._executing is not None:  # the assistant moved on: the old one is over
            self._report(self._executing, cancel=True)
        stamp = self.time.to_robot(d.t)
        res = self.robot.move_workpiece(tr, rot, stamp=stamp)
        self.commands += 1
        self.session.robot_command(self.clock(), d.id, command={
            "translation_body": tr, "rotation_body": rot, "pivot_body": None,
            "stamp": d.t, "robot_stamp": stamp}, result=res)
        if not res.accepted:
            self._report(d.id, cancel=True)
            return
        self.accepted += 1
        if self.robot.is_moving():
            self._executing = d.id
        else:
            self._report(d.id, cancel=False)  # nothing to move: done at once

    def _card(self) -> None:
        """The score on the robot's head screen, as the demo shows it, rate-limited."""
        if not self.show_score or self._want == self._shown:
            return
        now = self.clock()
        if now - self._shown_t >= CARD_PERIOD_S:
            self._shown, self._shown_t = self._want, now
            self.robot.display_score(self._want, threshold=self.threshold)

    def _check_done(self) -> None:
        if self._executing is None or self.robot.is_moving():
            return
        self._report(self._executing, cancel=self.robot.state != MoveState.DONE)

    def _report(self, decision_id: int, *, cancel: bool) -> None:
        self._executing = None
        if cancel:
            self.cancelled += 1
        else:
            self.done += 1
        with contextlib.suppress(ValueError):  # the assistant no longer waits (reset)
            self.session.robot_done(self.clock(), decision_id, cancel=cancel)

    def _status(self) -> None:
        if self.on_status is None:
            return
        faults = self.robot.faults
        if len(faults) > self._faults_seen:
            self._faults_seen = len(faults)
            self.on_status(f"stopped: {faults[-1].message}")
        elif self.robot.is_moving():
            self.on_status("moving the box")
        elif not faults or self.robot.state == MoveState.DONE:
            self.on_status("holding")
