"""The complete host receiver of SPEC 1.3: frame layer plus rules 6-8 (message types)."""

from __future__ import annotations

import numpy as np

from .framing import DecoderCounters, FrameDecoder
from .messages import PARSERS, SAMPLE_BODY_LEN, MalformedError, Message, MsgType, parse_samples

_SAMPLE_TYPE = int(MsgType.SAMPLE)


class Receiver:
    """Feed arbitrary chunks of wire bytes; get typed messages back.

    Never raises on wire data, keeps at most one encoded frame of state, and exposes the
    eight SPEC counters in :attr:`counters`. A host opening a port the glove may already
    be streaming on starts unsynchronised (the default).
    """

    __slots__ = ("_frames", "counters", "_parsers")

    def __init__(self, synchronised: bool = False) -> None:
        self._frames = FrameDecoder(synchronised)
        self.counters: DecoderCounters = self._frames.counters
        self._parsers = {int(k): v for k, v in PARSERS.items()}

    @property
    def synchronised(self) -> bool:
        return self._frames.synchronised

    @property
    def framing_dropped_bytes(self) -> int:
        return self._frames.framing_dropped_bytes

    def resync(self) -> None:
        """Drop the pending partial run and wait for a delimiter (e.g. after reconnect)."""
        self._frames.resync()

    def feed(self, data: bytes | bytearray | memoryview) -> list[Message]:
        out: list[Message] = []
        parse = self._parse
        for ftype, body, n in self._frames.feed(data):
            msg = parse(ftype, body, n)
            if msg is not None:
                out.append(msg)
        return out

    def _parse(self, ftype: int, body: bytes, n: int) -> Message | None:
        """One validated frame's message, or None with the frame counted as dropped
        (SPEC rules 6-8; ``n``: the frame's bytes on the wire)."""
        parse = self._parsers.get(ftype)
        counters = self.counters
        if parse is None:  # rule 6
            counters.unknown_type += 1
            counters.dropped_bytes += n
            return None
        try:
            msg = parse(body)
        except MalformedError:  # rule 7
            counters.malformed += 1
            counters.dropped_bytes += n
            return None
        counters.frames += 1  # rule 8
        return msg

    def feed_block(self, data: bytes | bytearray | memoryview
                   ) -> tuple[np.ndarray, list[tuple[int, Message]]]:
        """:meth:`feed` for a block path: the read's SAMPLEs as one ``SAMPLE_DTYPE``
        array (no object per sample), the other messages as ``(k, message)`` with ``k``
        the number of samples before it in the read.  The same frames, the same rules
        and the same counters as :meth:`feed` (the framing is the same call; a SAMPLE
        body is checked for its length as parse_sample checks it)."""
        bodies: list[bytes] = []
        others: list[tuple[int, Message]] = []
        counters = self.counters
        for ftype, body, n in self._frames.feed(data):
            if ftype == _SAMPLE_TYPE:
                if len(body) < SAMPLE_BODY_LEN:  # rule 7, parse_sample's check
                    counters.malformed += 1
                    counters.dropped_bytes += n
                    continue
                counters.frames += 1
                bodies.append(body)
                continue
            msg = self._parse(ftype, body, n)
            if msg is not None:
                others.append((len(bodies), msg))
        return parse_samples(bodies), others
