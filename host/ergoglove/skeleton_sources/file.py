"""Recorded skeleton files: JSON lines (``.jsonl``) or CSV (``.csv``), one format
(docs/skeleton-format.md); a reader source and a writer."""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Literal, Self

from ..ergonomics.skeleton import JOINTS, Skeleton
from .base import HandednessPolicy, SkeletonSource
from .errors import SkeletonFormatError, SkeletonSourceError
from .frames import (
    MAX_LINE_BYTES,
    SOURCE_JOINTS,
    CsvFrameParser,
    RawFrame,
    encode_csv_header,
    encode_csv_row,
    encode_json_frame,
    parse_csv_metadata,
    parse_json_frame,
    skeletons_to_frames,
    to_skeleton,
)

__all__ = ["FileSource", "SkeletonWriter", "read_file", "read_raw_frames", "write_frames"]

Encoding = Literal["jsonl", "csv"]
OnError = Literal["raise", "skip"]


def encoding_for(path: str | Path, encoding: str | None = None) -> Encoding:
    if encoding is None:
        suffix = Path(path).suffix.lower()
        encoding = {".jsonl": "jsonl", ".ndjson": "jsonl", ".json": "jsonl",
                    ".csv": "csv"}.get(suffix)
        if encoding is None:
            raise SkeletonSourceError(
                f"{path}: cannot tell the encoding from the suffix {suffix!r}; use .jsonl or "
                ".csv, or format=jsonl|csv")
    if encoding not in ("jsonl", "csv"):
        raise SkeletonSourceError(f"format must be jsonl or csv, got {encoding!r}")
    return encoding  # type: ignore[return-value]


def _lines(f: IO[bytes], name: str) -> Iterator[tuple[int, str | SkeletonFormatError]]:
    """(line number, text or the error for that line); a huge line is read in bounded
    pieces and reported, not loaded."""
    n = 0
    while True:
        b = f.readline(MAX_LINE_BYTES + 1)
        if not b:
            return
        n += 1
        if len(b) > MAX_LINE_BYTES and not b.endswith(b"\n"):
            while b and not b.endswith(b"\n"):
                b = f.readline(MAX_LINE_BYTES)
            yield n, SkeletonFormatError(f"{name}:{n}: line longer than {MAX_LINE_BYTES} bytes")
            continue
        try:
            yield n, b.decode("utf-8")
        except UnicodeDecodeError as e:
            yield n, SkeletonFormatError(f"{name}:{n}: not UTF-8 ({e.reason})")


def read_raw_frames(
    f: IO[bytes], name: str, encoding: Encoding, on_error: OnError = "raise",
    errors: list[SkeletonFormatError] | None = None,
) -> Iterator[tuple[RawFrame, str]]:
    """Validated frames with their ``file:line``. ``on_error="skip"`` appends each bad
    line's error to ``errors`` and goes on; the header of a CSV file is always fatal
    (without it no row can be read)."""
    csv: CsvFrameParser | None = None
    meta: dict[str, object] = {}
    last_t = -math.inf
    for n, item in _lines(f, name):
        where = f"{name}:{n}"
        try:
            if isinstance(item, SkeletonFormatError):
                raise item
            text = item.strip()
            if not text:
                continue
            if encoding == "csv":
                if text.startswith("#"):
                    if csv is None and not meta:
                        meta = parse_csv_metadata(text, where)
                    continue
                if csv is None:
                    csv = CsvFrameParser(text, meta, where)
                    continue
                raw = csv.parse_row(text, where)
            else:
                raw = parse_json_frame(text, where)
            if not raw.t > last_t:
                raise SkeletonFormatError(
                    f"{where}: t = {raw.t!r} does not increase (previous {last_t!r})")
        except SkeletonFormatError as e:
            if on_error == "raise" or (encoding == "csv" and csv is None):
                raise
            if errors is not None:
                errors.append(e)
            continue
        last_t = raw.t
        yield raw, where
    if encoding == "csv" and csv is None:
        raise SkeletonFormatError(f"{name}: no CSV header (t,joint_x,joint_y,joint_z,...)")


class FileSource(SkeletonSource):
    """``file:PATH[?format=jsonl|csv&on_error=raise|skip&speed=S&handedness=P]``.

    ``speed`` 0 (default) reads as fast as the caller takes frames; 1 replays at the
    recorded rate (for the monitor), 2 twice as fast, ...
    """

    def __init__(self, path: str | Path, *, encoding: str | None = None,
                 on_error: OnError = "raise", speed: float = 0.0,
                 handedness: HandednessPolicy = "raise", spec: str | None = None) -> None:
        super().__init__(spec or f"file:{path}", handedness=handedness)
        self.path = Path(path)
        self.encoding = encoding_for(path, encoding)
        if on_error not in ("raise", "skip"):
            raise SkeletonSourceError(f"on_error must be raise or skip, got {on_error!r}")
        if not (math.isfinite(speed) and speed >= 0):
            raise SkeletonSourceError(f"speed must be >= 0, got {speed!r}")
        self.on_error: OnError = on_error
        self.speed = speed
        self._f: IO[bytes] | None = None
        self._it: Iterator[tuple[RawFrame, str]] | None = None
        self._errors: list[SkeletonFormatError] = []
        self._t0: tuple[float, float] | None = None  # (data t, monotonic) of frame one

    def _open(self) -> None:
        try:
            self._f = open(self.path, "rb")  # noqa: SIM115 - closed in _close
        except OSError as e:
            raise SkeletonSourceError(f"cannot read {self.path}: {e.strerror or e}") from None
        self._it = read_raw_frames(self._f, str(self.path), self.encoding, self.on_error,
                                   self._errors)

    def _close(self) -> None:
        if self._f is not None:
            self._f.close()

    def _recv(self, timeout: float | None) -> tuple[Skeleton, str] | None:
        assert self._it is not None
        try:
            raw, where = next(self._it)
        except StopIteration:
            self._end()
            return None
        finally:
            self._take_errors()
        if self.speed > 0:
            self._pace(raw.t)
        return to_skeleton(raw), where

    def _take_errors(self) -> None:
        while self._errors:
            self._count("bad", str(self._errors.pop(0)))

    def _pace(self, t: float) -> None:
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = (t, now)
            return
        due = self._t0[1] + (t - self._t0[0]) / self.speed
        if due > now:
            time.sleep(due - now)


class SkeletonWriter:
    """Writes frames in the native format (ergonomics joint names, metres), or raw frames
    as they are. JSON lines by default; CSV keeps one ``up``/``camera`` per file, taken
    from the first frame (a later frame with a different one is refused)."""

    def __init__(self, path: str | Path | IO[str], encoding: str | None = None) -> None:
        if isinstance(path, str | Path):
            self.encoding = encoding_for(path, encoding)
            self._f: IO[str] = open(path, "w", encoding="utf-8", newline="\n")  # noqa: SIM115
            self._own = True
        else:
            self.encoding = encoding_for("x.jsonl", encoding or "jsonl")
            self._f, self._own = path, False
        self._csv: tuple[str, str, tuple[str, ...], object, object] | None = None
        self.count = 0

    def write(self, frame: Skeleton | RawFrame) -> None:
        for raw in skeletons_to_frames([frame]):
            self._write_one(raw)

    def write_all(self, frames: Iterable[Skeleton | RawFrame]) -> None:
        for raw in skeletons_to_frames(frames):
            self._write_one(raw)

    def _write_one(self, raw: RawFrame) -> None:
        if self.encoding == "jsonl":
            self._f.write(encode_json_frame(raw) + "\n")
        else:
            if self._csv is None:
                names = JOINTS if raw.source == "ergoglove" else SOURCE_JOINTS[raw.source]
                self._csv = (raw.source, raw.units, tuple(names), raw.up, raw.camera)
                self._f.write(encode_csv_header(raw.source, raw.units, names, raw.up,
                                                raw.camera))
            src, units, names, up, cam = self._csv
            if (raw.source, raw.units, raw.up, raw.camera) != (src, units, up, cam):
                raise ValueError("a CSV file holds one source, units, up and camera; "
                                 "write JSON lines for frames that differ")
            self._f.write(encode_csv_row(raw, names))
        self.count += 1

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        if self._own:
            self._f.close()
        else:
            self._f.flush()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def write_frames(path: str | Path, frames: Iterable[Skeleton | RawFrame],
                 encoding: str | None = None) -> int:
    """Write a whole file; returns the number of frames."""
    with SkeletonWriter(path, encoding) as w:
        w.write_all(frames)
        return w.count


def read_file(path: str | Path, *, encoding: str | None = None,
              handedness: HandednessPolicy = "raise") -> list[Skeleton]:
    """All frames of a file (convenience for tests and tools)."""
    with FileSource(path, encoding=encoding, handedness=handedness) as src:
        return list(src)

