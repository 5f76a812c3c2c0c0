"""Serial backend on pyserial: any ``serial_for_url`` URL (``/dev/ttyACM0``, ``COM3``,
``socket://host:port``, ``loop://``, ``rfc2217://host:port``).

A read thread moves bytes from the port into a bounded buffer that :meth:`read` drains.
When the port fails (a USB glove unplugged, a pty closed, a socket dropped) the thread
closes it, reports the loss, and reopens the same URL with exponential back-off until it
is back; the new connection is reported through ``on_connect`` in byte order.
"""

from __future__ import annotations

import collections
import contextlib
import errno
import logging
import os
import select
import threading
import time
from typing import Any

import serial  # pyserial

from .base import DataHandler, NotConnectedError, Transport, TransportError
from .switch import READ_THREAD_SWITCH_INTERVAL, SwitchInterval, freeze_start_up

log = logging.getLogger(__name__)

DEFAULT_BAUDRATE = 921600
#: bytes taken from the OS per read: more than a read chunk of the fastest link holds
READ_SIZE = 65536
#: SCHED_FIFO priority of a ``realtime`` read thread: above every normal task, low among
#: real-time ones (Linux's own real-time threads - watchdogs, threaded IRQs - run at 50
#: and 99), see sched(7)
READ_THREAD_RT_PRIORITY = 10
#: set (not "" or "0"), ``realtime`` is on for every SerialTransport not told otherwise:
#: the CLI's commands (record, monitor, station, ...) without a flag each
REALTIME_ENV = "ERGOGLOVE_REALTIME"


class PortInUseError(TransportError):
    """Another process holds the port's exclusive lock: two readers would each get part
    of the stream (gaps and CRC errors in both), so the second one is refused."""


def lock_holder(path: str) -> int | None:
    """The PID holding a flock on ``path`` (Linux /proc/locks), or None if the OS cannot
    tell. pyserial's ``exclusive=True`` takes exactly such a lock."""
    try:
        st = os.stat(path)
        with open("/proc/locks") as f:
            lines = f.read().splitlines()
    except OSError:
        return None
    dev = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in lines:
        parts = line.split()
        # "1: FLOCK  ADVISORY  WRITE 1234 00:19:6 0 EOF" (blocked waiters carry "->")
        if "->" in parts or len(parts) < 6 or parts[1] != "FLOCK":
            continue
        if parts[5] == dev and parts[4].isdigit():
            return int(parts[4])
    return None


def _describe_pid(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            cmd = f.read().replace(b"\0", b" ").decode(errors="replace").strip()
    except OSError:
        return f"PID {pid}"
    return f"PID {pid} ({cmd[:80]})" if cmd else f"PID {pid}"


class _Event:
    __slots__ = ("kind", "exc")

    def __init__(self, kind: str, exc: BaseException | None = None) -> None:
        self.kind = kind
        self.exc = exc


class SerialTransport(Transport):
    """Serial port transport with a read thread and reconnection.

    ``reconnect``: after a link loss, keep reopening the URL (back-off from
    ``backoff_initial`` doubling to ``backoff_max`` seconds). ``max_buffer``: bytes kept
    for a reader that falls behind; beyond it new bytes are discarded and counted in
    :attr:`overflow_bytes` (the decoder then sees a gap, never unbounded memory).

    A device path (not a ``scheme://`` URL) is opened exclusively (a second reader gets
    :class:`PortInUseError` naming the holder's PID), and on every (re)open the bytes
    buffered while nobody read are discarded, counted in :attr:`stale_bytes`: a glove that
    streamed unread for a while must not be taken for live data stamped with the wrong
    times. The OS buffer is flushed, and so is what the device then sends in a burst (a
    USB device's or glove-sim's own transmit buffer): while more than
    ``stale_burst_bytes`` arrive per ``stale_window_s`` - a glove at 100 Hz sends ~70 B
    in 20 ms - the input is old (at most ``stale_max_s`` is spent on it).

    :meth:`set_data_handler`: the read thread hands each chunk to its consumer itself
    (``GloveStream`` decides on it there); the bounded buffer is then not used: a
    consumer slower than the link leaves the bytes in the OS, then the device drops
    frames (the glove counts them, the host sees the sequence gap).

    ``realtime``: the read thread asks the kernel for SCHED_FIFO at
    ``rt_priority`` (sched(7); on Linux a thread's own policy), so a frame's arrival
    preempts the normal tasks at once instead of waiting for the scheduler's turn -
    on a loaded machine that wait, not the host's code, is the tail of frame written ->
    decision (docs/reliability.md, "Latency"). It needs CAP_SYS_NICE or an RLIMIT_RTPRIO
    (``ulimit -r``) of at least ``rt_priority``; refused, the thread runs as before and
    :attr:`realtime_error` says why (logged once). ``None``: on if the environment sets
    :data:`REALTIME_ENV`. The thread blocks in select() between
    chunks, and the kernel's RT throttling (sched_rt_runtime_us) bounds what it can take.

    ``switch_interval``: while the read thread runs, the interpreter's thread switch
    interval is at most this (:mod:`.switch`: a thread woken with bytes otherwise waits
    up to 5 ms for the GIL while another thread computes), and the first such open in
    the process freezes the start-up objects out of the collector's full collections
    (:func:`.switch.freeze_start_up`); ``None`` leaves the interpreter alone.
    """

    def __init__(self, url: str, baudrate: int = DEFAULT_BAUDRATE, *, reconnect: bool = True,
                 backoff_initial: float = 0.02, backoff_max: float = 1.0,
                 max_buffer: int = 8 << 20, poll_interval: float = 0.05,
                 discard_stale: bool = True, stale_burst_bytes: int = 512,
                 stale_window_s: float = 0.02, stale_max_s: float = 1.0,
                 switch_interval: float | None = READ_THREAD_SWITCH_INTERVAL,
                 realtime: bool | None = None, rt_priority: int = READ_THREAD_RT_PRIORITY,
                 **serial_kwargs: Any) -> None:
        super().__init__()
        self.url = url
        self.baudrate = baudrate
        self.reconnect = reconnect
        self.backoff_initial = backoff_initial
        self.backoff_max = backoff_max
        self.max_buffer = max_buffer
        self.poll_interval = poll_interval
        self.discard_stale = discard_stale
        self.stale_burst_bytes = stale_burst_bytes
        self.stale_window_s = stale_window_s
        self.stale_max_s = stale_max_s
        self._serial_kwargs = serial_kwargs
        self._switch = None if switch_interval is None else SwitchInterval(switch_interval)
        if realtime is None:
            realtime = os.environ.get(REALTIME_ENV, "") not in ("", "0")
        self.realtime = realtime
        self.rt_priority = rt_priority
        #: the read thread runs at SCHED_FIFO (``realtime`` granted)
        self.realtime_active = False
        #: why ``realtime`` was refused ("" if it was not asked for or was granted)
        self.realtime_error = ""
        self._port: serial.SerialBase | None = None
        # bytes with the monotonic time the read thread took them from the OS
        self._items: collections.deque[tuple[float, bytes] | _Event] = collections.deque()
        self._buffered = 0
        self._cv = threading.Condition()
        self._wlock = threading.Lock()
        self._closing = threading.Event()
        self._thread: threading.Thread | None = None
        self._open = False
        self._handler: DataHandler | None = None
        self._hand_lock = threading.Lock()  # one handler call at a time, in byte order
        self.handler_errors = 0
        self.overflow_bytes = 0
        self.stale_bytes = 0
        self.disconnects = 0
        self.last_error: BaseException | None = None

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        if self._open:
            return
        try:
            port = self._open_port()
        except PortInUseError:
            raise
        except (serial.SerialException, OSError, ValueError) as e:
            raise TransportError(f"cannot open {self.url}: {e}") from e
        self._port = port
        self._closing.clear()
        self._open = True
        self._push(_Event("connect"))
        if self._switch is not None:
            freeze_start_up()
            self._switch.hold()
        self._thread = threading.Thread(target=self._run, name=f"serial-rx {self.url}",
                                        daemon=True)
        self._thread.start()

    def close(self) -> None:
        if not self._open:
            self._release_switch()  # a read thread that ended by itself
            return
        self._open = False
        self._closing.set()
        port = self._port
        if port is not None:
            with contextlib.suppress(Exception):
                port.cancel_read()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None
        self._release_switch()
        self._close_port()
        with self._cv:
            self._cv.notify_all()

    def _release_switch(self) -> None:
        if self._switch is not None:
            self._switch.release()

    @property
    def is_open(self) -> bool:
        return self._open

    @property
    def connected(self) -> bool:
        return self._open and self._port is not None

    def set_data_handler(self, handler: DataHandler | None) -> bool:
        """Also on an open port: what was buffered for :meth:`read` goes to the handler
        first (on this thread, before the read thread's next chunk); ``None`` buffers
        for :meth:`read` again from the next chunk on."""
        with self._hand_lock:
            with self._cv:
                self._handler = handler
                if handler is None:
                    return True
                pending = list(self._items)
                self._items.clear()
                self._buffered = 0
            for item in pending:
                if isinstance(item, _Event):
                    self._hand_over(handler, item, 0.0)
                else:
                    self._hand_over(handler, item[1], item[0])
        return True

    # ------------------------------------------------------------------ I/O
    def read(self, timeout: float | None = None) -> bytes:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            with self._cv:
                while not self._items:
                    if not self._open:
                        return b""
                    remaining = None if deadline is None else deadline - time.monotonic()
                    if remaining is not None and remaining <= 0:
                        return b""
                    self._cv.wait(remaining)
                item = self._items[0]
                if isinstance(item, _Event):
                    self._items.popleft()
                else:
                    self.last_rx_time = item[0]  # the oldest of the bytes returned
                    chunks = []
                    while self._items and not isinstance(self._items[0], _Event):
                        chunks.append(self._items.popleft()[1])  # type: ignore[index]
                    data = b"".join(chunks)
                    self._buffered -= len(data)
                    return data
            # events are reported outside the lock, in order with the bytes
            if item.kind == "connect":
                self._notify_connect()
            else:
                self._notify_disconnect(item.exc)

    def write(self, data: bytes) -> None:
        if not self._open:
            raise TransportError(f"{self.url} is closed")
        with self._wlock:
            port = self._port
            if port is None:
                raise NotConnectedError(f"{self.url} is disconnected (reconnecting)")
            try:
                port.write(data)
            except (serial.SerialException, OSError) as e:
                raise NotConnectedError(f"write to {self.url} failed: {e}") from e

    # ------------------------------------------------------------------ internals
    @property
    def is_device(self) -> bool:
        return "://" not in self.url

    def _open_port(self) -> serial.SerialBase:
        kwargs = dict(self._serial_kwargs)
        if self.is_device:
            kwargs.setdefault("exclusive", True)
        try:
            port = serial.serial_for_url(self.url, baudrate=self.baudrate,
                                         timeout=self.poll_interval, write_timeout=2.0,
                                         **kwargs)
        except serial.SerialException as e:
            if kwargs.get("exclusive") and e.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                pid = lock_holder(self.url)
                who = _describe_pid(pid) if pid is not None else "another process"
                raise PortInUseError(f"{self.url} is in use by {who}") from None
            raise
        if self.is_device and self.discard_stale:
            # a port that cannot say what it holds is read as it is
            with contextlib.suppress(serial.SerialException, OSError):
                self._discard_stale(port)
        return port

    def _discard_stale(self, port: serial.SerialBase) -> None:
        deadline = time.monotonic() + self.stale_max_s
        waiting = port.in_waiting
        while True:
            port.reset_input_buffer()
            self.stale_bytes += waiting
            if time.monotonic() >= deadline:
                return
            time.sleep(self.stale_window_s)
            waiting = port.in_waiting
            if waiting < self.stale_burst_bytes:
                return  # the rate of a live stream: keep these bytes

    def _close_port(self) -> None:
        with self._wlock:
            port, self._port = self._port, None
        if port is not None:
            with contextlib.suppress(Exception):
                port.close()

    def _push(self, item: bytes | _Event, t: float = 0.0) -> None:
        handler = self._handler
        if handler is not None:  # the live path: _hand_lock alone decides (the setter
            with self._hand_lock:  # changes the handler and delivers under it)
                if self._handler is handler:
                    self._hand_over(handler, item, t)
                    return
        with self._cv:
            handler = self._handler
            if handler is None and isinstance(item, bytes):
                if self._buffered + len(item) > self.max_buffer:
                    self.overflow_bytes += len(item)
                    return
                self._buffered += len(item)
                self._items.append((t, item))
            elif handler is None:
                self._items.append(item)  # type: ignore[arg-type]
            if handler is None:
                self._cv.notify_all()
                return
        with self._hand_lock:  # after a setter's delivery of what was buffered
            if self._handler is handler:
                self._hand_over(handler, item, t)
                return
        self._push(item, t)  # the handler changed meanwhile: as it is now

    def _read_available(self, port: serial.SerialBase) -> tuple[bytes, float]:
        """What the port holds, waiting up to ``poll_interval`` for the first byte, with
        the time it came in. A POSIX port takes one select and one read: pyserial's
        read(1), in_waiting and read(n) cost two of each and an ioctl per chunk, time of
        this thread before the bytes can be handed on (docs/reliability.md, "Latency").
        Other ports (socket://, loop://, Windows) go through pyserial as they are."""
        fd = getattr(port, "fd", None)
        abort = getattr(port, "pipe_abort_read_r", None)  # what cancel_read() writes to
        if not isinstance(fd, int) or not isinstance(abort, int):
            data = port.read(1)
            t = time.monotonic()
            if data:
                waiting = port.in_waiting
                if waiting:
                    data += port.read(waiting)
            return data, t
        try:
            ready, _, _ = select.select([fd, abort], [], [], self.poll_interval)
            if abort in ready:
                os.read(abort, 1000)
                return b"", time.monotonic()
            if not ready:
                return b"", time.monotonic()
            data = os.read(fd, READ_SIZE)
        except BlockingIOError:
            return b"", time.monotonic()
        except InterruptedError:
            return b"", time.monotonic()
        except OSError as e:  # a pty whose other side closed: EIO, as pyserial reports it
            raise serial.SerialException(f"read failed: {e}") from e
        t = time.monotonic()
        if not data:  # what a vanished USB device does (pyserial's own check)
            raise serial.SerialException("device reports readiness to read but returned no "
                                         "data (device disconnected?)")
        return data, t

    def _hand_over(self, handler: DataHandler, item: bytes | _Event, t: float) -> None:
        """The consumer's work, on this thread: an exception is counted and logged, it
        must not end the reading (or the reconnecting) of the link."""
        try:
            if isinstance(item, bytes):
                self.last_rx_time = t
                handler(t, item)
            elif item.kind == "connect":
                self._notify_connect()
            else:
                self._notify_disconnect(item.exc)
        except Exception:
            self.handler_errors += 1
            log.exception("%s: data handler failed", self.url)

    def _enter_realtime(self) -> None:
        """This thread (the read thread) at SCHED_FIFO, or why not."""
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.rt_priority))
        except (AttributeError, OSError) as e:  # not Linux, or not permitted
            self.realtime_error = (f"SCHED_FIFO {self.rt_priority} refused: {e} (needs "
                                   "CAP_SYS_NICE or ulimit -r); the read thread runs at "
                                   "normal priority")
            log.warning("%s: %s", self.url, self.realtime_error)
            return
        self.realtime_active = True

    def _run(self) -> None:
        if self.realtime:
            self._enter_realtime()
        backoff = self.backoff_initial
        while not self._closing.is_set():
            port = self._port
            if port is None:
                try:
                    port = self._open_port()
                except (serial.SerialException, OSError, ValueError, TransportError) as e:
                    self.last_error = e
                    self._closing.wait(backoff)
                    backoff = min(backoff * 2, self.backoff_max)
                    continue
                if self._closing.is_set():
                    with contextlib.suppress(Exception):
                        port.close()
                    break
                backoff = self.backoff_initial
                with self._wlock:
                    self._port = port
                self._push(_Event("connect"))
            try:
                data, t = self._read_available(port)
            except Exception as e:  # pyserial raises several types on a vanished port
                if self._closing.is_set():
                    break
                self.last_error = e
                self.disconnects += 1
                self._close_port()
                self._push(_Event("disconnect", e))
                if not self.reconnect:
                    self._open = False
                    self._release_switch()
                    with self._cv:
                        self._cv.notify_all()
                    break
                continue
            if data:
                self._push(data, t)
