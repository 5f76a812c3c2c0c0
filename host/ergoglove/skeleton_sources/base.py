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

from ..ergonomics.skeleton import MirroredSkeletonError, Skeleton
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

    def __init__(self, spec: str, *, handedness: HandednessPolicy = "raise") -> None:
        self.spec = spec
        self.handedness = check_policy(handedness)
        self.stats = SourceStats()
        self._lock = threading.Lock()
        self._opened = False
        self._closed = False
        self._ended = False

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
