"""The CAN mapping of protocol/SPEC.md section 7, host side.

:class:`CanDecoder` turns the glove's CAN frames back into the very messages the serial
link carries (``Sample``, ``Status``, ``Identify``, ``Ack``, ``Nack`` of
``ergoglove.protocol``), so that the glove stream, the device API, recording and replay
work unchanged over CAN. :func:`command_frames` splits a host command into COMMAND
frames. Frames are plain ``(arbitration_id, data)`` pairs here; python-can's ``Message``
is handled by the transport, so this module has no dependency on the bus library.

Written by hand because it *is* the protocol: no library knows this mapping (cantools
decodes single frames through protocol/ergoglove.dbc, but not the pairing of a sample's
three frames or the segmented answers; the tests check that both agree).
"""

from __future__ import annotations

import math
import struct
from dataclasses import asdict, dataclass

from ergoglove.protocol import (
    Ack,
    Flag,
    Identify,
    Message,
    Nack,
    Sample,
    SampleSensor,
    SensorInfo,
    SensorStatus,
    Status,
)

F_COMMAND, F_RESPONSE, F_QUAT_HAND, F_QUAT_FOREARM, F_TIME = 1, 2, 3, 4, 5
F_STATUS_GLOVE, F_STATUS_HAND, F_STATUS_FOREARM, F_IDENTIFY = 6, 7, 8, 9
NODE_MIN, NODE_MAX = 1, 127
ACK, NACK = 0x04, 0x05
C_IDENTIFY, C_WRITE_OFFSETS, C_READ_OFFSETS = 0x81, 0x87, 0x86
C_SAVE_OFFSETS, C_GET_STATUS = 0x88, 0x8A
OFFSETS_LEN = 22
QUAT_ONE_SQ = 16384 * 16384

_QUAT = struct.Struct("<3hBB")
_TIME = struct.Struct("<HIBB")
_STATUS_GLOVE = struct.Struct("<IHBB")
_STATUS_SENSOR = struct.Struct("<5BHB")


def can_id(function: int, node: int) -> int:
    """SPEC 7.1: ``id = function << 7 | node``."""
    return function << 7 | node


def check_node(node: int) -> int:
    if not isinstance(node, int) or not NODE_MIN <= node <= NODE_MAX:
        raise ValueError(f"CAN node id must be {NODE_MIN}..{NODE_MAX}, not {node!r}")
    return node


def restore_w(x: int, y: int, z: int) -> int:
    """SPEC 7.2: the sender made ``w >= 0``; ``w`` follows from the unit norm."""
    return round(math.sqrt(max(0, QUAT_ONE_SQ - x * x - y * y - z * z)))


@dataclass
class CanCounters:
    """What the CAN side saw, beside the serial receiver's counters."""

    frames: int = 0          # glove frames of our node accepted
    foreign: int = 0         # other ids (other nodes, other devices): ignored
    malformed: int = 0       # our ids with a wrong DLC or contents: dropped
    samples: int = 0         # samples released
    lost_quat: int = 0       # samples released with a quaternion frame missing
    lost_time: int = 0       # samples released without their TIME frame
    incomplete: int = 0      # status/identify/answer sequences abandoned part-way
    error_frames: int = 0    # CAN error frames reported by the interface
    bus_errors: int = 0      # exceptions from the interface (bus-off, adapter errors)

    def copy(self) -> CanCounters:
        return CanCounters(**asdict(self))


class _PendingSample:
    __slots__ = ("seq8", "quat", "time")

    def __init__(self, seq8: int) -> None:
        self.seq8 = seq8
        self.quat: list[tuple[int, int, int, int, int] | None] = [None, None]  # w,x,y,z,flags
        self.time: tuple[int, int, int, int] | None = None


class CanDecoder:
    """Frames of one glove (node id) in; protocol messages out. Never raises on bus data.

    Call :meth:`expect` for each command sent, so that multi-frame answers are assembled
    into the single ``Ack`` the serial link would give (SPEC 7.4).
    """

    def __init__(self, node: int, period_us: int = 10_000) -> None:
        self.node = check_node(node)
        self.counters = CanCounters()
        self._period_us = period_us
        self._pending: _PendingSample | None = None
        self._last_seq: int | None = None
        self._last_t: int | None = None
        self._status: list[bytes | None] = [None, None, None]
        self._identify: dict[int, bytes] = {}
        self._identify_ack: Ack | None = None    # ACK of IDENTIFY waiting for its pages
        self._status_ack: Ack | None = None      # ACK of GET_STATUS waiting for its frames
        self._offsets: dict[tuple[int, int], dict[int, bytes]] = {}  # (token, sensor)
        self._both: set[int] = set()             # tokens of SAVE_OFFSETS for both sensors
        self._both_parts: dict[int, dict[int, bytes]] = {}

    # ---- commands going out ---------------------------------------------------------

    def expect(self, command: int, token: int, body: bytes) -> None:
        """A command was sent: remember what its answer will look like."""
        if command == C_SAVE_OFFSETS and len(body) >= 2 and body[1] == 0xFF:
            self._both.add(token)

    # ---- frames coming in -----------------------------------------------------------

    def feed(self, arbitration_id: int, data: bytes) -> list[Message]:
        if arbitration_id & 0x7F != self.node or arbitration_id > 0x7FF:
            self.counters.foreign += 1
            return []
        function = arbitration_id >> 7
        handler = self._HANDLERS.get(function)
        if handler is None:  # COMMAND frames (another host) and unassigned functions
            self.counters.foreign += 1
            return []
        out: list[Message] = []
        if handler(self, bytes(data), out):
            self.counters.frames += 1
        else:
            self.counters.malformed += 1
        return out

    def flush(self) -> list[Message]:
        """Release a sample still waiting (at the end of a log, or on a long silence)."""
        out: list[Message] = []
        self._release(out)
        return out

    # ---- samples (SPEC 7.2) -----------------------------------------------------------

    def _quat(self, k: int, data: bytes, out: list[Message]) -> bool:
        if len(data) != 8 or data[7] & 0xF0:
            return False
        x, y, z, seq8, flags = _QUAT.unpack(data)
        p = self._slot(seq8, out)
        if flags & Flag.VALID:
            p.quat[k] = (restore_w(x, y, z), x, y, z, flags)
        else:
            p.quat[k] = (0, 0, 0, 0, flags)  # SPEC 3.1: ignore the quaternion when not valid
        return True

    def _quat_hand(self, data: bytes, out: list[Message]) -> bool:
        return self._quat(0, data, out)

    def _quat_forearm(self, data: bytes, out: list[Message]) -> bool:
        return self._quat(1, data, out)

    def _time(self, data: bytes, out: list[Message]) -> bool:
        if len(data) != 8:
            return False
        seq, t_us, ch, cf = _TIME.unpack(data)
        p = self._slot(seq & 0xFF, out)
        p.time = (seq, t_us, ch, cf)
        self._release(out)  # TIME is the last frame of a sample
        return True

    def _slot(self, seq8: int, out: list[Message]) -> _PendingSample:
        p = self._pending
        if p is not None and p.seq8 != seq8:
            self._release(out)  # frames of a later sample: the earlier one is done
            p = None
        if p is None:
            p = self._pending = _PendingSample(seq8)
        return p

    def _release(self, out: list[Message]) -> None:
        p = self._pending
        if p is None:
            return
        self._pending = None
        c = self.counters
        if p.time is not None:
            seq, t_us, ch, cf = p.time
            if self._last_seq is not None and self._last_t is not None:
                dseq = (seq - self._last_seq) & 0xFFFF
                if 0 < dseq < 100:
                    self._period_us = ((t_us - self._last_t) & 0xFFFFFFFF) // dseq or 1
        else:
            c.lost_time += 1
            base = self._last_seq if self._last_seq is not None else p.seq8
            dseq = (p.seq8 - base) & 0xFF or (0x100 if self._last_seq is not None else 0)
            seq = (base + dseq) & 0xFFFF
            last_t = self._last_t if self._last_t is not None else 0
            t_us = (last_t + dseq * self._period_us) & 0xFFFFFFFF  # estimated
            ch = cf = 0
        sensors = []
        for k, cal in ((0, ch), (1, cf)):
            q = p.quat[k]
            if q is None:
                c.lost_quat += 1
                sensors.append(SampleSensor((0, 0, 0, 0), 0, 0))
            else:
                w, x, y, z, flags = q
                sensors.append(SampleSensor((w, x, y, z), cal if flags & Flag.VALID else 0,
                                            flags))
        self._last_seq, self._last_t = seq, t_us
        c.samples += 1
        out.append(Sample(seq, t_us, (sensors[0], sensors[1])))

    # ---- status and identify (SPEC 7.3) -------------------------------------------------

    def _status_part(self, k: int, data: bytes, out: list[Message]) -> bool:
        if len(data) != 8:
            return False
        if k == 0:
            if any(part is not None for part in self._status):
                self.counters.incomplete += 1
            self._status = [data, None, None]
            return True
        if self._status[0] is None or self._status[k] is not None or (
                k == 2 and self._status[1] is None):
            self.counters.incomplete += 1
            self._status = [None, None, None]
            return True  # a well-formed frame whose companions were lost
        self._status[k] = data
        if k == 2:
            st = self._build_status()
            self._status = [None, None, None]
            out.append(st)
            if self._status_ack is not None:
                a, self._status_ack = self._status_ack, None
                out.append(Ack(a.token, a.command, st.body()))
        return True

    def _build_status(self) -> Status:
        g, h, f = self._status
        assert g is not None and h is not None and f is not None
        uptime, dropped, rx_errors, streaming = _STATUS_GLOVE.unpack(g)
        sensors = []
        for d in (h, f):
            sys_status, sys_err, st_ds, opr, calib, i2c, reinit = _STATUS_SENSOR.unpack(d)
            sensors.append(SensorStatus(sys_status, sys_err, st_ds & 0x0F, opr, calib,
                                        st_ds >> 4, i2c, reinit))
        return Status(uptime, dropped, rx_errors, streaming, (sensors[0], sensors[1]))

    def _status_glove(self, data: bytes, out: list[Message]) -> bool:
        return self._status_part(0, data, out)

    def _status_hand(self, data: bytes, out: list[Message]) -> bool:
        return self._status_part(1, data, out)

    def _status_forearm(self, data: bytes, out: list[Message]) -> bool:
        return self._status_part(2, data, out)

    def _identify_page(self, data: bytes, out: list[Message]) -> bool:
        if len(data) != 8 or data[0] > 7:
            return False
        page = data[0]
        if page == 0:
            if self._identify:
                self.counters.incomplete += 1
            self._identify = {}
        elif page not in (1, 2) and 1 not in self._identify:
            self._identify = {}
            self.counters.incomplete += 1
            return True
        self._identify[page] = data
        p1 = self._identify.get(1)
        if 0 in self._identify and p1 is not None and 2 in self._identify:
            name_len = p1[5]
            if name_len > 32:
                self._identify = {}
                return False
            need = 3 + (name_len + 6) // 7
            if all(p in self._identify for p in range(3, need)):
                msg = self._build_identify(name_len, need)
                self._identify = {}
                out.append(msg)
                if self._identify_ack is not None:
                    a, self._identify_ack = self._identify_ack, None
                    out.append(Ack(a.token, a.command, msg.body()))
        return True

    def _build_identify(self, name_len: int, need: int) -> Identify:
        p0, p1, p2 = self._identify[0], self._identify[1], self._identify[2]
        name = b"".join(self._identify[p][1:8] for p in range(3, need))[:name_len]
        rate = p0[5] | p0[6] << 8
        return Identify((p0[1], p0[2], p0[3]), p0[4], rate, p0[7],
                        (SensorInfo(p1[1], p1[2] | p1[3] << 8, p1[4]),
                         SensorInfo(p2[1], p2[2] | p2[3] << 8, p2[4])),
                        name.decode("ascii", "replace"))

    # ---- answers (SPEC 7.4) -----------------------------------------------------------

    def _response(self, data: bytes, out: list[Message]) -> bool:
        if len(data) < 3:
            return False
        kind, token, command = data[0], data[1], data[2]
        if kind == NACK:
            if len(data) != 5:
                return False
            self._both.discard(token)
            out.append(Nack(token, command, data[3], data[4]))
            return True
        if kind != ACK:
            return False
        if len(data) == 3:
            ack = Ack(token, command, b"")
            if command == C_IDENTIFY:
                self._identify_ack = ack       # completed by the IDENTIFY pages
            elif command == C_GET_STATUS:
                self._status_ack = ack         # completed by the STATUS frames
            else:
                out.append(ack)
            return True
        if command not in (C_READ_OFFSETS, C_SAVE_OFFSETS) or len(data) < 6:
            return False
        sensor, seg = data[3], data[4]
        if sensor > 1 or seg > 7 or len(data) != (6 if seg == 7 else 8):
            return False
        parts = self._offsets.setdefault((token, sensor), {})
        parts[seg] = data[5:]
        if len(parts) == 8:
            offsets = b"".join(parts[i] for i in range(8))[:OFFSETS_LEN]
            del self._offsets[(token, sensor)]
            if token in self._both:
                got = self._both_parts.setdefault(token, {})
                got[sensor] = offsets
                if len(got) == 2:
                    self._both.discard(token)
                    del self._both_parts[token]
                    out.append(Ack(token, command, b"\xff" + got[0] + got[1]))
            else:
                out.append(Ack(token, command, bytes([sensor]) + offsets))
        return True

    _HANDLERS = {
        F_RESPONSE: _response, F_QUAT_HAND: _quat_hand, F_QUAT_FOREARM: _quat_forearm,
        F_TIME: _time, F_STATUS_GLOVE: _status_glove, F_STATUS_HAND: _status_hand,
        F_STATUS_FOREARM: _status_forearm, F_IDENTIFY: _identify_page,
    }


def command_frames(node: int, command: int, body: bytes) -> list[tuple[int, bytes]]:
    """A host command (type + serial body, token first) as COMMAND frames (SPEC 7.4)."""
    cid = can_id(F_COMMAND, check_node(node))
    if command != C_WRITE_OFFSETS:
        data = bytes([command]) + body
        if len(data) > 8:
            raise ValueError(f"command 0x{command:02x} body too long for one CAN frame")
        return [(cid, data)]
    if len(body) != 2 + OFFSETS_LEN:
        raise ValueError("WRITE_OFFSETS needs token, sensor and 22 offset bytes")
    token, sensor, offs = body[0], body[1], body[2:]
    return [(cid, bytes([command, token, sensor, seg]) + offs[4 * seg:4 * seg + 4])
            for seg in range(6)]
