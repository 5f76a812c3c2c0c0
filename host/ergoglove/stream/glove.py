"""The glove stream: a reader thread turning transport bytes into typed samples, with
callbacks, a blocking iterator, an asyncio iterator and a staleness signal."""

from __future__ import annotations

import asyncio
import collections
import logging
import threading
import time
from collections.abc import AsyncIterator, Callable, Iterator
from types import TracebackType
from typing import Any

from ..protocol import DecoderCounters, Identify, Message, Receiver, Sample, Status
from ..transport import Transport
from .clock import ClockEstimate
from .tracker import SampleTracker, StreamStats
from .types import GloveSample

log = logging.getLogger(__name__)

SampleCallback = Callable[[GloveSample], None]
MessageCallback = Callable[[Message, float], None]
StaleCallback = Callable[[bool], None]
_END = object()


class StreamClosedError(Exception):
    """The stream was closed (or its recording ended) while waiting for samples."""


class _Subscriber:
    """A bounded queue of samples for one iterator; the oldest are dropped on overflow."""

    def __init__(self, maxsize: int) -> None:
        self.items: collections.deque[Any] = collections.deque(maxlen=maxsize)
        self.cv = threading.Condition()
        self.dropped = 0

    def put(self, item: Any) -> None:
        with self.cv:
            if len(self.items) == self.items.maxlen:
                self.dropped += 1
            self.items.append(item)
            self.cv.notify()


class GloveStream:
    """Decoded glove data from one transport.

    ``stale_after``: seconds without a valid sample (of either sensor) after which the
    stream is *stale*; stale callbacks get ``True`` on entering and ``False`` on leaving
    that state, checked every ``poll_interval`` even when no bytes arrive (a fresh
    stream: at the first time it could turn stale, ``_watch_wait``). Later layers
    stop the robot on ``True``.

    ``in_read_thread``: a transport with a read thread of its own (``SerialTransport``)
    hands each chunk to the stream there (:meth:`Transport.set_data_handler`), and the
    samples are decoded and the callbacks called on that thread; the stream's own thread
    then only watches for staleness and the end. Waking a second thread for every chunk
    was the largest tail of frame received -> decision on a busy machine
    (docs/reliability.md, "Latency"). Other transports, or ``False``: the stream's
    thread reads and decodes.
    """

    def __init__(self, transport: Transport, *, stale_after: float = 0.1,
                 synchronised: bool = False, poll_interval: float = 0.01,
                 rate_window_s: float = 1.0, clock_window_s: float = 30.0,
                 in_read_thread: bool = True) -> None:
        self.transport = transport
        self.in_read_thread = in_read_thread
        self._direct = False  # decoding on the transport's read thread (start())
        self.stale_after = stale_after
        self.poll_interval = poll_interval
        self.receiver = Receiver(synchronised=synchronised)
        self.tracker = SampleTracker(rate_window_s=rate_window_s, clock_window_s=clock_window_s)
        self.status: Status | None = None
        self.status_time: float | None = None
        self.identify: Identify | None = None
        self.identify_time: float | None = None
        self.reconnects = 0
        self.bytes_received = 0
        self.callback_errors = 0
        # Replaced whole (under _lock) when one is added or removed, never changed in
        # place: the read thread takes the current tuple per message, with no lock and
        # no copy on the decision's path.
        self._sample_cbs: tuple[SampleCallback, ...] = ()
        self._message_cbs: tuple[MessageCallback, ...] = ()
        self._stale_cbs: tuple[StaleCallback, ...] = ()
        self._subs: tuple[_Subscriber, ...] = ()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._closed = False  # _stop set: read per chunk without Event.is_set's call
        self._ended = threading.Event()
        self._synced = threading.Event()
        self._synced_flag = synchronised  # _synced.is_set(), read per chunk
        if synchronised:
            self._synced.set()
        self._stale_state: bool | None = None
        self._stale_lock = threading.Lock()  # checked on the read and the watch thread
        self._started_at = 0.0
        transport.on_connect = self._on_connect

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> GloveStream:
        if self._thread is not None:
            return self
        self._started_at = time.monotonic()
        self._direct = self.in_read_thread and self.transport.set_data_handler(self._on_bytes)
        if not self.transport.is_open:
            try:
                self.transport.open()
            except BaseException:
                if self._direct:
                    self.transport.set_data_handler(None)
                    self._direct = False
                raise
        self._thread = threading.Thread(target=self._watch if self._direct else self._run,
                                        name="glove-stream", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the reader thread and close the transport."""
        self._closed = True
        self._stop.set()
        self.transport.close()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._finish()

    def __enter__(self) -> GloveStream:
        return self.start()

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    @property
    def running(self) -> bool:
        return self._thread is not None and not self._ended.is_set()

    def wait_ended(self, timeout: float | None = None) -> bool:
        """Wait until the stream ends (closed, or its replay is exhausted)."""
        return self._ended.wait(timeout)

    @property
    def synchronised(self) -> bool:
        """The decoder has seen a delimiter since the (re)connection: answers can be read."""
        return self._synced.is_set()

    def wait_synchronised(self, timeout: float) -> bool:
        """Wait until :attr:`synchronised`: the glove has been heard (a host joining a
        running glove loses the first frame to synchronisation)."""
        return self._synced.wait(timeout)

    # ------------------------------------------------------------------ sending
    def send(self, data: bytes) -> None:
        """Write raw bytes to the glove (the device layer sends its commands here)."""
        self.transport.write(data)

    # ------------------------------------------------------------------ observers
    def add_sample_callback(self, fn: SampleCallback) -> Callable[[], None]:
        """Call ``fn(sample)`` on the reader thread for every sample; returns a remover."""
        return self._add("_sample_cbs", fn)

    def add_message_callback(self, fn: MessageCallback) -> Callable[[], None]:
        """Call ``fn(message, host_time)`` for every delivered message (samples too)."""
        return self._add("_message_cbs", fn)

    def add_stale_callback(self, fn: StaleCallback) -> Callable[[], None]:
        """Call ``fn(stale)`` when the stream becomes stale (True) or fresh (False)."""
        return self._add("_stale_cbs", fn)

    def _add(self, name: str, fn: Any) -> Callable[[], None]:
        with self._lock:
            setattr(self, name, (*getattr(self, name), fn))

        def remove() -> None:
            self._remove(name, fn)
        return remove

    def _remove(self, name: str, fn: Any) -> None:
        with self._lock:
            now = list(getattr(self, name))
            if fn in now:
                now.remove(fn)
                setattr(self, name, tuple(now))

    # ------------------------------------------------------------------ iterators
    def samples(self, timeout: float | None = None, maxsize: int = 10_000
                ) -> Iterator[GloveSample]:
        """An iterator over the samples received from this call on (call it before
        :meth:`start` to miss none). ``timeout``: raise TimeoutError when no sample
        arrives for that long. Ends when the stream ends. ``maxsize`` samples are
        buffered; beyond that the oldest are dropped."""
        sub = _Subscriber(maxsize)
        with self._lock:
            self._subs = (*self._subs, sub)
        return self._iterate(sub, timeout)

    def _iterate(self, sub: _Subscriber, timeout: float | None) -> Iterator[GloveSample]:
        try:
            while True:
                with sub.cv:
                    deadline = None if timeout is None else time.monotonic() + timeout
                    while not sub.items:
                        if self._ended.is_set():
                            return
                        remaining = None if deadline is None else deadline - time.monotonic()
                        if remaining is not None and remaining <= 0:
                            raise TimeoutError(f"no sample from {self.transport.url} "
                                               f"for {timeout:.3g} s")
                        sub.cv.wait(remaining if remaining is not None else 0.5)
                    item = sub.items.popleft()
                if item is _END:
                    return
                yield item
        finally:
            self._remove("_subs", sub)

    async def aiter_samples(self, maxsize: int = 10_000) -> AsyncIterator[GloveSample]:
        """``async for sample in stream.aiter_samples()``; ends when the stream ends."""
        loop = asyncio.get_running_loop()
        q: asyncio.Queue[Any] = asyncio.Queue(maxsize=maxsize)

        def put(item: Any) -> None:
            if q.full():
                q.get_nowait()
            q.put_nowait(item)

        def on_sample(s: GloveSample) -> None:
            loop.call_soon_threadsafe(put, s)

        remove = self.add_sample_callback(on_sample)
        end_watch = threading.Thread(
            target=lambda: (self._ended.wait(), loop.call_soon_threadsafe(put, _END)),
            daemon=True)
        end_watch.start()
        try:
            while True:
                item = await q.get()
                if item is _END:
                    return
                yield item
        finally:
            remove()

    # ------------------------------------------------------------------ state
    @property
    def counters(self) -> DecoderCounters:
        """The SPEC 1.3 decoder counters (live object; ``.copy()`` for a snapshot)."""
        return self.receiver.counters

    @property
    def stats(self) -> StreamStats:
        return self.tracker.stats()

    @property
    def last_sample(self) -> GloveSample | None:
        return self.tracker.last

    def rate(self, sensor: int) -> float:
        """Valid samples per second for sensor 0 (hand) or 1 (forearm)."""
        return self.tracker.rate(sensor)

    def clock(self) -> ClockEstimate | None:
        """Current firmware-to-host clock estimate (offset and drift)."""
        return self.tracker.clock_estimate()

    def device_to_host(self, t_us: int) -> float | None:
        """Host monotonic time at which the device's ``t_us`` happened, if known."""
        est = self.tracker.clock_estimate()
        return None if est is None else est.device_to_host(t_us * 1e-6)

    def is_stale(self, now: float | None = None, sensor: int | None = None) -> bool:
        """True if ``sensor`` (or any sensor when None) had no valid sample for longer
        than ``stale_after`` (a stream with no valid sample yet is stale)."""
        now = time.monotonic() if now is None else now
        sensors = (0, 1) if sensor is None else (sensor,)
        for s in sensors:
            age = self.tracker.age(s, now)
            if age is None or age > self.stale_after:
                return True
        return False

    def wait_for_sample(self, predicate: Callable[[GloveSample], bool] = lambda s: True,
                        timeout: float = 5.0) -> GloveSample:
        """Block until a sample satisfying ``predicate`` arrives (TimeoutError if not)."""
        for s in self.samples(timeout=timeout):
            if predicate(s):
                return s
        raise StreamClosedError("stream ended")

    # ------------------------------------------------------------------ reader thread
    def _on_connect(self) -> None:
        if self.transport.connects > 1:  # a reconnection: we may join mid-frame
            self.reconnects += 1
            self.receiver.resync()
            self._synced_flag = False
            self._synced.clear()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                try:
                    data = self.transport.read(self.poll_interval)
                except Exception:  # a transport bug must not kill the stream silently
                    log.exception("transport read failed")
                    time.sleep(self.poll_interval)
                    continue
                now = time.monotonic()
                if data:
                    self._feed(data, now)
                elif self.transport.exhausted or not self.transport.is_open:
                    break
                self._check_stale(now)
        finally:
            self._finish()

    def _on_bytes(self, rx_time: float, data: bytes) -> None:
        """A chunk, on the transport's read thread (``in_read_thread``). Staleness is
        checked here only while the stream is not known fresh (a sample may end the
        silence at once); turning stale is the passing of time, which the watch thread
        sees every ``poll_interval``, so a fresh stream's samples skip the check."""
        if self._closed:
            return
        now = time.monotonic()
        self._feed(data, now)
        if self._stale_state is not False:
            self._check_stale(now)

    def _watch(self) -> None:
        """The stream's thread when the transport's read thread decodes: staleness (a
        silent link is stale on time) and the end of the link, every ``poll_interval``
        - or, while the stream is fresh, when it could first turn stale
        (:meth:`_watch_wait`)."""
        try:
            wait = self.poll_interval
            while not self._stop.wait(wait):
                if not self.transport.is_open:
                    break
                now = time.monotonic()
                self._check_stale(now)
                wait = self._watch_wait(now)
        finally:
            self._finish()

    def _watch_wait(self, now: float) -> float:
        """Seconds until the watch thread's next look. A fresh stream turns stale no
        sooner than ``stale_after`` past its sensors' older last valid sample, so it
        sleeps until then (never less than ``poll_interval``: staleness is still seen
        within ``poll_interval`` of its time): not woken 100 times a second while samples
        flow, each wake-up that fell in a sample's decision taking the GIL from the read
        thread (issue 18's host-added tail). The end of the link is then seen within
        ``stale_after`` rather than ``poll_interval``; close() ends it at once."""
        if self._stale_state is not False:
            return self.poll_interval
        h, f = self.tracker.last_valid_host
        if h is None or f is None:
            return self.poll_interval
        return max(self.poll_interval, (h if h < f else f) + self.stale_after - now)

    def _feed(self, data: bytes, now: float) -> None:
        self.bytes_received += len(data)
        for msg in self.receiver.feed(data):
            self._dispatch(msg, now)
        if not self._synced_flag and self.receiver.synchronised:
            self._synced_flag = True
            self._synced.set()

    def _finish(self) -> None:
        if self._ended.is_set():
            return
        self._ended.set()
        for sub in self._subs:
            sub.put(_END)

    def _dispatch(self, msg: Message, now: float) -> None:
        if isinstance(msg, Sample):
            tracker = self.tracker
            sample = tracker.take(msg, now)
            for sub in self._subs:
                sub.put(sample)
            for cb in self._sample_cbs:  # _call's work, inline: one frame less per sample
                try:
                    cb(sample)
                except Exception:
                    self.callback_errors += 1
                    log.exception("stream callback %r failed", cb)
            tracker.account(sample)  # the rates and clock fit: after the decisions
        elif isinstance(msg, Status):
            self.status, self.status_time = msg, now
        elif isinstance(msg, Identify):
            # IDENTIFY is sent unsolicited only after a reset: seq and clock start over
            if self.identify is not None:
                self.tracker.device_restarted()
            self.identify, self.identify_time = msg, now
        for mcb in self._message_cbs:
            self._call(mcb, msg, now)

    def _call(self, fn: Callable[..., None], *args: Any) -> None:
        try:
            fn(*args)
        except Exception:
            self.callback_errors += 1
            log.exception("stream callback %r failed", fn)

    def _check_stale(self, now: float) -> None:
        with self._stale_lock:  # the state changes once; the callbacks run outside it
            stale = self.is_stale(now)
            if stale == self._stale_state:
                return
            if (self._stale_state is None and stale
                    and now - self._started_at < self.stale_after):
                return  # give a fresh stream its first stale_after before crying
            self._stale_state = stale
        for cb in self._stale_cbs:
            self._call(cb, stale)
