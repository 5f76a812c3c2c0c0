"""The live UDP feed on a real socket: good frames arrive in order, garbage is counted
and dropped, the queue drops the oldest, iteration ends on timeout or close."""

from __future__ import annotations

import json
import socket
import threading
import time

import numpy as np
import pytest
from skeleton_helpers import native, tracker_joints

from ergoglove.ergonomics.skeleton import MirroredSkeletonError
from ergoglove.skeleton_sources import (
    RawFrame,
    SkeletonSourceError,
    encode_json_frame,
    open_source,
)
from ergoglove.skeleton_sources.udp import UdpSource

GARBAGE = [b"", b"hello", b"\xff\xfe\x00", b"[1,2,3]", b"{}", b'{"t": 1}',
           json.dumps({"t": 0.5, "source": "ergoglove", "units": "m",
                       "joints": {"neck": [0, float("nan"), 0]}}).encode(),
           b"{" * 70000]


def sender() -> socket.socket:
    return socket.socket(socket.AF_INET, socket.SOCK_DGRAM)


def wait_for(pred, timeout: float = 5.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def test_good_and_garbage_datagrams_counted_exactly() -> None:
    with open_source("udp://127.0.0.1:0?handedness=raise") as src:
        assert isinstance(src, UdpSource) and src.address is not None
        tx = sender()
        good = [native(1.0 + i / 30, flex=0.05 * i) for i in range(10)]
        sent = 0
        for i, sk in enumerate(good):
            tx.sendto(encode_json_frame(sk).encode(), src.address)
            if i < len(GARBAGE) - 1:  # the oversized one cannot be sent as one datagram
                tx.sendto(GARBAGE[i], src.address)
                sent += 1
            # A tracker-named frame, too: any SDK can send its own names.
        tx.sendto(json.dumps({"t": 5.0, "source": "azure_kinect", "units": "mm",
                              "joints": tracker_joints("azure_kinect", scale=1000.0),
                              "x_frame": 7}).encode(), src.address)
        got = [src.recv(timeout=2.0) for _ in range(11)]
        assert all(g is not None for g in got)
        for a, b in zip(good, got[:10], strict=True):
            np.testing.assert_array_equal(a.positions, b.positions)  # type: ignore[union-attr]
            assert float(a.timestamp) == float(b.timestamp)  # type: ignore[union-attr]
        assert got[10].source == "azure_kinect"  # type: ignore[union-attr]
        wait_for(lambda: src.datagrams == 11 + sent)
        assert src.stats.bad == sent and src.stats.frames == 11
        assert src.stats.dropped == 0 and src.stats.out_of_order == 0
        assert "udp datagram" in src.stats.last_error
        assert src.recv(timeout=0.05) is None  # nothing more: a timeout, not an error
        tx.close()


def test_queue_drops_oldest_and_late_datagrams() -> None:
    with UdpSource("127.0.0.1", 0, queue_size=3, handedness="off") as src:
        tx = sender()
        for i in range(8):
            tx.sendto(encode_json_frame(native(float(i))).encode(), src.address)
        wait_for(lambda: src.datagrams == 8)
        assert src.pending == 3 and src.stats.dropped == 5
        # A late (older) frame is dropped; a big jump back is a restarted sender.
        tx.sendto(encode_json_frame(native(6.5)).encode(), src.address)
        tx.sendto(encode_json_frame(native(0.0)).encode(), src.address)
        wait_for(lambda: src.datagrams == 10)
        assert src.stats.out_of_order == 1
        ts = [float(f.timestamp) for f in src.frames(timeout=0.1)]
        assert ts == [6.0, 7.0, 0.0]
        tx.close()


def test_iteration_ends_on_close_from_another_thread() -> None:
    src = UdpSource("127.0.0.1", 0).open()
    threading.Timer(0.2, src.close).start()
    t0 = time.monotonic()
    assert list(src) == []
    assert time.monotonic() - t0 < 2.0 and src.ended


def test_handedness_applies_to_live_frames() -> None:
    with open_source("udp://127.0.0.1:0", handedness="drop") as src:
        tx = sender()
        tx.sendto(encode_json_frame(native(0.0, mirrored=True)).encode(), src.address)
        tx.sendto(encode_json_frame(native(0.1)).encode(), src.address)
        got = list(src.frames(timeout=0.5))
        assert len(got) == 1 and src.stats.mirrored == 1
        tx.close()
    with open_source("udp://127.0.0.1:0") as src:
        tx = sender()
        raw = RawFrame(0.0, "openni", "m", tracker_joints("openni", mirrored=True))
        tx.sendto(encode_json_frame(raw).encode(), src.address)
        with pytest.raises(MirroredSkeletonError, match="udp datagram 1 from 127.0.0.1"):
            src.recv(timeout=2.0)
        tx.close()


def test_bind_errors_and_bad_specs() -> None:
    with UdpSource("127.0.0.1", 0) as a, \
            pytest.raises(SkeletonSourceError, match="cannot listen on 127.0.0.1"):
        UdpSource("127.0.0.1", a.address[1]).open()  # type: ignore[index]
    with pytest.raises(SkeletonSourceError, match="port must be a number"):
        open_source("udp://127.0.0.1:five")
    with pytest.raises(SkeletonSourceError, match="queue size must be >= 1"):
        open_source("udp://127.0.0.1:0?queue=0")
    with pytest.raises(SkeletonSourceError, match="port must be 0..65535"):
        open_source("udp://127.0.0.1:70000")
    s = open_source("udp://:6001")
    assert (s.host, s.port) == ("127.0.0.1", 6001)  # type: ignore[attr-defined]
