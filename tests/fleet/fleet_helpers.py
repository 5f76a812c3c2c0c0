"""Loopback Zenoh peers for the fleet tests: a free 127.0.0.1 port per test, no
scouting; a real session's sink calls captured once and replayed into stations."""

from __future__ import annotations

import contextlib
import io
import socket
import time
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import zenoh

from ergoglove.fleet.zconfig import Security, make_config


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def fleet_session(port: int, security: Security | None = None, site: str = "plant") -> Any:
    return zenoh.open(make_config(listen=[endpoint(port)], security=security, site=site))


def station_session(port: int, security: Security | None = None) -> Any:
    return zenoh.open(make_config(connect=[endpoint(port)], security=security))


def wait_until(pred: Callable[[], Any], timeout: float = 5.0, step: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step)
    return bool(pred())


class Capture:
    """A Session sink keeping every call, to replay into a StationPublisher."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []

    def __getattr__(self, name: str) -> Callable[..., None]:
        if name not in ("raw", "sample", "skeleton", "step", "robot"):
            raise AttributeError(name)

        def call(*a: Any, **kw: Any) -> None:
            self.calls.append((name, a, kw))
        return call


@lru_cache(maxsize=4)
def session_calls(duration: float = 12.0) -> tuple[tuple[str, tuple[Any, ...],
                                                          dict[str, Any]], ...]:
    """What a real synthetic session (rec_synth: glove 100 Hz + camera 30 Hz, a worker
    leaving the window in several ways) hands its sink, in order."""
    import rec_synth

    from ergoglove.pipeline import Pipeline
    from ergoglove.recording import Session

    info = rec_synth.session_info()
    cap = Capture()
    session = Session(Pipeline.from_config(info.calibration, info.config), cap,
                      robot_done_after=0.7)
    session.connect(999.9)
    for kind, t, x in rec_synth.events(duration):
        if kind == "raw":
            session.raw(t, x)
        else:
            session.skeleton(x)
    return tuple(cap.calls)


def replay_into(station: Any, calls: Any, pace: float = 0.0) -> None:
    for name, a, kw in calls:
        getattr(station, name)(*a, **kw)
        if pace:
            time.sleep(pace)


class FakePub:
    def __init__(self, out: list[bytes]) -> None:
        self.out = out

    def put(self, data: bytes) -> None:
        self.out.append(data)

    def undeclare(self) -> None:
        pass


class FakeZ:
    """Enough of a zenoh.Session for a StationPublisher that goes nowhere."""

    def __init__(self) -> None:
        self.out: list[bytes] = []

    def declare_publisher(self, key: str, **kw: object) -> FakePub:
        return FakePub(self.out)

    def declare_queryable(self, key: str, cb: object) -> FakePub:
        return FakePub([])

    def liveliness(self) -> FakeZ:
        return self

    def declare_token(self, key: str) -> FakePub:
        return FakePub([])

    def is_closed(self) -> bool:
        return False


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    from ergoglove.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def close_all(*services: Any, sessions: list[Any]) -> None:
    """Close ``services`` (storages, fleets) in order, then the Zenoh ``sessions`` they
    were opened on, newest first (a session closed under a live service warns)."""
    for s in services:
        s.close()
    for z in reversed(sessions):
        z.close()
