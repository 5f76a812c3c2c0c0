"""The interpreter's settings while a read thread decides on live bytes: the thread
switch interval, and the collector's start-up objects.

CPython lets a thread that waits for the GIL take it only after the holder has run for
``sys.getswitchinterval()`` (5 ms by default, docs.python.org/3/library/sys.html
#sys.setswitchinterval). A read thread woken by the OS with a glove frame therefore waits
up to 5 ms while any other Python thread computes (the monitor's drawing, a skeleton
source, the recording's flusher): bench_e2e measures it beside a drawing thread at both
intervals (docs/reliability.md, "Latency"). While at least one read thread runs the
interval is lowered to :data:`READ_THREAD_SWITCH_INTERVAL`; the last one to stop
restores what was there. A switch is only forced while some thread waits for the GIL,
so an otherwise idle process pays nothing for it.

A full (generation 2) collection walks every object the process holds - numpy, the
modules, the pipeline, tens of thousands - on whichever thread allocates at that
moment, the read thread most often; frozen, they are skipped. :func:`freeze_start_up`
collects once and freezes what is there (``gc.freeze``,
docs.python.org/3/library/gc.html#gc.freeze) when the first live read thread starts,
once per process: later garbage is collected as before.
"""

from __future__ import annotations

import gc
import sys
import threading

#: seconds; well under issue 18's 0.5 ms host-added goal
READ_THREAD_SWITCH_INTERVAL = 1e-4

_lock = threading.Lock()
_holders = 0
_saved: float | None = None
_set: float | None = None


class SwitchInterval:
    """One holder of the lowered interval: :meth:`hold` / :meth:`release`, each at most
    once in effect (a second call is a no-op), so a transport's open and close can pair
    them without counting."""

    def __init__(self, interval: float = READ_THREAD_SWITCH_INTERVAL) -> None:
        self.interval = interval
        self.held = False

    def hold(self) -> None:
        global _holders, _saved, _set
        with _lock:
            if self.held:
                return
            self.held = True
            if _holders == 0:
                _saved = sys.getswitchinterval()
                _set = min(_saved, self.interval)
                sys.setswitchinterval(_set)
            elif _set is not None and self.interval < _set:
                _set = self.interval
                sys.setswitchinterval(_set)
            _holders += 1

    def release(self) -> None:
        global _holders, _saved, _set
        with _lock:
            if not self.held:
                return
            self.held = False
            _holders -= 1
            if _holders == 0:
                # someone else changed it meanwhile: theirs stands
                if _saved is not None and _set is not None and \
                        abs(sys.getswitchinterval() - _set) < 1e-9:
                    sys.setswitchinterval(_saved)
                _saved = _set = None


def holders() -> int:
    """How many read threads hold the lowered interval now (for tests and status)."""
    with _lock:
        return _holders


_frozen = False


def freeze_start_up() -> bool:
    """Once per process: collect, then move every object left into the collector's
    permanent generation. True if this call did it."""
    global _frozen
    with _lock:
        if _frozen:
            return False
        _frozen = True
    gc.collect()
    gc.freeze()
    return True
