"""CAN decoding figures: frames and samples per second through python-can, against the
serial path measured in the same run, and against the bus's physical limit.

    python bench/bench_can.py [--json bench/results.json]

Paths measured, all on one core, with the same 20 000 synthetic samples:
  serial      wire bytes -> Receiver (the serial decoder): the baseline
  can-decode  python-can Messages -> CanDecoder -> serial frames -> Receiver
  can-bus     the same through a python-can virtual bus (send + recv + decode)
The bus limit: 1 Mbit/s, 135 bits per 8-byte frame with worst-case stuffing (SPEC 7.5),
3 frames per sample.
"""

from __future__ import annotations

import struct
import sys
import time
from pathlib import Path

import can

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "host"))
from common import Figure, json_arg, report  # noqa: E402
from ergoglove.canbus.transport import _CanGateway  # noqa: E402
from ergoglove.protocol import Receiver, Sample, SampleSensor, encode_message  # noqa: E402

N = 20_000
NODE = 1
BUS_LIMIT_SAMPLES = 1_000_000 / 135 / 3


def samples() -> list[Sample]:
    out = []
    for i in range(N):
        q = (16000 - i % 300, i % 1000, -(i % 700), 1200)
        out.append(Sample(i & 0xFFFF, i * 10_000 & 0xFFFFFFFF,
                          (SampleSensor(q, 0xFF, 1), SampleSensor(q, 0xFC, 1))))
    return out


def can_messages(ss: list[Sample]) -> list[can.Message]:
    msgs = []
    for s in ss:
        for k, sen in enumerate(s.sensors):
            w, x, y, z = sen.quat
            msgs.append(can.Message(arbitration_id=(3 + k) << 7 | NODE, is_extended_id=False,
                                    data=struct.pack("<3hBB", x, y, z, s.seq & 0xFF, 1)))
        msgs.append(can.Message(arbitration_id=5 << 7 | NODE, is_extended_id=False,
                                data=struct.pack("<HIBB", s.seq, s.t_us, 0xFF, 0xFC)))
    return msgs


def count_samples(rx: Receiver, data: bytes) -> int:
    return sum(isinstance(m, Sample) for m in rx.feed(data))


def serial_path(ss: list[Sample]) -> float:
    wire = b"".join(encode_message(s) for s in ss)
    rx = Receiver(synchronised=True)
    t = time.perf_counter()
    n = sum(count_samples(rx, wire[i:i + 4096]) for i in range(0, len(wire), 4096))
    dt = time.perf_counter() - t
    assert n == N
    return N / dt


def can_decode_path(msgs: list[can.Message]) -> float:
    gw = _CanGateway(NODE)
    rx = Receiver(synchronised=True)
    t = time.perf_counter()
    n = 0
    for i, m in enumerate(msgs):
        gw.on_frame(m)
        if i % 300 == 299:
            n += count_samples(rx, gw.read(0))
    n += count_samples(rx, gw.read(0))
    dt = time.perf_counter() - t
    assert n == N, n
    return N / dt


def can_bus_path(msgs: list[can.Message]) -> float:
    channel = f"bench-{time.monotonic_ns()}"
    tx = can.Bus(interface="virtual", channel=channel)
    rxbus = can.Bus(interface="virtual", channel=channel)
    gw = _CanGateway(NODE)
    rx = Receiver(synchronised=True)
    t = time.perf_counter()
    n = 0
    for i in range(0, len(msgs), 300):
        for m in msgs[i:i + 300]:
            tx.send(m)
        while (m := rxbus.recv(0)) is not None:
            gw.on_frame(m)
        n += count_samples(rx, gw.read(0))
    dt = time.perf_counter() - t
    tx.shutdown()
    rxbus.shutdown()
    assert n == N, n
    return N / dt


def main() -> int:
    ss = samples()
    msgs = can_messages(ss)
    serial = serial_path(ss)
    decode = can_decode_path(msgs)
    bus = can_bus_path(msgs)
    cmd = "python bench/bench_can.py"
    report([
        Figure("CAN: samples/s decoded (python-can Messages -> glove messages)", decode,
               "samples/s", "serial decoder, same samples", serial, "higher", cmd),
        Figure("CAN: samples/s through a python-can virtual bus and the decoder", bus,
               "samples/s", "serial decoder, same samples", serial, "higher", cmd),
        Figure("CAN: decoder throughput against a full 1 Mbit/s bus", decode, "samples/s",
               "1 Mbit/s bus full of sample frames (worst-case stuffing)",
               BUS_LIMIT_SAMPLES, "higher", cmd),
    ], json_arg())
    print(f"(frames/s decoded: {decode * 3:,.0f}; bus limit {BUS_LIMIT_SAMPLES * 3:,.0f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
