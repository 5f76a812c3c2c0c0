"""The one abstract skeleton source (python-can's ``BusABC`` in spirit: open, read frames,
close, context manager), its counters, and the run-time handedness check every source
applies the same way."""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, fields
from types import TracebackType
from typing import Literal, Self, get_args

import numpy as np

from ..ergonomics.skeleton import JOINT_INDEX, MirroredSkeletonError, Skeleton
from ..ergonomics.sources import check_handedness
from .errors import SkeletonSourceError

__all__ = [
    "HANDEDNESS_POLICIES",
    "HandednessPolicy",
    "SkeletonSource",
    "SourceStats",
    "check_policy",
]

# The ergonomics policies, plus "drop": skip mirrored frames (counted) - for a live feed
# where one bad frame must neither stop the session nor reach the scorer.
HandednessPolicy = Literal["raise", "swap", "unmirror", "flag", "drop", "off"]
HANDEDNESS_POLICIES: tuple[str, ...] = get_args(HandednessPolicy)


def check_policy(policy: str) -> HandednessPolicy:
    if policy not in HANDEDNESS_POLICIES:
        raise SkeletonSourceError(
            f"handedness policy must be one of {', '.join(HANDEDNESS_POLICIES)}, "
            f"got {policy!r}")
    return policy  # type: ignore[return-value]


def _fmt(v: np.ndarray) -> str:
    return ",".join(f"{x:.3f}" for x in v)


@dataclass
class SourceStats:
    """Counters; exact, and only ever increase while a source is open.

    frames: delivered to the caller. bad: frames/lines/datagrams/messages rejected as
    malformed (and skipped). mirrored: frames the handedness check found mirrored
    (whatever the policy then did). dropped: good frames lost because the queue was
    full (live sources). out_of_order: frames whose time did not increase. incomplete:
    partial skeletons given up on (bags). ignored: well-formed input that is not ours
    (other users/bodies, unrelated TF frames). no_body: well-formed messages with no
    person in them (a body tracker with nobody in view).
    """

    frames: int = 0
    bad: int = 0
    mirrored: int = 0
    dropped: int = 0
    out_of_order: int = 0
    incomplete: int = 0
    ignored: int = 0
    no_body: int = 0
    last_error: str = ""

    def as_dict(self) -> dict[str, int | str]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class SkeletonSource(ABC):
    """Frames of one person's skeleton, as single-frame
    :class:`~ergoglove.ergonomics.skeleton.Skeleton` objects with ``timestamp`` (s).

    Use as a context manager (or ``open()`` / ``close()``) and iterate, or call
    :meth:`recv` with a timeout. A finite source (file, bag) ends; a live one ends when
    closed. Subclasses implement :meth:`_open`, :meth:`_close` and :meth:`_recv`.
    """

    #: True for live feeds (iteration does not end by itself).
    live: bool = False
    #: World up when the spec gives no ``up=``: None keeps the adapter's (its format's
    #: own, or a level camera), "standing" estimates it (see :meth:`set_world_up`).
    default_up: str | None = None
    #: Seconds of frames the standing-body estimate of up is made over.
    UP_ESTIMATE_S = 3.0

    def __init__(self, spec: str, *, handedness: HandednessPolicy = "raise") -> None:
        self.spec = spec
        self.handedness = check_policy(handedness)
        self.stats = SourceStats()
        self._lock = threading.Lock()
        self._opened = False
        self._closed = False
        self._ended = False
        self._up: np.ndarray | None = None  # fixed world up (?up=x,y,z)
        self._up_sum: np.ndarray | None = None  # standing estimate: sum of leg directions
        self._up_t0: float | None = None
        self._up_frozen = False
        #: Where the frames' world up comes from, in words (shown by the tools).
        self.up_status = "up from the source"
        self.set_world_up(self.default_up)

    def set_world_up(self, up: str | None) -> None:
        """``"x,y,z"``: every frame's world up (the camera's pitch, e.g. from its IMU);
        ``"standing"``: estimated from the standing body over the first
        ``UP_ESTIMATE_S`` seconds - the mean direction from the mid-ankles to the
        mid-hips, the legs of a person standing being vertical - then kept; None: the
        source's own."""
        self._up, self._up_sum, self._up_t0, self._up_frozen = None, None, None, False
        self._up_kept: np.ndarray | None = None
        if up is None or up == "source":
            self.up_status = "up from the source"
            return
        if up == "standing":
            self._up_sum = np.zeros(3)
            self.up_status = "up: estimating from the standing body"
            return
        try:
            v = np.array([float(x) for x in up.split(",")], dtype=np.float64)
        except ValueError:
            v = np.zeros(0)
        n = float(np.linalg.norm(v)) if v.shape == (3,) and np.all(np.isfinite(v)) else 0.0
        if n == 0.0:
            raise SkeletonSourceError(
                f"{self.spec}: up: expected x,y,z (a non-zero vector) or 'standing', got {up!r}")
        self._up = v / n
        self._up.setflags(write=False)  # shared by every frame (Skeleton._with)
        self.up_status = f"up given: {_fmt(self._up)}"

    def _apply_up(self, sk: Skeleton) -> Skeleton:
        # _with: the up vectors here are float64 unit 3-vectors already (no re-check)
        if self._up is not None:
            return sk._with(up=self._up)
        if self._up_sum is None:
            return sk
        if not self._up_frozen:
            t = float(sk.timestamp)
            if self._up_t0 is None:
                self._up_t0 = t
            p = sk.positions
            legs = (0.5 * (p[JOINT_INDEX["left_hip"]] + p[JOINT_INDEX["right_hip"]])
                    - 0.5 * (p[JOINT_INDEX["left_ankle"]] + p[JOINT_INDEX["right_ankle"]]))
            n = float(np.linalg.norm(legs))
            if np.isfinite(n) and n > 0.3:  # both legs seen, at least 30 cm of them
                self._up_sum = self._up_sum + legs / n
            if t - self._up_t0 >= self.UP_ESTIMATE_S and np.linalg.norm(self._up_sum) > 0:
                self._up_frozen = True
                self._up_kept = self._est()  # from now on every frame's (computed once)
                if self._up_kept is not None:
                    self._up_kept.setflags(write=False)  # shared by every frame
                self.up_status = (f"up estimated from the standing body over the first "
                                  f"{self.UP_ESTIMATE_S:g} s: {_fmt(self._up_kept)}")
        est = self._up_kept if self._up_frozen else self._est()
        return sk if est is None else sk._with(up=est)

    def _est(self) -> np.ndarray | None:
        assert self._up_sum is not None
        n = float(np.linalg.norm(self._up_sum))
        return None if n == 0.0 else self._up_sum / n

    # ---- to implement ---------------------------------------------------------------

    @abstractmethod
    def _open(self) -> None:
        """Acquire the file, bag or socket; raise SkeletonSourceError / OSError."""

    @abstractmethod
    def _close(self) -> None:
        """Release it; called once, also after a failed read."""

    @abstractmethod
    def _recv(self, timeout: float | None) -> tuple[Skeleton, str] | None:
        """The next frame and where it came from (for messages), or None if none came
        within ``timeout``; call :meth:`_end` when there will be no more."""

    # ---- the API ----------------------------------------------------------------------

    def open(self) -> Self:
        if self._closed:
            raise SkeletonSourceError(f"{self.spec}: source is closed")
        if not self._opened:
            self._open()
            self._opened = True
        return self

    def close(self) -> None:
        if self._opened and not self._closed:
            self._closed = True
            self._ended = True
            self._close()
        self._closed = True
        self._ended = True

    @property
    def ended(self) -> bool:
        """No more frames will come (end of file/bag, or closed)."""
        return self._ended

    def _end(self) -> None:
        self._ended = True

    def recv(self, timeout: float | None = None) -> Skeleton | None:
        """The next frame, or None when nothing came within ``timeout`` seconds (None:
        wait as long as it takes) or the source has ended."""
        self.open()
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._ended:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            got = self._recv(left)
            if got is None:
                if deadline is not None and time.monotonic() >= deadline:
                    return None
                continue
            sk = self._apply_handedness(*got)
            if sk is not None:
                sk = self._apply_up(sk)
                with self._lock:
                    self.stats.frames += 1
                return sk
        return None

    def frames(self, timeout: float | None = None) -> Iterator[Skeleton]:
        """Frames until the source ends or, with ``timeout``, until none came for that
        many seconds."""
        while True:
            sk = self.recv(timeout)
            if sk is None:
                return
            yield sk

    def __iter__(self) -> Iterator[Skeleton]:
        return self.frames()

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.spec!r})"

    # ---- shared helpers ---------------------------------------------------------------

    def _count(self, counter: str, message: str = "") -> None:
        with self._lock:
            setattr(self.stats, counter, getattr(self.stats, counter) + 1)
            if message:
                self.stats.last_error = message

    def _apply_handedness(self, sk: Skeleton, where: str) -> Skeleton | None:
        if self.handedness == "off":
            return sk
        flagged = check_handedness(sk, "flag")
        if not flagged.mirrored:
            return flagged
        self._count("mirrored")
        if self.handedness == "raise":
            raise MirroredSkeletonError(
                f"{where}: mirrored skeleton from {sk.source!r}: the 'left' joints are on "
                "the person's right. Fix the source's mirror setting, or set the "
                "handedness policy (swap: labels from the camera's view; unmirror: "
                "reflected coordinates; drop: skip such frames).")
        if self.handedness == "drop":
            return None
        if self.handedness == "flag":
            return flagged
        return check_handedness(sk, self.handedness)
