"""Frame layer of protocol/SPEC.md section 1: CRC, COBS, frame encoding and the
incremental receiver of section 1.3 (rules 1-5; rules 6-8 live in ``receiver``).

CRC-16/IBM-3740 is exactly ``binascii.crc_hqx`` (poly 0x1021, no reflection, no xor-out)
started at 0xFFFF, so no hand-written CRC is needed.

COBS: the ``cobs`` package on PyPI (pinned 1.2.2, a C extension) implements exactly
SPEC's variant (checked against vectors/cobs.json, including the "no code byte after a
final 0xFF block" rule) and is what runs. The ~20-line pure-Python codec below is kept
as the fallback for a platform where the extension does not build, and both are tested
against the vectors.
"""

from __future__ import annotations

import binascii
import struct
from collections.abc import Callable
from dataclasses import asdict, dataclass

VERSION = 1
FRAME_MAX = 256  # version + type + body + crc
BODY_MAX = FRAME_MAX - 4
ENCODED_MAX = 258  # COBS of a 256-byte frame, without the delimiter
DELIMITER = b"\x00"


def crc16(data: bytes | bytearray | memoryview, init: int = 0xFFFF) -> int:
    """CRC-16/IBM-3740 (CCITT-FALSE) of ``data`` (SPEC 1.4)."""
    return binascii.crc_hqx(data, init)


def cobs_encode_py(data: bytes | bytearray) -> bytes:
    """COBS-encode ``data`` as SPEC 1.2 fixes it (no delimiter appended)."""
    data = bytes(data)
    out = bytearray()
    start = 0
    n = len(data)
    while True:
        z = data.find(0, start, start + 254)  # next zero within one block's reach
        if z < 0:
            end = min(start + 254, n)
            block = data[start:end]
            if len(block) == 254:
                out.append(0xFF)
                out += block
                start = end
                if start >= n:
                    return bytes(out)  # data ended after a full block: no code byte
                continue
            out.append(len(block) + 1)
            out += block
            return bytes(out)
        out.append(z - start + 1)
        out += data[start:z]
        start = z + 1


def cobs_decode_py(enc: bytes | bytearray) -> bytes | None:
    """Decode one COBS run (no delimiter); ``None`` if it does not decode (SPEC 1.2)."""
    out = bytearray()
    i = 0
    n = len(enc)
    while i < n:
        c = enc[i]
        j = i + c
        if c == 0 or j > n:
            return None
        out += enc[i + 1 : j]
        i = j
        if c != 0xFF and i < n:
            out.append(0)
    return bytes(out)


try:  # pragma: no cover - depends on the environment
    from cobs import cobs as _cobs_pkg

    def _cobs_decode_pkg(enc: bytes | bytearray) -> bytes | None:
        try:
            return _cobs_pkg.decode(enc)
        except _cobs_pkg.DecodeError:
            return None

    cobs_encode: Callable[[bytes | bytearray], bytes] = _cobs_pkg.encode
    cobs_decode: Callable[[bytes | bytearray], bytes | None] = _cobs_decode_pkg
    COBS_IMPL = "cobs-package"
except ImportError:  # pragma: no cover
    cobs_encode = cobs_encode_py
    cobs_decode = cobs_decode_py
    COBS_IMPL = "python"


_CRC = struct.Struct("<H")


def encode_frame(ftype: int, body: bytes | bytearray = b"", version: int = VERSION) -> bytes:
    """The unencoded frame: version, type, body, CRC (SPEC 1)."""
    if len(body) > BODY_MAX:
        raise ValueError(f"body of {len(body)} bytes exceeds {BODY_MAX}")
    head = bytes((version, ftype)) + bytes(body)
    return head + _CRC.pack(crc16(head))


def wire(frame: bytes) -> bytes:
    """COBS-encode a frame and append the delimiter: the bytes sent on the link."""
    return cobs_encode(frame) + DELIMITER


def encode_wire(ftype: int, body: bytes | bytearray = b"", version: int = VERSION) -> bytes:
    return wire(encode_frame(ftype, body, version))


@dataclass
class DecoderCounters:
    """The counters of SPEC 1.3, exactly."""

    frames: int = 0
    crc_errors: int = 0
    truncated: int = 0
    oversize: int = 0
    bad_version: int = 0
    unknown_type: int = 0
    malformed: int = 0
    dropped_bytes: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    def copy(self) -> DecoderCounters:
        return DecoderCounters(**asdict(self))

    @property
    def errors(self) -> int:
        """Runs rejected by any rule 2-7."""
        return (self.crc_errors + self.truncated + self.oversize + self.bad_version
                + self.unknown_type + self.malformed)


class FrameDecoder:
    """Incremental receiver for SPEC 1.3 rules 1-5 plus synchronisation.

    ``feed(data)`` accepts any chunk (one byte or megabytes) and returns the frames that
    passed framing, CRC and version, as ``(type, body)`` pairs. It never raises on wire
    data and holds at most ``ENCODED_MAX + 1`` bytes between calls. Rules 6-7 are applied
    by the caller, which reports them through :meth:`reject` so that all counters and
    ``dropped_bytes`` stay in one place.
    """

    __slots__ = ("counters", "synchronised", "_buf", "_run_len", "framing_dropped_bytes")

    def __init__(self, synchronised: bool = False, counters: DecoderCounters | None = None):
        self.counters = counters if counters is not None else DecoderCounters()
        self.synchronised = synchronised
        self._buf = bytearray()  # the pending run, capped at ENCODED_MAX + 1 bytes
        self._run_len = 0  # its true length (it may be longer than what is kept)
        self.framing_dropped_bytes = 0  # dropped by rules 2-5 and synchronisation

    def resync(self) -> None:
        """Forget the pending run and wait for the next delimiter (a new connection)."""
        self._buf.clear()
        self._run_len = 0
        self.synchronised = False

    @property
    def pending(self) -> int:
        """Bytes of the current, not yet delimited run."""
        return self._run_len

    def reject(self, counter: str, encoded_len: int) -> None:
        """Count a framed run rejected by rules 6-7 (``unknown_type`` or ``malformed``)."""
        c = self.counters
        setattr(c, counter, getattr(c, counter) + 1)
        c.dropped_bytes += encoded_len

    def feed(self, data: bytes | bytearray | memoryview) -> list[tuple[int, bytes, int]]:
        """Consume ``data``; return ``[(type, body, encoded_len), ...]`` of framed runs."""
        if not data:
            return []
        if not isinstance(data, bytes):
            data = bytes(data)
        parts = data.split(b"\x00")
        last = parts.pop()  # the bytes after the last delimiter: the new pending run
        out: list[tuple[int, bytes, int]] = []
        if parts:
            first = parts[0]
            if not self.synchronised:
                n = self._run_len + len(first)
                self.counters.dropped_bytes += n
                self.framing_dropped_bytes += n
                self.synchronised = True
                parts[0] = b""
            elif self._run_len:
                if self._run_len + len(first) > ENCODED_MAX:
                    self._drop_oversize(self._run_len + len(first))
                    parts[0] = b""
                else:
                    parts[0] = bytes(self._buf) + first
            self._buf.clear()
            self._run_len = 0
            counters = self.counters
            decode = cobs_decode
            crc_hqx = binascii.crc_hqx
            for run in parts:
                n = len(run)
                if not n:
                    continue  # rule 1
                if n > ENCODED_MAX:  # rule 2
                    self._drop_oversize(n)
                    continue
                fr = decode(run)
                if fr is not None and len(fr) > FRAME_MAX:  # rule 2: 258 can decode to 257
                    self._drop_oversize(n)
                    continue
                if fr is None or len(fr) < 4:  # rule 3
                    counters.truncated += 1
                    counters.dropped_bytes += n
                    self.framing_dropped_bytes += n
                    continue
                if crc_hqx(fr[:-2], 0xFFFF) != fr[-2] | (fr[-1] << 8):  # rule 4
                    counters.crc_errors += 1
                    counters.dropped_bytes += n
                    self.framing_dropped_bytes += n
                    continue
                if fr[0] != VERSION:  # rule 5
                    counters.bad_version += 1
                    counters.dropped_bytes += n
                    self.framing_dropped_bytes += n
                    continue
                out.append((fr[1], fr[2:-2], n))
        if last:
            if not self.synchronised:
                self._run_len += len(last)  # counted when the delimiter arrives
            else:
                room = ENCODED_MAX + 1 - len(self._buf)
                if room > 0:
                    self._buf += last[:room]
                self._run_len += len(last)
        return out

    def _drop_oversize(self, n: int) -> None:
        self.counters.oversize += 1
        self.counters.dropped_bytes += n
        self.framing_dropped_bytes += n
