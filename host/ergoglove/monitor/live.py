"""The live display: rich's ``Live`` redrawing :func:`view.render` from a snapshot of the
state at ~10 Hz, on rich's own refresh thread - the data thread only updates the state,
so a slow terminal can drop frames but never delay or back up the 100 Hz data."""

from __future__ import annotations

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

    def _renderable(self) -> RenderableType:
        return render(self.view(), self.console.width)

    def __enter__(self) -> LiveDisplay:
        self._live.__enter__()
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._live.__exit__(et, ev, tb)


def live_display(view: Callable[[], MonitorState]) -> Any:
    """The demo's live monitor (a context manager)."""
    return LiveDisplay(view)
