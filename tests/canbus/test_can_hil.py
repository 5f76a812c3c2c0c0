"""Hardware-in-the-loop over CAN: the firmware built for the host (build/glove-sim) serves
its CAN side as a SLCAN adapter on a pty, and the host talks to it through python-can,
directly (``slcan``) and through a bridge onto python-can's ``virtual`` bus."""

from __future__ import annotations

import os
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from ergoglove.canbus import CanLogTransport, CanTransport
from ergoglove.device import Device
from ergoglove.protocol import Nack, Offsets, encode_wire
from ergoglove.stream import GloveSample, GloveStream

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "build" / "glove-sim"


@pytest.fixture(scope="module")
def slcan_bus(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """Two simulated gloves (nodes 1 and 2) behind one SLCAN adapter; yields its path."""
    if not SIM.exists():
        subprocess.run(["make", "-s", "glove-sim"], cwd=ROOT, check=True)
    link = tmp_path_factory.mktemp("can") / "slcan"
    proc = subprocess.Popen([str(SIM), "--pty", "--slcan", "--gloves", "2", "--link",
                             str(link)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    first = proc.stdout.readline()
    assert "SLCAN" in first, first
    try:
        yield str(link)
    finally:
        proc.terminate()
        proc.wait(5)


def collect(stream: GloveStream, n: int, timeout: float) -> list[GloveSample]:
    got: list[GloveSample] = []
    done = threading.Event()

    def on(s: GloveSample) -> None:
        if s.hand.valid and s.forearm.valid:
            got.append(s)
            if len(got) >= n:
                done.set()

    remove = stream.add_sample_callback(on)
    assert done.wait(timeout), f"only {len(got)} valid samples in {timeout} s"
    remove()
    return got[:n]


def test_slcan_stream_commands_and_two_gloves_kept_apart(slcan_bus: str) -> None:
    # python-can's slcan interface on the pty, two transports sharing it is not possible
    # (one serial port), so the two nodes are read one after the other.
    for node in (1, 2):
        t = CanTransport("slcan", slcan_bus, 500_000, node=node)
        stream = GloveStream(t, stale_after=0.2).start()
        dev = Device(stream, timeout=1.0)
        try:
            samples = collect(stream, 150, 6.0)
            pairs = zip(samples, samples[1:], strict=False)
            assert all((b.seq - a.seq) % 65536 == 1 for a, b in pairs)
            ident = dev.identify()
            assert ident.node_id == node and ident.board_name == "glove-sim"
            # offsets over CAN: 6 command segments out, 8 answer segments back
            offs = Offsets.from_bytes(bytes(range(30 + node, 52 + node)))
            dev.write_offsets("forearm", offs)
            assert dev.read_offsets("forearm") == offs
            # a command the glove must refuse (the host API would not even send it):
            # SET_RATE 0 Hz goes out as a raw frame and comes back as NACK BAD_VALUE
            nacks: list[Nack] = []

            def on_message(m: object, _t: float, nacks: list[Nack] = nacks) -> None:
                if isinstance(m, Nack):
                    nacks.append(m)

            stream.add_message_callback(on_message)
            stream.send(encode_wire(0x84, bytes([99, 0, 0])))
            deadline = time.monotonic() + 2
            while not nacks and time.monotonic() < deadline:
                time.sleep(0.01)
            assert nacks and (nacks[0].token, nacks[0].command) == (99, 0x84)
            assert nacks[0].error_name == "BAD_VALUE"
        finally:
            stream.close()
        assert t.counters.malformed == 0
        assert t.counters.foreign > 0  # the other glove's frames were on the bus too


class Bridge:
    """Forwards frames between the SLCAN adapter and a python-can virtual channel, the way
    a gateway joins two buses. Lets tests inject frames on the virtual side."""

    def __init__(self, slcan_path: str, channel: str) -> None:
        self.a = can.Bus(interface="slcan", channel=slcan_path, bitrate=500_000)
        self.b = can.Bus(interface="virtual", channel=channel)
        self.stop = threading.Event()
        self.threads = [threading.Thread(target=self._pump, args=(self.a, self.b), daemon=True),
                        threading.Thread(target=self._pump, args=(self.b, self.a), daemon=True)]
        for th in self.threads:
            th.start()

    def _pump(self, src: can.BusABC, dst: can.BusABC) -> None:
        while not self.stop.is_set():
            m = src.recv(0.05)
            if m is not None and not m.is_error_frame:
                dst.send(m)

    def close(self) -> None:
        self.stop.set()
        for th in self.threads:
            th.join(2)
        self.a.shutdown()
        self.b.shutdown()


def test_virtual_bus_errors_malformed_frames_and_capture(slcan_bus: str,
                                                         tmp_path: Path) -> None:
    channel = f"ergoglove-{os.getpid()}"
    bridge = Bridge(slcan_bus, channel)
    injector = can.Bus(interface="virtual", channel=channel)
    captures = [tmp_path / f"run.{ext}" for ext in ("blf", "asc", "log")]
    transports = [CanTransport("virtual", channel, node=1, capture=captures[0])]
    try:
        stream = GloveStream(transports[0], stale_after=0.2).start()
        before = collect(stream, 50, 6.0)
        # error frames and a malformed glove frame: reported, not fatal
        for _ in range(3):
            injector.send(can.Message(is_error_frame=True, arbitration_id=0))
        injector.send(can.Message(arbitration_id=(3 << 7) | 1, data=b"\x01\x02",
                                  is_extended_id=False))
        after = collect(stream, 50, 6.0)
        assert after[0].index > before[-1].index
        c = transports[0].counters
        assert c.error_frames == 3 and c.malformed == 1
        stream.close()
    finally:
        injector.shutdown()
        bridge.close()
    # the capture plays back through the same pipeline, and converts to other formats
    with can.LogReader(str(captures[0])) as reader, can.Logger(str(captures[1])) as w1, \
            can.Logger(str(captures[2])) as w2:
        for m in reader:
            w1.on_message_received(m)
            w2.on_message_received(m)
    counts = []
    for path in captures:
        t = CanLogTransport(path, node=1)
        stream = GloveStream(t, synchronised=True).start()
        stream.wait_ended(10)
        counts.append(stream.stats.received)
        assert t.counters.malformed == 1  # the injected frame is in the capture too
        stream.close()
    assert counts[0] >= 100 and counts.count(counts[0]) == 3, counts


class FlakyTransport(CanTransport):
    """A bus that fails once, as a bus-off or an unplugged adapter does."""

    failed = False

    def _connect(self) -> can.BusABC:
        bus = super()._connect()
        if FlakyTransport.failed:
            return bus
        original = bus.recv
        calls = {"n": 0}

        def recv(timeout: float | None = None) -> can.Message | None:
            calls["n"] += 1
            if calls["n"] == 40 and not FlakyTransport.failed:
                FlakyTransport.failed = True
                raise can.CanOperationError("bus-off")
            return original(timeout)

        bus.recv = recv  # type: ignore[method-assign]
        return bus


def test_bus_off_is_reported_and_the_stream_resumes(slcan_bus: str) -> None:
    t = FlakyTransport("slcan", slcan_bus, 500_000, node=2)
    stream = GloveStream(t, stale_after=0.2).start()
    try:
        collect(stream, 20, 6.0)
        deadline = time.monotonic() + 5
        while not FlakyTransport.failed and time.monotonic() < deadline:
            time.sleep(0.01)
        assert FlakyTransport.failed
        collect(stream, 100, 8.0)  # it came back by itself
        assert t.counters.bus_errors == 1
    finally:
        stream.close()


def test_cli_stream_and_identify_over_can(slcan_bus: str) -> None:
    import json
    import sys
    run = [sys.executable, "-m", "ergoglove.cli"]
    r = subprocess.run(run + ["stream", "--can", f"slcan:{slcan_bus}", "--node", "2",
                              "--bitrate", "500000", "--count", "40", "--json"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert len(lines) == 40 and "gaps 0" in r.stderr
    r = subprocess.run(run + ["identify", "--can", f"slcan:{slcan_bus}", "--node", "1"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "node id    1" in r.stdout, r.stdout + r.stderr
    for bad, msg in ((["--node", "0"], "--node must be 1..127"),
                     (["--port", "loop://"], "either --port or --can")):
        r = subprocess.run(run + ["stream", "--can", f"slcan:{slcan_bus}", *bad],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode != 0 and msg in r.stderr and "Traceback" not in r.stderr
