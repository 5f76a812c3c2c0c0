"""The live display: rich's ``Live`` redrawing :func:`view.render` from a snapshot of the
state at ~10 Hz, on rich's own refresh thread - the data thread only updates the state,
so a slow terminal can drop frames but never delay or back up the 100 Hz data."""

from __future__ import annotations

import contextlib
import os
import select
import sys
import threading
from collections.abc import Callable
from types import TracebackType
from typing import Any

from rich.console import Console, RenderableType
from rich.live import Live

from .state import MonitorState
from .view import render

REFRESH_HZ = 10.0


class LiveDisplay:
    """``with LiveDisplay(view):`` shows ``render(view())`` until the block ends."""

    def __init__(self, view: Callable[[], MonitorState], console: Console | None = None,
                 refresh_hz: float = REFRESH_HZ, screen: bool = True) -> None:
        self.view = view
        self.console = console or Console()
        self._live = Live(console=self.console, refresh_per_second=refresh_hz,
                          screen=screen, transient=not screen, redirect_stdout=False,
                          redirect_stderr=False, get_renderable=self._renderable)

        self.paused: MonitorState | None = None

    def _renderable(self) -> RenderableType:
        s = self.paused if self.paused is not None else self.view()
        return render(s, self.console.width, self.console.height)

    def toggle_pause(self) -> None:
        """Freeze the screen on what it shows (the data and counters go on)."""
        if self.paused is None:
            frozen = self.view()
            frozen.paused = True
            self.paused = frozen
        else:
            self.paused = None

    def __enter__(self) -> LiveDisplay:
        self._live.__enter__()
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._live.__exit__(et, ev, tb)


class Keys:
    """The monitor's keys, read from a terminal in cbreak mode on a thread: q quit,
    p pause, r reset counters, m mark an event. ``quit`` is set by q (and by stdin
    closing); nothing happens when stdin is not a terminal."""

    def __init__(self, state: MonitorState, display: LiveDisplay) -> None:
        self.state, self.display = state, display
        self.quit = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._saved: Any = None
        self.marks = 0

    def handle(self, key: str) -> None:
        if key in ("q", "Q"):
            self.quit.set()
        elif key in ("p", "P", " "):
            self.display.toggle_pause()
        elif key in ("r", "R"):
            self.state.reset_counters()
        elif key in ("m", "M"):
            self.marks += 1
            at = self.state.clock() - self.state.started
            self.state.event(f"mark {self.marks} at {at:.1f} s")

    def __enter__(self) -> Keys:
        if not sys.stdin.isatty():
            return self
        import termios
        import tty
        fd = sys.stdin.fileno()
        with contextlib.suppress(termios.error):
            self._saved = termios.tcgetattr(fd)
            tty.setcbreak(fd)
        self._thread = threading.Thread(target=self._run, args=(fd,), name="monitor-keys",
                                        daemon=True)
        self._thread.start()
        return self

    def _run(self, fd: int) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.1)
            if ready:
                data = os.read(fd, 16)
                if not data:
                    return
                for ch in data.decode(errors="ignore"):
                    self.handle(ch)

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._saved is not None:
            import termios
            with contextlib.suppress(termios.error):
                termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._saved)


def live_display(view: Callable[[], MonitorState]) -> Any:
    """The demo's live monitor (a context manager)."""
    return LiveDisplay(view)
