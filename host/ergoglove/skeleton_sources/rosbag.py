"""Skeletons from ROS 1 bags and ROS 2 bag directories, read with ``rosbags`` (no ROS).

Two publishers are understood:

* openni_tracker: ``tf/tfMessage`` or ``tf2_msgs/TFMessage`` on ``/tf``; one transform per
  joint, child frame ``<joint>_<user>`` (``head_1``, ``left_shoulder_1``, ...). The
  tracker stamps all joints of one cycle with the same time, so a skeleton is the set of
  15 joints of one user with one stamp, however they are split over messages.
* Azure Kinect ROS driver: ``visualization_msgs/MarkerArray`` on
  ``/body_tracking_data``; one marker per joint, ``id = body_id * 100 + joint`` (the
  k4abt joint enum), position in metres in the depth camera frame.

With several people in view, ``user=`` / ``body=`` picks one; left out, each frame takes
the lowest id that has a skeleton then (the usual single-worker case needs no setting).

Without ``topic=`` the body-tracking topic is found by itself: a MarkerArray topic if
there is exactly one; TF topics only when there is none (``/tf_static`` never: static
transforms are not a tracker).  Messages with nobody in them are counted
(``stats.no_body``).  A damaged chunk (a compressed block that does not decompress) is
one error naming the file and the message; with ``on_error=skip`` it is counted as bad
and reading goes on with the next chunk (ROS 1 bags; a ROS 2 bag ends there).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..ergonomics.skeleton import JOINTS, Skeleton
from ..ergonomics.sources import (
    AZURE_KINECT_JOINTS,
    OPENNI_FRAMES,
    azure_kinect_from_rows,
    azure_kinect_slots,
    from_openni,
)
from .base import HandednessPolicy, SkeletonSource
from .errors import SkeletonFormatError, SkeletonSourceError

__all__ = ["MARKER_TYPES", "TF_TYPES", "RosbagSource"]

TF_TYPES = frozenset({"tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"})
MARKER_TYPES = frozenset({"visualization_msgs/msg/MarkerArray"})
_OPENNI = frozenset(OPENNI_FRAMES)
_MARKER_ADD = 0  # visualization_msgs/Marker ADD == MODIFY
# Stamps kept waiting for their missing joints; a tracker cycle completes within a few
# messages, so anything older is a cycle that lost joints.
_MAX_PENDING_STAMPS = 16


def _stamp(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _after_damaged_chunk(conns: list[Any], last_t: int) -> int | None:
    """The first message time (ns) of ours after the chunk that holds the first message
    after ``last_t``, from a ROS 1 bag's index; None when there is none (or no index)."""
    entries = []
    for c in conns:
        owner = getattr(c, "owner", None)
        idx = getattr(owner, "indexes", None)
        if not isinstance(idx, dict) or c.id not in idx:
            return None
        entries.extend(idx[c.id])
    entries.sort()
    bad = next((e.chunk_pos for e in entries if e.time > last_t), None)
    if bad is None:
        return None
    return next((e.time for e in entries if e.time > last_t and e.chunk_pos != bad), None)


def _child_joint(child: str) -> tuple[str, int] | None:
    """``/tracker/left_hand_2`` -> (``left_hand``, 2); None for frames not the tracker's."""
    name = child.rsplit("/", 1)[-1]
    joint, sep, user = name.rpartition("_")
    if not sep or joint not in _OPENNI or not user.isdigit():
        return None
    return joint, int(user)


class RosbagSource(SkeletonSource):
    """``rosbag:PATH[?topic=T&user=N&body=N&labels=tracker|camera&on_error=raise|skip]``.

    PATH is a ROS 1 ``.bag`` file or a ROS 2 bag directory. ``topic`` may be left out
    when the bag holds exactly one topic of a supported type.
    """

    # Neither bag format carries gravity with the joints (a camera pitched 12-15 deg down
    # read as trunk flexion): estimated from the standing body unless ?up= gives it.
    default_up = "standing"

    def __init__(self, path: str | Path, *, topic: str | None = None,
                 user: int | None = None, body: int | None = None,
                 labels: Literal["tracker", "camera"] = "tracker",
                 on_error: Literal["raise", "skip"] = "raise",
                 handedness: HandednessPolicy = "raise", spec: str | None = None) -> None:
        super().__init__(spec or f"rosbag:{path}", handedness=handedness)
        if labels not in ("tracker", "camera"):
            raise SkeletonSourceError(f"labels must be tracker or camera, got {labels!r}")
        if on_error not in ("raise", "skip"):
            raise SkeletonSourceError(f"on_error must be raise or skip, got {on_error!r}")
        self.path, self.topic = Path(path), topic
        self.user, self.body, self.labels, self.on_error = user, body, labels, on_error
        self._reader: Any = None
        self._it: Iterator[tuple[Skeleton, str]] | None = None
        self.msgtype: str | None = None

    # ---- opening ---------------------------------------------------------------------

    def _open(self) -> None:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore

        if not self.path.exists():
            raise SkeletonSourceError(f"cannot read {self.path}: no such file or directory")
        # ROS 1 bags carry their message definitions; ROS 2 bags may not, and then the
        # types are taken from a ROS 2 store (TFMessage and MarkerArray are stable).
        try:
            reader = AnyReader([self.path],
                               default_typestore=get_typestore(Stores.ROS2_HUMBLE))
            reader.open()
        except (AnyReaderError, OSError, ValueError, KeyError) as e:
            raise SkeletonSourceError(f"{self.path}: not a readable ROS bag: {e}") from None
        self._reader = reader
        supported = TF_TYPES | MARKER_TYPES
        conns = reader.connections
        if self.topic is None:
            markers = sorted({c.topic for c in conns if c.msgtype in MARKER_TYPES})
            tfs = sorted({c.topic for c in conns if c.msgtype in TF_TYPES
                          and not c.topic.rstrip("/").endswith("tf_static")})
            topics = markers or tfs
            if len(topics) != 1:
                have = ", ".join(f"{c.topic} ({c.msgtype})" for c in conns) or "none"
                self._close()
                raise SkeletonSourceError(
                    f"{self.path}: {'no' if not topics else 'more than one'} skeleton topic; "
                    f"pick one with ?topic= (topics: {have})")
            self.topic = topics[0]
        chosen = [c for c in conns if c.topic == self.topic]
        if not chosen:
            have = ", ".join(sorted({c.topic for c in conns})) or "none"
            self._close()
            raise SkeletonSourceError(f"{self.path}: no topic {self.topic} (topics: {have})")
        types = {c.msgtype for c in chosen}
        if len(types) != 1 or not types <= supported:
            self._close()
            raise SkeletonSourceError(
                f"{self.path}: topic {self.topic} has type {', '.join(sorted(types))}; "
                f"supported: {', '.join(sorted(supported))}")
        self.msgtype = types.pop()
        messages = self._messages(chosen)
        self._it = self._tf(messages) if self.msgtype in TF_TYPES else self._markers(messages)

    def _close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def _recv(self, timeout: float | None) -> tuple[Skeleton, str] | None:
        assert self._it is not None
        try:
            return next(self._it)
        except StopIteration:
            self._end()
            return None

    # ---- messages --------------------------------------------------------------------

    def _bad(self, err: SkeletonFormatError) -> None:
        if self.on_error == "raise":
            raise err
        self._count("bad", str(err))

    def _raw(self, conns: list[Any]) -> Iterator[tuple[int, Any, int, bytes]]:
        """(message number, connection, time, bytes); a damaged chunk is one error, and
        with ``on_error=skip`` reading resumes after it."""
        reader = self._reader
        n, last_t, start = 0, -1, None
        while True:
            try:
                for conn, t_ns, data in reader.messages(connections=conns, start=start):
                    n += 1
                    last_t = t_ns
                    yield n, conn, t_ns, data
                return
            except Exception as e:  # noqa: BLE001 - rosbags raises OSError, zlib/lz4 errors
                if isinstance(e, SkeletonSourceError):
                    raise
                self._bad(SkeletonFormatError(
                    f"{self.path}:{self.topic}:message {n + 1}: damaged bag data "
                    f"({type(e).__name__}: {e})"))
                nxt = _after_damaged_chunk(conns, last_t)
                if nxt is None or (start is not None and nxt <= start):
                    return
                start = nxt

    def _messages(self, conns: list[Any]) -> Iterator[tuple[Any, int, str]]:
        from rosbags.highlevel import AnyReaderError

        reader = self._reader
        for n, conn, t_ns, data in self._raw(conns):
            where = f"{self.path}:{self.topic}:message {n}"
            try:
                msg = reader.deserialize(data, conn.msgtype)
            except (AnyReaderError, ValueError, KeyError, IndexError, UnicodeDecodeError) as e:
                self._bad(SkeletonFormatError(f"{where}: cannot decode: {e}"))
                continue
            yield msg, t_ns, where

    def _tf(self, messages: Iterator[tuple[Any, int, str]]) -> Iterator[tuple[Skeleton, str]]:
        # A tracker cycle (one stamp) is complete when a later stamp shows up or the bag
        # ends: only then is it known which users it has. stamp -> user -> joint -> xyz.
        pending: dict[int, dict[int, dict[str, np.ndarray]]] = {}
        first_seen: dict[int, str] = {}  # stamp -> the message where its cycle began
        finished = -1  # newest stamp already emitted or given up on
        for msg, _t_ns, where in messages:
            for tr in msg.transforms:
                parsed = _child_joint(str(tr.child_frame_id))
                if parsed is None or (self.user is not None and parsed[1] != self.user):
                    self._count("ignored")
                    continue
                v = tr.transform.translation
                xyz = np.array([v.x, v.y, v.z], dtype=np.float64)
                if not np.all(np.isfinite(xyz)):
                    self._bad(SkeletonFormatError(
                        f"{where}: {tr.child_frame_id}: translation not finite"))
                    continue
                stamp = _stamp(tr.header)
                if stamp <= finished:
                    self._count("out_of_order")  # its cycle is already decided
                    continue
                pending.setdefault(stamp, {}).setdefault(parsed[1], {})[parsed[0]] = xyz
                first_seen.setdefault(stamp, where)
            newest = max(pending, default=-1)
            older = sorted(s for s in pending if s < newest)
            if len(pending) > _MAX_PENDING_STAMPS:
                older = sorted(pending)[:len(pending) - 1]
            for stamp in older:
                out = self._finish_tf(stamp, pending.pop(stamp), first_seen.pop(stamp))
                finished = stamp
                if out is not None:
                    yield out
        for stamp in sorted(pending):
            out = self._finish_tf(stamp, pending.pop(stamp), first_seen.pop(stamp))
            if out is not None:
                yield out

    def _finish_tf(self, stamp: int, users: dict[int, dict[str, np.ndarray]], where: str
                   ) -> tuple[Skeleton, str] | None:
        done = sorted(u for u, j in users.items() if len(j) == len(OPENNI_FRAMES))
        if not done:
            self._count("incomplete")
            return None
        self.stats.ignored += len(users) - 1
        user = done[0]
        frames = {f"{k}_{user}": xyz for k, xyz in users[user].items()}
        sk = from_openni(frames, user=user, timestamp=stamp * 1e-9, labels=self.labels,
                         handedness="off")
        return sk, f"{where} (user {user})"

    def _markers(self, messages: Iterator[tuple[Any, int, str]]
                 ) -> Iterator[tuple[Skeleton, str]]:
        njoints = len(AZURE_KINECT_JOINTS)
        # each Azure joint's first coordinate in our flat row list (-1: not used)
        at = [3 * k if k >= 0 else -1 for k in azure_kinect_slots()]
        nflat = 3 * len(JOINTS)
        nan = math.nan
        want = self.body
        last = -1
        for msg, t_ns, where in messages:
            # Our joint rows as one flat list per body, one array per frame: numpy item
            # writes per marker cost more than the decoding around them, nested lists
            # convert ~3x slower than a flat one.
            bodies: dict[int, list[float]] = {}
            stamp = None
            ignored = 0
            for m in msg.markers:
                if m.action != _MARKER_ADD:
                    continue
                mid = m.id  # an int (rosbags' int32); floor division as divmod's
                body = mid // 100
                joint = mid - 100 * body
                if joint >= njoints or (want is not None and body != want):
                    ignored += 1
                    continue
                rows = bodies.get(body)
                if rows is None:
                    rows = bodies[body] = [nan] * nflat
                if stamp is None:  # the first joint's
                    stamp = _stamp(m.header)
                k = at[joint]
                p = m.pose.position
                if k >= 0:
                    rows[k] = p.x
                    rows[k + 1] = p.y
                    rows[k + 2] = p.z
                elif math.isinf(p.x) or math.isinf(p.y) or math.isinf(p.z):
                    rows[0] = math.inf  # a joint we do not use, still bad data
            if ignored:
                with self._lock:
                    self.stats.ignored += ignored
            if not bodies:
                self._count("no_body")
                continue
            body = min(bodies)
            self.stats.ignored += len(bodies) - 1
            t = stamp if stamp else t_ns  # a zero header stamp: the bag's receive time
            if t <= last:
                self._count("out_of_order")
                continue
            # The driver publishes metres (the SDK's millimetres / 1000): the adapter's
            # metre path, without the mm round trip. Skeleton refuses infinity itself
            # (one numpy test instead of a Python loop over every coordinate).
            try:
                sk = azure_kinect_from_rows(bodies[body], timestamp=t * 1e-9)
            except ValueError:
                self._bad(SkeletonFormatError(f"{where}: marker position not finite"))
                continue
            last = t
            yield sk, f"{where} (body {body})"
