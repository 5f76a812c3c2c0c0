"""Progress for long jobs (replay, report): a rich bar on stderr when it is a terminal,
a few plain lines otherwise (logs and CI keep a record without control codes)."""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import IO, Any


class Progress:
    """``with Progress("replay", total) as p: p.update(done)``; ``enabled=False`` is
    silent. Plain mode prints at most every ``plain_every`` seconds."""

    def __init__(self, label: str, total: float, *, enabled: bool = True,
                 stream: IO[str] | None = None, plain_every: float = 5.0) -> None:
        self.label = label
        self.total = max(float(total), 1.0)
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.plain_every = plain_every
        self._rich: Any = None
        self._task: Any = None
        self._last = 0.0
        self._done = 0.0

    def __enter__(self) -> Progress:
        if not self.enabled:
            return self
        isatty = getattr(self.stream, "isatty", lambda: False)()
        if isatty:
            from rich.console import Console
            from rich.progress import BarColumn, TaskProgressColumn, TextColumn, TimeRemainingColumn
            from rich.progress import Progress as RichProgress
            self._rich = RichProgress(TextColumn("{task.description}"), BarColumn(),
                                      TaskProgressColumn(), TimeRemainingColumn(),
                                      console=Console(file=self.stream), transient=True)
            self._rich.start()
            self._task = self._rich.add_task(self.label, total=self.total)
        self._last = time.monotonic()
        return self

    def update(self, done: float, total: float | None = None) -> None:
        if not self.enabled:
            return
        if total is not None:
            self.total = max(float(total), 1.0)
        self._done = done
        if self._rich is not None:
            self._rich.update(self._task, completed=done, total=self.total)
            return
        now = time.monotonic()
        if now - self._last >= self.plain_every:
            self._last = now
            print(f"{self.label}: {100.0 * done / self.total:.0f}%", file=self.stream,
                  flush=True)

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._rich is not None:
            self._rich.stop()
