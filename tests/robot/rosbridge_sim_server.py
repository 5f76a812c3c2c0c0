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
  ``drop_connections()``; ``history`` records (monotonic time, left q, right q) per tick.

Only for tests: it is a test double of the robot, written from the rosbridge protocol
(RobotWebTools/rosbridge_suite ROSBRIDGE_PROTOCOL.md) and baxter_core_msgs.
"""

from __future__ import annotations

import asyncio
import base64
import json
import threading
import time
from typing import Any

import numpy as np
from websockets.asyncio.server import ServerConnection, serve

from ergoglove.robot import NEUTRAL_POSE, Baxter

ROBOT_EPOCH = 1_700_000_000.0  # robot clock at start (s)
EXTRA_JOINTS = ["head_pan", "l_gripper_l_finger_joint", "r_gripper_l_finger_joint"]


class RosbridgeSimServer:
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
        self.port = 0
        self._subs: dict[str, set[ServerConnection]] = {}
        self._conns: set[ServerConnection] = set()
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    # ---- lifecycle ----------------------------------------------------------------------------

    def start(self) -> RosbridgeSimServer:
        self._thread.start()
        if not self._ready.wait(5.0):
            raise RuntimeError("rosbridge sim server did not start")
        return self

    def close(self) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(5.0)

    @property
    def url(self) -> str:
        return f"rosbridge://127.0.0.1:{self.port}"

    def _run(self) -> None:
        asyncio.run(self._main())

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with serve(self._handler, "127.0.0.1", 0, max_size=2**24) as server:
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            sim = asyncio.create_task(self._simulate())
            await self._stop.wait()
            sim.cancel()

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
        assert self._loop is not None

        async def drop() -> None:
            for c in list(self._conns):
                await c.close()

        asyncio.run_coroutine_threadsafe(drop(), self._loop).result(5.0)

    def _hold(self) -> None:
        self.baxter.left.stop()
        self.baxter.right.stop()

    # ---- the simulated robot ------------------------------------------------------------------

    def robot_time(self) -> float:
        return ROBOT_EPOCH + self.baxter.time

    async def _simulate(self) -> None:
        period = 1.0 / self.rate_hz
        last = time.monotonic()
        k = 0
        while True:
            await asyncio.sleep(period)
            t = time.monotonic()
            with self._lock:
                self.baxter.step(max(t - last, 1e-6))
                left, right = self.baxter.left.q, self.baxter.right.q
                self.history.append((t, left, right))
            last = t
            if self.publish_joint_states:
                await self._publish("/robot/joint_states", self._joint_state_msg(left, right))
            if k % 5 == 0:
                await self._publish("/robot/state", {
                    "enabled": self.enabled, "stopped": self.stopped, "error": False,
                    "estop_button": self.estop_button, "estop_source": 0})
            k += 1

    def _joint_state_msg(self, left: np.ndarray, right: np.ndarray) -> dict[str, Any]:
        st = self.robot_time()
        secs = int(st)
        names = (list(self.baxter.left.joint_names()) + list(self.baxter.right.joint_names())
                 + EXTRA_JOINTS)
        pos = [float(v) for v in left] + [float(v) for v in right] + [0.0] * len(EXTRA_JOINTS)
        return {"header": {"seq": 0, "stamp": {"secs": secs, "nsecs": int((st - secs) * 1e9)},
                           "frame_id": ""},
                "name": names, "position": pos, "velocity": [0.0] * len(names),
                "effort": [0.0] * len(names)}

    def _on_publish(self, topic: str, msg: dict[str, Any]) -> None:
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
            if topic == "/robot/set_super_enable":
                if not self.stopped:
                    self.enabled = bool(msg["data"])
                    if not self.enabled:
                        self._hold()
            elif topic == "/robot/xdisplay":
                data = base64.b64decode(msg["data"])
                assert len(data) == msg["height"] * msg["step"], "image size mismatch"
                self.images.append({k: v for k, v in msg.items() if k != "data"}
                                   | {"bytes": data})

    # ---- the rosbridge protocol ---------------------------------------------------------------

    async def _publish(self, topic: str, msg: dict[str, Any]) -> None:
        payload = json.dumps({"op": "publish", "topic": topic, "msg": msg})
        for c in list(self._subs.get(topic, ())):
            try:
                await c.send(payload)
            except Exception:  # noqa: BLE001 - a closed client just stops receiving
                self._subs[topic].discard(c)

    async def _handler(self, conn: ServerConnection) -> None:
        self._conns.add(conn)
        try:
            async for raw in conn:
                m = json.loads(raw)
                op = m.get("op")
                if op == "subscribe":
                    self._subs.setdefault(m["topic"], set()).add(conn)
                elif op == "unsubscribe":
                    self._subs.get(m["topic"], set()).discard(conn)
                elif op == "publish":
                    self._on_publish(m["topic"], m["msg"])
                elif op == "call_service":
                    await self._call_service(conn, m)
                # advertise / unadvertise need no bookkeeping here
        except Exception:  # noqa: BLE001 - a dropped client
            pass
        finally:
            self._conns.discard(conn)
            for subs in self._subs.values():
                subs.discard(conn)

    async def _call_service(self, conn: ServerConnection, m: dict[str, Any]) -> None:
        if m["service"] == "/rosapi/get_time":
            st = self.robot_time()
            values: dict[str, Any] = {"time": {"secs": int(st),
                                               "nsecs": int((st - int(st)) * 1e9)}}
            ok = True
        else:
            values, ok = {}, False
        await conn.send(json.dumps({"op": "service_response", "service": m["service"],
                                    "values": values, "result": ok, "id": m.get("id")}))


# ---- the server in its own process ------------------------------------------------------------
# The robot is another machine: in a separate process the test server does not compete with
# the client for the GIL, so the client's timing is what it would be against a real robot.


def _child(conn: Any, left_q: list[float]) -> None:
    server = RosbridgeSimServer(np.asarray(left_q)).start()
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
