"""A rosbridge v2 protocol server (JSON over WebSocket: advertise, publish, subscribe,
unsubscribe, call_service) on 127.0.0.1, port 0, with the project's simulated Baxter behind
Baxter's topics, as the real robot exposes them:

- publishes ``/robot/joint_states`` at 100 Hz (all 14 arm joints plus head and gripper
  joints, stamped on the robot's clock, which starts far from 0 so a client that used its own
  clock would be caught) and ``/robot/state`` (AssemblyState) at 20 Hz;
- takes ``/robot/limb/<side>/joint_command`` (POSITION_MODE / RAW_POSITION_MODE),
  ``.../set_speed_ratio``, ``/robot/set_super_enable``, ``/robot/xdisplay``;
- the simulated limbs hold after 0.2 s without a command (``Limb``'s command timeout), and
  hold at once when disabled or e-stopped (the robot's behaviour);
- fault injection: ``disable()``, ``estop()``, ``silence_joint_states()``,
  ``drop_connections()``; ``history`` records (monotonic time, left q, right q) per tick,
  ``published`` the monotonic time of each joint_states sent.

Only for tests: it is a test double of the robot, written from the rosbridge protocol
(RobotWebTools/rosbridge_suite ROSBRIDGE_PROTOCOL.md) and baxter_core_msgs.
"""

from __future__ import annotations

import base64
import json
import os
import threading
import time
from typing import Any

import numpy as np
from websockets.sync.server import Server, ServerConnection, serve

from ergoglove.robot import NEUTRAL_POSE, Baxter

ROBOT_EPOCH = 1_700_000_000.0  # robot clock at start (s)
EXTRA_JOINTS = ["head_pan", "l_gripper_l_finger_joint", "r_gripper_l_finger_joint"]


class RosbridgeSimServer:
    """Two parts, as on the robot: the controller (one thread, ``_control_loop``) steps the
    arm and publishes joint_states / state on a fixed 100 Hz schedule, straight to each
    subscriber's socket; the rosbridge side (a thread per connection, websockets' threaded
    server) parses what clients send. So the publication cadence never waits for request
    handling (a 2.4 MB head-screen image, a burst of JointCommands): on the real robot the
    joint_states come from its real-time controller, not from rosbridge's event loop."""

    def __init__(self, left_q: np.ndarray | None = None, rate_hz: float = 100.0) -> None:
        self.baxter = Baxter(left_initial=left_q if left_q is not None else NEUTRAL_POSE)
        self.rate_hz = rate_hz
        self.enabled = True
        self.stopped = False
        self.estop_button = 0
        self.publish_joint_states = True
        self.images: list[dict[str, Any]] = []
        self.commands = 0
        self.history: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.published: list[float] = []  # time.monotonic() of each joint_states sent
        self.realtime = False  # the process runs in the real-time class (_child)
        self.port = 0
        self._subs: dict[str, set[ServerConnection]] = {}
        self._conns: set[ServerConnection] = set()
        self._cut: set[ServerConnection] = set()  # dropped: their messages are ignored
        self._lock = threading.Lock()  # the robot's state
        self._subs_lock = threading.Lock()  # the subscriber table
        self._halt = threading.Event()
        self._server: Server | None = None
        self._threads: list[threading.Thread] = []

    # ---- lifecycle ----------------------------------------------------------------------------

    def start(self) -> RosbridgeSimServer:
        self._server = serve(self._handler, "127.0.0.1", 0, max_size=2**24)
        self.port = self._server.socket.getsockname()[1]
        self._threads = [threading.Thread(target=self._server.serve_forever, daemon=True),
                         threading.Thread(target=self._control_loop, daemon=True)]
        for t in self._threads:
            t.start()
        return self

    def close(self) -> None:
        self._halt.set()
        if self._server is not None:
            self._server.shutdown()
        for t in self._threads:
            t.join(5.0)

    @property
    def url(self) -> str:
        return f"rosbridge://127.0.0.1:{self.port}"

    # ---- fault injection (any thread) ---------------------------------------------------------

    def disable(self) -> None:
        with self._lock:
            self.enabled = False
            self._hold()

    def estop(self) -> None:
        with self._lock:
            self.enabled, self.stopped, self.estop_button = False, True, 1
            self._hold()

    def silence_joint_states(self) -> None:
        self.publish_joint_states = False

    def drop_connections(self) -> None:
        """The link cut at this instant: nothing more from these clients reaches the robot
        and nothing more is sent to them (a pulled cable delivers nothing during a closing
        handshake), then the sockets are closed so the clients see the drop."""
        conns = list(self._conns)
        with self._subs_lock:
            self._cut.update(conns)
            for subs in self._subs.values():
                subs.difference_update(conns)
        for c in conns:
            c.close()

    def _hold(self) -> None:
        self.baxter.left.stop()
        self.baxter.right.stop()

    # ---- the simulated robot ------------------------------------------------------------------

    def robot_time(self) -> float:
        return ROBOT_EPOCH + self.baxter.time

    def _control_loop(self) -> None:
        """The controller: a tick every period on an absolute schedule (a late tick does
        not shift the ones after it; after a long delay the schedule skips ahead instead
        of bursting). Each tick integrates the arm over the real time since the last."""
        period = 1.0 / self.rate_hz
        last = time.monotonic()
        deadline = last
        k = 0
        while not self._halt.is_set():
            deadline += period
            now = time.monotonic()
            if deadline > now:
                time.sleep(deadline - now)
            elif now - deadline > period:
                deadline = now  # far behind: resume the schedule from here
            t = time.monotonic()
            with self._lock:
                self.baxter.step(max(t - last, 1e-6))
                left, right = self.baxter.left.q, self.baxter.right.q
                self.history.append((t, left, right))
                stamp = self.robot_time()
                state = {"enabled": self.enabled, "stopped": self.stopped, "error": False,
                         "estop_button": self.estop_button, "estop_source": 0}
            last = t
            if self.publish_joint_states:
                msg = self._joint_state_msg(len(self.published), stamp, left, right)
                self._publish("/robot/joint_states", msg)
                self.published.append(time.monotonic())
            if k % 5 == 0:  # AssemblyState at 20 Hz
                self._publish("/robot/state", state)
            k += 1

    def _joint_state_msg(self, seq: int, stamp: float, left: np.ndarray,
                         right: np.ndarray) -> dict[str, Any]:
        secs = int(stamp)
        names = (list(self.baxter.left.joint_names()) + list(self.baxter.right.joint_names())
                 + EXTRA_JOINTS)
        pos = [float(v) for v in left] + [float(v) for v in right] + [0.0] * len(EXTRA_JOINTS)
        return {"header": {"seq": seq, "stamp": {"secs": secs,
                                               "nsecs": int((stamp - secs) * 1e9)},
                           "frame_id": ""},
                "name": names, "position": pos, "velocity": [0.0] * len(names),
                "effort": [0.0] * len(names)}

    def _on_publish(self, topic: str, msg: dict[str, Any]) -> None:
        if topic == "/robot/xdisplay":
            # decoded outside the robot's lock: the controller never waits for an image
            data = base64.b64decode(msg["data"])
            assert len(data) == msg["height"] * msg["step"], "image size mismatch"
            image = {k: v for k, v in msg.items() if k != "data"} | {"bytes": data}
            with self._lock:
                self.images.append(image)
            return
        with self._lock:
            for side in ("left", "right"):
                limb = self.baxter.limb(side)  # type: ignore[arg-type]
                if topic == f"/robot/limb/{side}/joint_command":
                    self.commands += 1
                    if not self.enabled or self.stopped or msg.get("mode") not in (1, 4):
                        return  # a disabled robot ignores commands
                    cmd = dict(zip(msg["names"], msg["command"], strict=True))
                    limb.set_joint_positions(cmd, msg["mode"] == 4)
                elif topic == f"/robot/limb/{side}/set_speed_ratio":
                    limb.set_joint_position_speed(float(msg["data"]))
            if topic == "/robot/set_super_enable" and not self.stopped:
                self.enabled = bool(msg["data"])
                if not self.enabled:
                    self._hold()

    # ---- the rosbridge protocol ---------------------------------------------------------------

    def _publish(self, topic: str, msg: dict[str, Any]) -> None:
        payload = json.dumps({"op": "publish", "topic": topic, "msg": msg})
        with self._subs_lock:
            subs = list(self._subs.get(topic, ()))
        for c in subs:
            try:
                c.send(payload)
            except Exception:  # noqa: BLE001 - a closed client just stops receiving
                with self._subs_lock:
                    self._subs.get(topic, set()).discard(c)

    def _handler(self, conn: ServerConnection) -> None:
        self._conns.add(conn)
        try:
            for raw in conn:
                if conn in self._cut:
                    continue
                m = json.loads(raw)
                op = m.get("op")
                if op == "subscribe":
                    with self._subs_lock:
                        self._subs.setdefault(m["topic"], set()).add(conn)
                elif op == "unsubscribe":
                    with self._subs_lock:
                        self._subs.get(m["topic"], set()).discard(conn)
                elif op == "publish":
                    self._on_publish(m["topic"], m["msg"])
                elif op == "call_service":
                    self._call_service(conn, m)
                # advertise / unadvertise need no bookkeeping here
        except Exception:  # noqa: BLE001 - a dropped client
            pass
        finally:
            self._conns.discard(conn)
            with self._subs_lock:
                for subs in self._subs.values():
                    subs.discard(conn)

    def _call_service(self, conn: ServerConnection, m: dict[str, Any]) -> None:
        if m["service"] == "/rosapi/get_time":
            with self._lock:
                st = self.robot_time()
            values: dict[str, Any] = {"time": {"secs": int(st),
                                               "nsecs": int((st - int(st)) * 1e9)}}
            ok = True
        else:
            values, ok = {}, False
        conn.send(json.dumps({"op": "service_response", "service": m["service"],
                              "values": values, "result": ok, "id": m.get("id")}))


# ---- the server in its own process ------------------------------------------------------------
# The robot is another machine: in a separate process the test server does not compete with
# the client for the GIL, so the client's timing is what it would be against a real robot.


def _realtime() -> bool:
    """The robot is another machine with a real-time controller; here it shares a loaded
    CPU with the client under test. So its process asks for the real-time round-robin
    class where the OS allows it (root or CAP_SYS_NICE), for all its threads (inherited):
    one thread alone would still wait for the GIL held by a descheduled sibling. It
    sleeps most of each 10 ms period; with 5x more runnable tasks than cores its ticks
    then came within ~3 ms of time instead of pausing past the client's 60 ms silence
    limit (``nice`` does not help across sessions under autogroup scheduling). Where it
    is not allowed the server runs at normal priority."""
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(10))
    except (AttributeError, OSError):
        return False
    return True


def _child(conn: Any, left_q: list[float]) -> None:
    realtime = _realtime()  # before any thread starts, so that all inherit it
    server = RosbridgeSimServer(np.asarray(left_q))
    server.realtime = realtime
    server.start()
    conn.send(server.port)
    while True:
        op, arg = conn.recv()
        if op == "close":
            server.close()
            conn.send(None)
            return
        if op == "reset":
            with server._lock:
                server.baxter = Baxter(left_initial=np.asarray(left_q))
                server.enabled, server.stopped, server.estop_button = True, False, 0
                server.publish_joint_states = True
                server.images.clear()
                server.commands = 0
                server.history.clear()
                server.published.clear()
            conn.send(None)
        elif op == "call":
            getattr(server, arg)()
            conn.send(None)
        elif op == "snapshot":
            with server._lock:
                snap = {
                    "robot_time": server.robot_time(), "enabled": server.enabled,
                    "commands": server.commands,
                    "left_speed_ratio": server.baxter.left.speed_ratio,
                    "images": list(server.images),
                    "history": [(t, q.copy(), r.copy()) for t, q, r in server.history],
                    "published": list(server.published), "realtime": server.realtime,
                }
            conn.send(snap)


class RosbridgeSimProcess:
    """``RosbridgeSimServer`` in a child process, driven over a pipe."""

    def __init__(self, left_q: np.ndarray) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")  # the parent runs roslibpy's reactor thread
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_child, args=(child, [float(v) for v in left_q]),
                                 daemon=True)
        self._proc.start()
        if not self._conn.poll(60.0):
            raise RuntimeError("rosbridge sim server process did not start")
        self.port = int(self._conn.recv())

    @property
    def url(self) -> str:
        return f"rosbridge://127.0.0.1:{self.port}"

    def _ask(self, op: str, arg: Any = None) -> Any:
        self._conn.send((op, arg))
        if not self._conn.poll(10.0):
            raise RuntimeError(f"rosbridge sim server did not answer {op}")
        return self._conn.recv()

    def reset(self) -> None:
        self._ask("reset")

    def disable(self) -> None:
        self._ask("call", "disable")

    def estop(self) -> None:
        self._ask("call", "estop")

    def silence_joint_states(self) -> None:
        self._ask("call", "silence_joint_states")

    def drop_connections(self) -> None:
        self._ask("call", "drop_connections")

    def snapshot(self) -> dict[str, Any]:
        return self._ask("snapshot")  # type: ignore[no-any-return]

    def close(self) -> None:
        try:
            self._ask("close")
        finally:
            self._proc.join(5.0)
            if self._proc.is_alive():
                self._proc.kill()
