"""Reading recordings: typed messages per channel in file order, with recovery.

The file is read sequentially (a stream of MCAP records), so a file without footer or
summary - a recording killed mid-session - reads the same as a complete one up to its
last whole chunk. At damage (a truncated or corrupt record, a chunk whose CRC does not
match, a message that is not JSON) the reader looks for the file's own chunk index (the
MCAP summary, found through the footer) and goes on from the next chunk the index
names; without an index, reading stops there. What was read is delivered in order,
:attr:`Recording.skipped` lists each skip (where, why, which messages) and
:attr:`Recording.damage` sums them up for the user. A file that is not an MCAP file at
all raises :class:`RecordingError`, the one exception of this module, whose text is
meant for the user.

Memory stays bounded by one chunk: nothing is kept from message to message.
"""

from __future__ import annotations

import io
import json
import os
import struct
import zlib
from collections.abc import Generator, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.exceptions import EndOfFile
from mcap.records import Channel, Chunk, ChunkIndex, Footer, Header, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader, breakup_chunk

from .schema import FORMAT, SchemaError, validate_message

MAX_CHUNK_BYTES = 512 * 1024 * 1024  # uncompressed; ours are ~256 KiB


class RecordingError(Exception):
    """A recording cannot be read (not MCAP, not a recording, nothing recoverable)."""


@dataclass(frozen=True, slots=True)
class Message:
    topic: str
    log_time: int  # ns since the Unix epoch
    sequence: int  # write order across all channels (1, 2, ...)
    data: dict[str, Any]

    @property
    def t(self) -> float:
        """Session-clock time of the message."""
        return float(self.data.get("t", self.log_time * 1e-9))


class _StrictFile:
    """A read-only file whose reads are clamped to what the file holds (a corrupt length
    must not make it allocate gigabytes) and raise EndOfFile when short (the mcap reader
    would otherwise build a record from half its bytes)."""

    def __init__(self, f: IO[bytes], size: int) -> None:
        self._f = f
        self.size = size
        self.pos = 0

    def read(self, n: int = -1) -> bytes:
        if n is None or n < 0:
            n = self.size - self.pos
        want = n
        n = min(n, max(self.size - self.pos, 0))
        data = self._f.read(n) if n else b""
        self.pos += len(data)
        if len(data) < want:
            raise EndOfFile()
        return data


def _decompress(chunk: Chunk) -> bytes:
    size = chunk.uncompressed_size
    if size > MAX_CHUNK_BYTES:
        raise ValueError(f"chunk claims {size} uncompressed bytes")
    if chunk.compression == "zstd":
        import zstandard
        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data)) as r:
            data = r.read(size + 1)  # streaming: a forged frame size cannot blow memory
    elif chunk.compression == "lz4":
        import lz4.frame
        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != size:
        raise ValueError(f"chunk decompressed to {len(data)} bytes, header says {size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return data


@dataclass
class ScanSummary:
    """What a full pass found."""

    counts: dict[str, int] = field(default_factory=dict)
    first_t: float | None = None
    last_t: float | None = None
    messages: int = 0


class Recording:
    """An MCAP recording, read lazily.

    ``session`` (the /session metadata as a dict; None if the file has none) is read on
    opening from the start of the file. :meth:`messages` iterates in file order (which
    is the order the session processed things in); after a full pass, ``complete``
    tells whether the footer was reached and ``damage`` why not.
    """

    def __init__(self, path: str | Path, *, validate: bool = False) -> None:
        self.path = Path(path)
        self.validate = validate
        try:
            st = os.stat(self.path)
        except OSError as e:
            raise RecordingError(f"{self.path}: cannot open ({e.strerror or e})") from None
        if not self.path.is_file():
            raise RecordingError(f"{self.path}: not a file")
        self.size = st.st_size
        self.session: dict[str, Any] | None = None
        self.session_end: dict[str, Any] | None = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.library = ""
        self.complete = False
        self.damage: str | None = None
        self.skipped: list[str] = []  # each part of the file that could not be read
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.position = 0  # bytes read so far by the current pass (for progress bars)
        self._read_head()

    # ------------------------------------------------------------------ low level
    def _records(self) -> Iterator[Any]:
        """Every record in order, chunks opened. At damage, goes on from the next chunk
        of the file's chunk index (noting the skip), or stops there (setting
        ``damage``)."""
        self.complete = False
        self.damage = None
        self.skipped = []
        try:
            f = open(self.path, "rb")  # noqa: SIM115 - closed in finally
        except OSError as e:
            raise RecordingError(f"{self.path}: cannot open ({e.strerror or e})") from None
        index: list[tuple[int, int]] | None = None
        summary_records: list[Any] = []
        offset = 0
        try:
            while True:
                why, at = yield from self._read_from(f, offset)
                if why is None:
                    return
                if index is None:
                    index, summary_records = self._chunk_index(f)
                nxt = next((start for start, _ in index if start > at), None)
                if nxt is None:
                    self.skipped.append(f"{why}; read up to there")
                    self._sum_up()
                    return
                self.skipped.append(f"{why}; skipped bytes {at}-{nxt} (the chunk index "
                                    "gives the next chunk)")
                yield from summary_records  # channels a skipped chunk would have defined
                offset = nxt
        finally:
            f.close()

    def _sum_up(self) -> None:
        self.damage = "; ".join(self.skipped) if self.skipped else None

    def _read_from(self, f: IO[bytes], offset: int
                   ) -> Generator[Any, None, tuple[str | None, int]]:
        """Records from ``offset`` (0: the file's start, with its magic) until the footer
        (returns (None, end)) or damage (returns (why, start of the damaged record))."""
        f.seek(offset)
        raw = _StrictFile(f, self.size)
        raw.pos = offset
        started = offset > 0
        reader = StreamReader(raw, skip_magic=offset > 0,  # type: ignore[arg-type]
                              emit_chunks=True, record_size_limit=max(self.size, 1))
        records = reader.records
        while True:
            at = raw.pos
            try:
                rec = next(records)
            except StopIteration:
                self._sum_up()
                return None, raw.pos
            except EndOfFile:
                if not started:
                    raise RecordingError(f"{self.path}: not an MCAP file (too short)"
                                         ) from None
                return (f"ends at byte {self.size} without the MCAP footer (the recording "
                        "was interrupted)", at)
            except Exception as e:  # a corrupt record: any parser error
                if not started:
                    raise RecordingError(f"{self.path}: not an MCAP file ({e})") from None
                return f"damaged near byte {raw.pos}: {type(e).__name__}: {e}", at
            self.position = raw.pos
            if not started:
                if not isinstance(rec, Header):
                    raise RecordingError(f"{self.path}: not an MCAP file (no header)")
                started = True
            if isinstance(rec, Chunk):
                try:
                    inner = breakup_chunk(Chunk(
                        compression="", data=_decompress(rec),
                        message_start_time=rec.message_start_time,
                        message_end_time=rec.message_end_time, uncompressed_crc=0,
                        uncompressed_size=rec.uncompressed_size))
                except Exception as e:
                    return (f"damaged chunk at bytes {at}-{raw.pos}: "
                            f"{type(e).__name__}: {e}", at)
                yield from inner
            else:
                yield rec
            if isinstance(rec, Footer):
                self.complete = not self.skipped
                self._sum_up()
                return None, raw.pos

    def _chunk_index(self, f: IO[bytes]) -> tuple[list[tuple[int, int]], list[Any]]:
        """The (start, length) of every chunk and the Schema/Channel records, from the
        summary the footer points to; empty when the file has none (a recording cut
        short) or it is damaged too."""
        footer_at = self.size - 8 - 29  # footer record (opcode, length, 20 bytes), magic
        if footer_at <= 8:
            return [], []
        try:
            f.seek(footer_at)
            tail = f.read(29 + 8)
            if tail[0] != 0x02 or tail[-8:] != b"\x89MCAP0\r\n":
                return [], []
            length, summary_start = struct.unpack_from("<QQ", tail, 1)
            if length != 20 or not 8 < summary_start < footer_at:
                return [], []
            f.seek(summary_start)
            data = f.read(footer_at - summary_start)
            index: list[tuple[int, int]] = []
            keep: list[Any] = []
            records = StreamReader(io.BytesIO(data), skip_magic=True,
                                   record_size_limit=len(data) + 1).records
            while True:
                try:
                    rec = next(records)
                except (StopIteration, EndOfFile):  # the summary ends where the footer is
                    break
                if isinstance(rec, ChunkIndex):
                    index.append((rec.chunk_start_offset, rec.chunk_length))
                elif isinstance(rec, Schema | Channel):
                    keep.append(rec)
        except Exception:  # a damaged summary: no index
            return [], []
        return sorted(index), keep

    def _read_head(self) -> None:
        """Header and the metadata written before the first chunk (/session)."""
        for rec in self._records():
            if isinstance(rec, Header):
                self.library = rec.library
            elif isinstance(rec, Metadata):
                self._metadata(rec)
            elif isinstance(rec, Schema | Channel | McapMessage):
                break
        self.complete = False

    def _metadata(self, rec: Metadata) -> None:
        self.metadata[rec.name] = dict(rec.metadata)
        if rec.name not in ("session", "session_end"):
            return
        try:
            d = {k: json.loads(v) for k, v in rec.metadata.items()}
        except (TypeError, ValueError):
            self.damage = f"/session metadata {rec.name!r} is not JSON"
            return
        if rec.name == "session":
            self.session = d
        else:
            self.session_end = d

    # ------------------------------------------------------------------ messages
    def messages(self, topics: Iterable[str] | None = None) -> Iterator[Message]:
        """Messages in file order (only ``topics`` if given), JSON-decoded (and checked
        against their schema with ``validate``)."""
        want = None if topics is None else set(topics)
        next_seq = 1
        for rec in self._records():
            if isinstance(rec, McapMessage):
                # The writer numbers every message 1, 2, ... across channels: a jump means
                # records were lost (a chunk whose header a crash zero-filled parses as an
                # empty chunk), so the readable prefix ends here.
                if rec.sequence < next_seq:
                    self.skipped.append(f"message #{rec.sequence} out of order")
                    self._sum_up()
                    return
                if rec.sequence > next_seq:
                    # A skipped chunk (or one whose header a crash zero-filled, which
                    # parses as an empty chunk): say which messages are missing, go on.
                    n = rec.sequence - next_seq
                    self.skipped.append(f"messages #{next_seq} to #{rec.sequence - 1} "
                                        f"({n}) are missing (a damaged chunk)")
                    self._sum_up()
                next_seq = rec.sequence + 1
                ch = self.channels.get(rec.channel_id)
                if ch is None:
                    self.skipped.append(f"message on unknown channel {rec.channel_id}")
                    self._sum_up()
                    return
                if want is not None and ch.topic not in want:
                    continue
                if ch.message_encoding != "json":
                    continue  # Foxglove's protobuf channels, for viewers (foxglove_channels)
                try:
                    data = json.loads(rec.data)
                    if not isinstance(data, dict):
                        raise ValueError("not a JSON object")
                    if self.validate:
                        validate_message(ch.topic, data)
                except (ValueError, SchemaError) as e:
                    self.skipped.append(f"bad message #{rec.sequence} on {ch.topic}: {e}")
                    self._sum_up()
                    return
                yield Message(ch.topic, rec.log_time, rec.sequence, data)
            elif isinstance(rec, Channel):
                self.channels[rec.id] = rec
            elif isinstance(rec, Schema):
                self.schemas[rec.id] = rec
            elif isinstance(rec, Metadata):
                self._metadata(rec)

    def scan(self) -> ScanSummary:
        """Count messages per topic (one full pass)."""
        s = ScanSummary()
        for m in self.messages():
            s.counts[m.topic] = s.counts.get(m.topic, 0) + 1
            s.messages += 1
            t = m.data.get("t")
            if isinstance(t, int | float):
                if s.first_t is None:
                    s.first_t = t
                s.last_t = t
        return s

    # ------------------------------------------------------------------ session
    def require_session(self) -> dict[str, Any]:
        s = self.session
        if s is None:
            why = f"; the file {self.damage}" if self.damage else ""
            raise RecordingError(f"{self.path}: not an ergoglove recording (no /session "
                                 f"metadata{why})")
        if s.get("format") != FORMAT:
            raise RecordingError(f"{self.path}: /session format is {s.get('format')!r}, "
                                 f"expected {FORMAT!r}")
        return s

    @property
    def topics(self) -> dict[int, str]:
        return {k: c.topic for k, c in self.channels.items()}


def open_recording(path: str | Path, *, validate: bool = False) -> Recording:
    return Recording(path, validate=validate)


def first_message(rec: Recording, topic: str) -> Message | None:
    for m in rec.messages([topic]):
        return m
    return None


def as_mapping(d: Any, what: str) -> Mapping[str, Any]:
    if not isinstance(d, Mapping):
        raise RecordingError(f"{what}: expected an object")
    return d
