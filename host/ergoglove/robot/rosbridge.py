"""``RosbridgeBaxter``: a real Baxter behind ``RobotInterface``, over rosbridge (roslibpy).

Baxter's own software is ROS 1 (Python 2); the host needs no ROS install: ``rosbridge_server``
runs on the robot (or its ROS master) and speaks JSON over a WebSocket (rosbridge v2
protocol); roslibpy is the client. Topics, as baxter_interface uses them
(RethinkRobotics/baxter_interface: limb.py, robot_enable.py):

- ``/robot/joint_states`` (sensor_msgs/JointState, ~100 Hz): the measured joint angles; its
  header stamps are the robot's clock (``now()`` is the newest stamp plus the local time
  since it arrived, so the whole pipeline runs on the robot's time);
- ``/robot/state`` (baxter_core_msgs/AssemblyState): enabled, stopped, error, e-stop;
- ``/robot/set_super_enable`` (std_msgs/Bool): enable / disable, as ``RobotEnable`` does;
- ``/robot/limb/<side>/joint_command`` (baxter_core_msgs/JointCommand, POSITION_MODE = 1):
  streamed at ``command_rate_hz`` (100) while a move runs, each command the planned
  trajectory at that instant, so the arm never has more than one control period of motion
  in hand. The robot holds when no command comes for its command timeout (0.2 s): that is
  the hardware dead-man if this process hangs;
- ``/robot/limb/<side>/set_speed_ratio`` (std_msgs/Float64): at each move, the move's peak
  joint pace (at most ``joint_speed_ratio``), so the robot's own limiter keeps the arm at
  the planned pace even when commands arrive bunched;
- ``/robot/xdisplay`` (sensor_msgs/Image, bgr8 1024x600): the head-screen card, sent when it
  changes.

IK and planning run on the host with the exact FK (``HoldingArmRobot``). Faults stop the
move at the next control tick (10 ms) and are reported in ``faults``: the link dropped,
the robot disabled or e-stopped, ``/robot/joint_states`` silent for
``joint_state_timeout_s``; while any holds, commands are refused (``robot_not_ready``).
A fault never resumes a move by itself.
"""

from __future__ import annotations

import base64
import math
import threading
import time
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlparse

import numpy as np
import numpy.typing as npt

from .arm_robot import HoldingArmRobot
from .baxter_kinematics import NEUTRAL_POSE, ArmKinematics
from .baxter_robot import BaxterConfig
from .interface import check_dt
from .planner import TIMING_SLACK, JointTrajectory
from .safety import IssueCode, SafetyIssue
from .screen import DEFAULT_TRIGGER_SCORE, render_score_card
from .transforms import FloatArray
from .workpiece import study_box

__all__ = ["POSITION_MODE", "RosbridgeBaxter", "RosbridgeConfig", "parse_rosbridge_url"]

POSITION_MODE = 1  # baxter_core_msgs/JointCommand
_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
# The receiver's own pulse, run on roslibpy's event loop: silence on /robot/joint_states is
# only counted while that loop is verifiably reading the link (see _heartbeat).
HEARTBEAT_S = 0.005
# The event loop itself not running for this long is a fault of its own (visible < 1 s).
EVENT_LOOP_STALL_S = 0.5
# The head-screen card (a 2.4 MB message, ~40 ms to draw) is sent at most this often,
# from a thread of its own; a caller that shows every frame's score would otherwise
# spend its time drawing.
CARD_PERIOD_S = 0.25
# close() waits this long for the xdisplay thread to finish a card it is drawing
CARD_JOIN_S = 5.0


def stop_event_loop(timeout_s: float = 2.0) -> bool:
    """At the end of a process: stop roslibpy's event loop (Twisted's reactor, on a
    daemon thread of its own) and wait up to ``timeout_s`` for it to end, so that no
    thread is inside Twisted while the interpreter finalises (a daemon thread in the
    middle of a C call at that point is told to exit there: the head-screen thread's
    SIGSEGV, see :meth:`RosbridgeBaxter.close`).  The reactor cannot be started again in
    the same process, so only a process's entry point calls this (cli.main run as a
    program).  True when no reactor runs any more (or none was started)."""
    import sys

    mod = sys.modules.get("twisted.internet.reactor")
    if mod is None or not getattr(mod, "running", False):
        return True
    reactor: Any = mod
    reactor.callFromThread(reactor.stop)
    ends = [t for t in threading.enumerate()
            if t is not threading.current_thread() and t.daemon
            and getattr(t, "_target", None) == reactor.run]
    deadline = time.monotonic() + timeout_s
    for t in ends:
        t.join(max(0.0, deadline - time.monotonic()))
    while reactor.running and time.monotonic() < deadline:
        time.sleep(0.01)
    return not reactor.running and not any(t.is_alive() for t in ends)


def parse_rosbridge_url(url: str) -> tuple[str, int]:
    """``rosbridge://HOST:PORT`` (or ``ws://``) -> (host, port); port 9090 by default."""
    u = urlparse(url)
    if u.scheme not in ("rosbridge", "ws") or not u.hostname:
        raise ValueError(f"not a rosbridge URL (rosbridge://HOST:9090): {url!r}")
    try:
        port = u.port if u.port is not None else 9090
    except ValueError as e:
        raise ValueError(f"bad port in {url!r}") from e
    return u.hostname, port


@dataclass(frozen=True)
class RosbridgeConfig:
    """Link settings. The robot-side settings (frames, safety, arm, workpiece, tool offset)
    are a ``BaxterConfig``; its ``hold_pose`` is not used: the arm is where it is."""

    connect_timeout_s: float = 5.0
    command_rate_hz: float = 100.0
    # Baxter publishes at 100 Hz: 6 periods missed is silence; with the receiver's
    # heartbeat (<= 2 beats, 10 ms, behind) and one control tick a silent topic stops the
    # move within 100 ms
    joint_state_timeout_s: float = 0.06
    enable_timeout_s: float = 2.0  # RobotEnable waits 2 s to enable (5 s to disable)
    settle_tolerance_rad: float = 0.01  # a real servo settles to about JOINT_ANGLE_TOLERANCE


@dataclass(frozen=True)
class _MeasuredArm:
    q: FloatArray  # rad, s0..w2, from /robot/joint_states


class RosbridgeBaxter(HoldingArmRobot):
    """A Baxter reached through rosbridge at ``url`` (``rosbridge://HOST:9090``)."""

    free_running = True  # the robot's clock runs by itself

    def __init__(self, url: str, config: BaxterConfig | None = None,
                 link: RosbridgeConfig | None = None) -> None:
        import roslibpy  # here, so the simulated robot never needs it

        self._roslibpy = roslibpy
        cfg = config if config is not None else BaxterConfig()
        self.config = cfg
        self.link = link if link is not None else RosbridgeConfig()
        if cfg.holding_arm not in ("left", "right"):
            raise ValueError(f"holding_arm must be 'left' or 'right', not {cfg.holding_arm!r}")
        host, port = parse_rosbridge_url(url)
        self.url = url
        self.side = cfg.holding_arm
        kin = ArmKinematics(cfg.holding_arm, cfg.tool_offset_z)
        self._lock = threading.Lock()
        self._q: FloatArray | None = None
        self._q_idle: FloatArray = NEUTRAL_POSE.copy()  # the other arm, as last measured
        self._stamp = -math.inf  # newest joint_states stamp (robot clock)
        self._now = -math.inf  # the last robot time handed out
        self._arrival = -math.inf  # time.monotonic() when it arrived
        self._max_gap = 0.0  # longest wait between two joint_states (s), for diagnosis
        # time.monotonic() of the last two heartbeats on roslibpy's event loop
        self._pulse = -math.inf
        self._listened = -math.inf  # the loop has read everything the link held by then
        self._assembly: dict[str, Any] | None = None
        self._link_up = False
        self._shown: tuple[object, ...] | None = None  # the card on the screen
        self._card_wanted = threading.Event()
        self._card_thread: threading.Thread | None = None
        self._card_data: dict[object, tuple[int, int, str]] = {}  # bgr8 cards sent so far
        self._last_tick: float | None = None
        self._next_tick = -math.inf  # time.monotonic() of the next control tick
        self._unready: str | None = None

        self.ros = roslibpy.Ros(host=host, port=port)
        self.ros.on("close", self._on_close)
        self.ros.on("ready", self._on_ready)
        try:
            self.ros.run(timeout=self.link.connect_timeout_s)
        except Exception as e:  # roslibpy raises its own timeout type
            raise ConnectionError(f"no rosbridge at {url}: {e}") from e
        self._link_up = True
        T = roslibpy.Topic
        self._joint_states = T(self.ros, "/robot/joint_states", "sensor_msgs/JointState",
                               queue_length=1)
        self._state_topic = T(self.ros, "/robot/state", "baxter_core_msgs/AssemblyState",
                              queue_length=1)
        ns = f"/robot/limb/{self.side}/"
        self._cmd = T(self.ros, ns + "joint_command", "baxter_core_msgs/JointCommand",
                      queue_size=1)
        self._speed = T(self.ros, ns + "set_speed_ratio", "std_msgs/Float64", latch=True)
        self._enable = T(self.ros, "/robot/set_super_enable", "std_msgs/Bool")
        self._xdisplay = T(self.ros, "/robot/xdisplay", "sensor_msgs/Image", latch=True)
        for topic in (self._cmd, self._speed, self._enable, self._xdisplay):
            topic.advertise()
        self._joint_states.subscribe(self._on_joint_states)
        self._state_topic.subscribe(self._on_state)
        with self._lock:
            self._pulse = time.monotonic()
        self.ros.call_later(0.0, self._heartbeat)
        deadline = time.monotonic() + self.link.connect_timeout_s
        while self._q is None or self._assembly is None:
            if time.monotonic() > deadline:
                self.close()
                missing = "/robot/joint_states" if self._q is None else "/robot/state"
                raise ConnectionError(f"{url}: nothing on {missing} within "
                                      f"{self.link.connect_timeout_s:.1f} s")
            time.sleep(0.005)
        q0 = self.measured_q()
        workpiece = cfg.workpiece if cfg.workpiece is not None else study_box(kin.fk(q0))
        super().__init__(cfg.T_base_body, cfg.safety, kin, workpiece,
                         (cfg.ik_tol_position, cfg.ik_tol_orientation))
        self._check_in_workspace()
        self._speed.publish(roslibpy.Message({"data": float(cfg.safety.joint_speed_ratio)}))

    # ---- callbacks (roslibpy's reactor thread) ----------------------------------------------

    def _on_ready(self, *_: object) -> None:
        self._link_up = True

    def _on_close(self, *_: object) -> None:
        self._link_up = False

    def _on_joint_states(self, msg: dict[str, Any]) -> None:
        try:
            names = list(msg["name"])
            pos = [float(p) for p in msg["position"]]
            st = msg["header"]["stamp"]
            stamp = float(st.get("secs", 0)) + float(st.get("nsecs", 0)) * 1e-9
            idx = {n: i for i, n in enumerate(names)}
            q = np.array([pos[idx[f"{self.side}_{j}"]] for j in _JOINTS])
        except (KeyError, TypeError, ValueError, IndexError, AttributeError):
            return  # joint_states also carries messages without our arm (head, grippers)
        if not (np.all(np.isfinite(q)) and math.isfinite(stamp)):
            return
        other = "right" if self.side == "left" else "left"
        try:  # the idle arm, for displays only
            q_idle = np.array([pos[idx[f"{other}_{j}"]] for j in _JOINTS])
        except (KeyError, IndexError):
            q_idle = None
        if q_idle is not None and np.all(np.isfinite(q_idle)):
            self._q_idle = q_idle
        with self._lock:
            if stamp < self._stamp:
                return  # out of order: the clock never runs backwards
            arrival = time.monotonic()
            if self._q is not None:
                self._max_gap = max(self._max_gap, arrival - self._arrival)
            self._q, self._stamp, self._arrival = q, stamp, arrival

    def _on_state(self, msg: dict[str, Any]) -> None:
        with self._lock:
            self._assembly = dict(msg)

    def _heartbeat(self) -> None:
        """On roslibpy's event loop, every HEARTBEAT_S. One full pass of the loop (poll the
        socket, deliver what it held) runs between two beats, so at a beat everything that
        had reached this host by the previous beat has been delivered: ``_listened``. A
        topic is silent only if nothing came for the timeout *up to* ``_listened``. When
        this process is too busy to run the loop (planning holds the GIL, the OS parks us)
        the backlog is ours, not the robot's, and is not mistaken for a silent robot;
        meanwhile no command leaves either (roslibpy sends from the same loop), so the
        arm holds on Baxter's 0.2 s command timeout."""
        if not self._link_up:
            return
        now = time.monotonic()
        with self._lock:
            self._listened, self._pulse = self._pulse, now
        self.ros.call_later(HEARTBEAT_S, self._heartbeat)

    # ---- clock ------------------------------------------------------------------------------

    def now(self) -> float:
        """Robot time: the newest joint_states stamp plus the local time since it came;
        never runs backwards (a message with less delivery delay than the one before
        would otherwise step it back)."""
        with self._lock:
            self._now = max(self._now, self._stamp + (time.monotonic() - self._arrival))
            return self._now

    def joint_state_age_s(self) -> float:
        """How long /robot/joint_states has been silent, as far as this host has listened
        (0 while roslibpy's event loop has not yet read past the last message)."""
        with self._lock:
            return max(0.0, self._listened - self._arrival)

    def event_loop_age_s(self) -> float:
        """Time since roslibpy's event loop last ran (its heartbeat)."""
        with self._lock:
            return time.monotonic() - self._pulse

    def joint_state_max_gap_s(self, reset: bool = False) -> float:
        """The longest time between two joint_states arrivals so far (since the last
        reset): how close the link came to the silence limit."""
        with self._lock:
            gap = self._max_gap
            if reset:
                self._max_gap = 0.0
            return gap

    # The simulated Baxter's views that displays and the recording read (BaxterRobot's
    # ``holding_side``, ``limb.q``, ``idle_limb.q``), here from /robot/joint_states.

    @property
    def holding_side(self) -> str:
        return self.side

    @property
    def limb(self) -> _MeasuredArm:
        return _MeasuredArm(self.measured_q())

    @property
    def idle_limb(self) -> _MeasuredArm:
        return _MeasuredArm(self._q_idle.copy())

    def measured_q(self) -> FloatArray:
        with self._lock:
            if self._q is None:
                raise RuntimeError("no joint_states yet")
            return self._q.copy()

    # ---- readiness and faults -----------------------------------------------------------------

    def not_ready(self) -> str | None:
        if not self._link_up or not self.ros.is_connected:
            return f"rosbridge connection to {self.url} lost"
        if self.event_loop_age_s() > EVENT_LOOP_STALL_S:
            return (f"rosbridge client stalled: its event loop has not run for "
                    f"{EVENT_LOOP_STALL_S * 1e3:.0f} ms")
        if self.joint_state_age_s() > self.link.joint_state_timeout_s:
            return (f"/robot/joint_states silent for more than "
                    f"{self.link.joint_state_timeout_s * 1e3:.0f} ms")
        with self._lock:
            a = dict(self._assembly or {})
        if a.get("estop_button", 0) == 1 or a.get("estop_source", 0) not in (0, None):
            return "e-stop pressed"
        if a.get("stopped", False):
            return "robot stopped (e-stop or fault); reset and enable it"
        if a.get("error", False):
            return "robot reports an error"
        if not a.get("enabled", False):
            return "robot disabled"
        return None

    def _check_faults(self) -> None:
        why = self.not_ready()
        if why is not None and why != self._unready:
            if self.is_moving():
                self._fault(IssueCode.ROBOT_FAULT, f"{why}: move stopped")
            else:
                self._faults.append(
                    SafetyIssue(IssueCode.ROBOT_FAULT, f"t={self.now():.3f} s: {why}"))
        self._unready = why

    # ---- control ------------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """Let ``dt`` s pass (the robot's clock runs by itself: this blocks for ``dt`` of
        wall time) while the control loop runs on its own schedule: one tick - faults
        checked, one JointCommand while a move runs - every control period, however
        ``step`` is called. A caller that steps once per event (many short steps, as the
        demo's loop does) adds no ticks; one long step gets every tick on time."""
        dt = check_dt(dt)
        period = 1.0 / self.link.command_rate_hz
        end = time.monotonic() + dt
        while True:
            now = time.monotonic()
            if now >= self._next_tick:
                self._tick()
                # absolute schedule; after a stall resume from now rather than burst
                self._next_tick += period
                if self._next_tick <= now:
                    self._next_tick = now + period
            now = time.monotonic()
            if now >= end:
                break
            time.sleep(max(0.0, min(self._next_tick, end) - now))  # a slow tick: none

    def _tick(self) -> None:
        period = 1.0 / self.link.command_rate_hz
        self._check_faults()
        t = self.now()
        # The trajectory advances by at most one control period per command: after a
        # stall of this process the arm resumes at the planned pace instead of racing
        # to where the plan would be by now (the robot's own limiter is only joint-wise).
        elapsed = 0.0 if self._last_tick is None else min(max(0.0, t - self._last_tick), period)
        self._last_tick = t
        q_des = self._trajectory_target(elapsed) if elapsed > 0.0 else None
        if q_des is not None and self.is_moving():
            self._send(q_des)
        self._settle(self.link.settle_tolerance_rad)

    def _send(self, q: FloatArray) -> None:
        """One JointCommand on the planned trajectory."""
        self._publish_command(q)

    def _publish_command(self, q: FloatArray) -> None:
        names = [f"{self.side}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
        self._cmd.publish(self._roslibpy.Message({
            "mode": POSITION_MODE, "command": [float(v) for v in q], "names": names}))

    def _on_new_trajectory(self, traj: JointTrajectory) -> None:
        # The robot's own joint limiter set to this move's peak pace (plus the planner's
        # slack): when commands arrive bunched after a delay on the link, the arm cannot
        # race to catch up faster than the plan allows anywhere on it.
        ratio = min(self.safety.joint_speed_ratio,
                    TIMING_SLACK * traj.peak_speed_ratio(self.kinematics.velocity_limits))
        self._speed.publish(self._roslibpy.Message({"data": float(ratio)}))

    def _halt(self) -> None:
        # Command where the arm is: it stops there instead of finishing the last command.
        if self.not_ready() is None and self._q is not None:
            self._publish_command(self.measured_q())

    def enable(self, status: bool = True) -> None:
        """Enable (or disable) the robot through /robot/set_super_enable, waiting until
        /robot/state says so (RobotEnable's protocol). TimeoutError if it does not."""
        if not isinstance(status, bool):
            raise ValueError("status must be True or False")
        timeout = self.link.enable_timeout_s if status else 2.5 * self.link.enable_timeout_s
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                enabled = bool((self._assembly or {}).get("enabled", False))
            if enabled == status:
                self._unready = self.not_ready()
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"failed to {'en' if status else 'dis'}able the robot")
            self._enable.publish(self._roslibpy.Message({"data": status}))
            time.sleep(0.05)

    def disable(self) -> None:
        self.stop()
        self.enable(False)

    # ---- head screen --------------------------------------------------------------------------

    def display_score(self, score: int | None, label: str | None = None, *,
                      threshold: int = DEFAULT_TRIGGER_SCORE) -> None:
        """The card is drawn and sent by the ``xdisplay`` thread, at most every
        CARD_PERIOD_S, the newest score: a caller showing every frame's score (the
        demo's loop) never waits for a 2.4 MB image."""
        super().display_score(score, label, threshold=threshold)
        if self._score != self._shown:
            self._card_wanted.set()
            if self._card_thread is None:
                self._card_thread = threading.Thread(target=self._card_loop,
                                                     name="xdisplay", daemon=True)
                self._card_thread.start()

    def _card_loop(self) -> None:
        while self._link_up:
            if not self._card_wanted.wait(CARD_PERIOD_S):
                if self._link_up:
                    self._draw_ahead()
                continue
            self._card_wanted.clear()
            if not self._link_up:
                break  # close() woke it
            key = self._score
            if key != self._shown:
                self._shown = key
                self._publish_bgr8(*self._card(key))
            time.sleep(CARD_PERIOD_S)

    def _card(self, key: tuple[int | None, str | None, int]) -> tuple[int, int, str]:
        """A card as bgr8 (h, w, base64): there are few distinct ones (scores 1..9 and
        no data, per label and threshold), each drawn and encoded once."""
        data = self._card_data.get(key)
        if data is None:
            score, label, thr = key
            img = (render_score_card(score, threshold=thr) if label is None
                   else render_score_card(score, label=label, threshold=thr))
            data = self._card_data[key] = self._bgr8(img)
        return data

    def _draw_ahead(self) -> None:
        """While idle, draw one card not yet drawn for the label and threshold in use, so
        that a new score later (at a decision, when the host is busiest) costs no drawing."""
        _, label, thr = self._score
        for s in (None, *range(1, 10)):
            if (s, label, thr) not in self._card_data:
                self._card((s, label, thr))
                return

    @staticmethod
    def _bgr8(rgb: npt.NDArray[np.uint8]) -> tuple[int, int, str]:
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError("image must be HxWx3 uint8 RGB")
        h, w = rgb.shape[:2]
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        return h, w, base64.b64encode(bgr.tobytes()).decode("ascii")

    def publish_image(self, rgb: npt.NDArray[np.uint8]) -> None:
        """Send an RGB image to /robot/xdisplay (as bgr8, what Baxter's examples send)."""
        self._publish_bgr8(*self._bgr8(rgb))

    def _publish_bgr8(self, h: int, w: int, data: str) -> None:
        st = self.now()
        secs = int(math.floor(st))
        self._xdisplay.publish(self._roslibpy.Message({
            "header": {"seq": 0, "stamp": {"secs": secs, "nsecs": int((st - secs) * 1e9)},
                       "frame_id": ""},
            "height": h, "width": w, "encoding": "bgr8", "is_bigendian": 0, "step": w * 3,
            "data": data}))

    def close(self) -> None:
        """Stop, and leave the link (the reactor thread stays: roslibpy cannot restart it).
        The ``xdisplay`` thread ends before this returns: left drawing a card ahead
        (matplotlib's FreeType reading its font file through a Python callback) while the
        interpreter finalised, it was told to exit in the middle of the C++ call and
        crashed the process with SIGSEGV (a monitor's exit in CI; gdb's stack:
        FT2Font.set_text -> read_from_file_callback -> dec_ref in an exiting thread)."""
        try:
            if getattr(self, "_traj", None) is not None:
                self.stop()
            if self.ros.is_connected:
                self.ros.close()
        finally:
            self._link_up = False
            self._card_wanted.set()  # wake it: it sees the link down and returns
            th = self._card_thread
            if th is not None and th is not threading.current_thread():
                th.join(CARD_JOIN_S)
