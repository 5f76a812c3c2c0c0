"""Conformance kit: drive every command and edge case of ``protocol/SPEC.md`` over a port
and print a pass/fail table.

``python -m ergoglove.conformance --port P`` (or ``ergoglove conformance --port P``).

Each check is written from the SPEC's text and cites its section. On purpose the kit does
not use the host library's decoder: its own CRC, COBS and body parsing follow sections
1.1-1.3 and 3 directly, so a check passing means the device agrees with the SPEC, not
with our host code. It changes nothing durable on the device except SAVE_OFFSETS (which
stores the offsets the sensors already hold; ``--no-save`` skips it), and it restores the
rate and placement it changes.
"""

from __future__ import annotations

import argparse
import statistics
import struct
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

# section 3 / 4 numbers, as the SPEC gives them
T_SAMPLE, T_STATUS, T_IDENTIFY, T_ACK, T_NACK = 1, 2, 3, 4, 5
C_IDENTIFY, C_START, C_STOP, C_SET_RATE, C_SET_PLACEMENT = 0x81, 0x82, 0x83, 0x84, 0x85
C_READ_OFFSETS, C_WRITE_OFFSETS, C_SAVE_OFFSETS, C_RESET_SENSOR = 0x86, 0x87, 0x88, 0x89
C_GET_STATUS = 0x8A
#: commands that change the device's state: the checks after them give it ``linger``
#: seconds to show it (a query, or a command NACKed, changes nothing to wait for)
C_CHANGES_STATE = frozenset({C_START, C_STOP, C_SET_RATE, C_SET_PLACEMENT, C_WRITE_OFFSETS,
                             C_SAVE_OFFSETS, C_RESET_SENSOR})
E_BAD_FRAME, E_BAD_VERSION, E_UNKNOWN_COMMAND, E_BAD_LENGTH, E_BAD_VALUE = 1, 2, 3, 4, 5
VALID, FAULT, RESET_SEEN, CONFIGURING = 1, 2, 4, 8
ENCODED_MAX = 258


def crc16(data: bytes) -> int:
    """Section 1.1: CRC-16/IBM-3740, bit by bit (deliberately not the library's table)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def cobs_encode(data: bytes) -> bytes:
    """Section 1.2, encoding: chunks up to each zero of data + a virtual zero; a 254-byte
    run is an 0xFF block with no implied zero; no code byte for the virtual zero right
    after an 0xFF block."""
    out = bytearray()
    chunk = bytearray()
    after_ff = False
    for i, b in enumerate(bytes(data) + b"\x00"):
        if b == 0:
            if not (i == len(data) and after_ff and not chunk):
                out += bytes([len(chunk) + 1]) + chunk
            chunk, after_ff = bytearray(), False
            continue
        chunk.append(b)
        after_ff = False
        if len(chunk) == 254:
            out += b"\xff" + chunk
            chunk, after_ff = bytearray(), True
    return bytes(out)


def cobs_decode(enc: bytes) -> bytes | None:
    """Section 1.2, decoding; None if a code byte runs past the end (truncated)."""
    out = bytearray()
    i = 0
    while i < len(enc):
        c = enc[i]
        if c == 0 or i + c > len(enc):
            return None
        out += enc[i + 1 : i + c]
        i += c
        if c < 0xFF and i < len(enc):
            out.append(0)
    return bytes(out)


def frame(ftype: int, body: bytes, version: int = 1) -> bytes:
    f = bytes([version, ftype]) + body
    return f + struct.pack("<H", crc16(f))


def wire(f: bytes) -> bytes:
    return cobs_encode(f) + b"\x00"


def run_257() -> bytes:
    """258 encoded bytes (code 0xFE, 253 bytes, code 0x04, 3 bytes) that decode to a
    257-byte frame with a valid CRC: one byte over section 1's 256."""
    body = bytes((i % 250) + 1 for i in range(251))
    for extra in range(1, 256):
        f = frame(0x7F, body + bytes([0, extra]))
        if f.count(0) == 1:
            return cobs_encode(f)
    raise AssertionError("unreachable: some CRC has no zero byte")


@dataclass
class Frame:
    version: int
    type: int
    body: bytes
    t: float  # host monotonic time of the delimiter
    after_lone_zero: bool  # an empty run (a lone 0x00) came right before it


@dataclass
class Link:
    """A port, a reader thread, and every frame received with its host time."""

    port: str
    baudrate: int = 921600
    frames: list[Frame] = field(default_factory=list)
    errors: dict[str, int] = field(default_factory=lambda: {
        "oversize": 0, "truncated": 0, "crc_errors": 0, "bad_version": 0})
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _stop: threading.Event = field(default_factory=threading.Event)

    def open(self) -> None:
        import serial  # pyserial: TCSANOW, so the glove's post-reset bytes are not flushed

        try:
            self._ser = serial.serial_for_url(self.port, baudrate=self.baudrate, timeout=0.02)
        except (serial.SerialException, OSError, ValueError) as e:
            raise OSError(f"cannot open {self.port}: {e}") from None
        self._thread = threading.Thread(target=self._run, daemon=True, name="conformance")
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self._ser.close()

    def _run(self) -> None:
        buf = bytearray()
        synced = False  # section 1.3: we may have joined mid-frame
        lone = False
        while not self._stop.is_set():
            try:
                data = self._ser.read(4096)
            except Exception:  # a vanished port: stop reading, the checks will time out
                return
            now = time.monotonic()
            for b in data:
                if b != 0:
                    buf.append(b)
                    continue
                run, buf = bytes(buf), bytearray()
                if not synced:
                    synced = True
                    continue
                if not run:
                    lone = True
                    continue
                self._run_done(run, now, lone)
                lone = False

    def _run_done(self, run: bytes, now: float, lone: bool) -> None:
        if len(run) > ENCODED_MAX:
            self.errors["oversize"] += 1
            return
        f = cobs_decode(run)
        if f is not None and len(f) > 256:  # rule 2: 258 encoded bytes can decode to 257
            self.errors["oversize"] += 1
            return
        if f is None or len(f) < 4:
            self.errors["truncated"] += 1
            return
        if crc16(f[:-2]) != struct.unpack_from("<H", f, len(f) - 2)[0]:
            self.errors["crc_errors"] += 1
            return
        if f[0] != 1:
            self.errors["bad_version"] += 1
            return
        with self._lock:
            self.frames.append(Frame(f[0], f[1], f[2:-2], now, lone))

    def send(self, data: bytes) -> None:
        self._ser.write(data)
        self._ser.flush()

    def since(self, i: int, ftype: int | None = None, until: int | None = None
              ) -> list[Frame]:
        """Frames from mark ``i`` (to mark ``until``), of type ``ftype`` if given."""
        with self._lock:
            fs = self.frames[i:until]
        return [f for f in fs if ftype is None or f.type == ftype]

    def mark(self) -> int:
        with self._lock:
            return len(self.frames)

    def wait(self, pred: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            time.sleep(0.01)
        return pred()


@dataclass
class Answer:
    frames: list[Frame]  # the ACK/NACKs with the token when ask() returned

    @property
    def first(self) -> Frame | None:
        return self.frames[0] if self.frames else None

    def nack(self) -> tuple[int, int, int, int] | None:
        f = self.first
        if f is None or f.type != T_NACK or len(f.body) < 4:
            return None
        return f.body[0], f.body[1], f.body[2], f.body[3]


@dataclass
class Result:
    section: str
    name: str
    ok: bool | None  # None: skipped
    detail: str = ""


def reset_flag_checks(hand: Sequence[int], fore: Sequence[int]) -> list[Result]:
    """The flags of the SAMPLEs from a RESET_SENSOR of the hand to its first VALID ones,
    judged by SPEC 3.1 and 4 (pure, so the shared vector ``commanded_reset`` of
    ``sensor_flags.json`` tests the judgment itself)."""
    n_fore = sum(1 for f in fore if f & VALID)
    n_reset = sum(1 for f in hand if f & RESET_SEEN)
    both = sum(1 for f in hand if f & FAULT and f & CONFIGURING)
    return [
        Result("4", "the other sensor keeps streaming during RESET_SENSOR",
               bool(fore) and n_fore >= 0.9 * len(fore), f"{n_fore}/{len(fore)} forearm VALID"),
        Result("3.1", "hand not VALID during its reset, VALID after",
               any(not f & VALID for f in hand) and bool(hand) and bool(hand[-1] & VALID),
               f"{sum(1 for f in hand if not f & VALID)} not VALID"),
        # the driver re-initialises a chip that answers, or that boots after RESET_SENSOR:
        # CONFIGURING, not FAULT, and never both
        Result("3.1", "CONFIGURING is set while the hand re-initialises",
               any(f & CONFIGURING for f in hand)),
        Result("3.1", "never FAULT and CONFIGURING in one SAMPLE", both == 0,
               f"{both} SAMPLEs with both"),
        Result("3.1", "RESET_SEEN in exactly one SAMPLE after a commanded reset", n_reset == 1,
               f"{n_reset} SAMPLEs"),
    ]


class Conformance:
    """The checks; ``run()`` returns one Result per check, in order."""

    def __init__(self, link: Link, save: bool = True, answer_timeout: float = 3.0) -> None:
        self.link = link
        self.save = save
        self.timeout = answer_timeout
        self.results: list[Result] = []
        self._token = 0
        self.answers: list[tuple[str, Answer]] = []
        self._asked: list[tuple[int, int]] = []  # (token, mark) of each ask, in order

    # -- helpers ---------------------------------------------------------------------
    def token(self) -> int:
        self._token = self._token % 255 + 1  # section 4: hosts use 1-255
        return self._token

    def ask(self, what: str, raw: bytes, token: int, timeout: float | None = None,
            linger: float = 0.15, settle: bool = False) -> Answer:
        """Send ``raw`` (already on-wire bytes, with a lone 0x00 first as section 1.3 asks
        of hosts) and wait for the first ACK/NACK carrying ``token``. Whether it was the
        only one (section 4) is judged by ``answer_checks``: for a host token (1-255,
        unique until it comes round again) over everything received until it is used
        again or the run ends; for token 0 (BAD_FRAME, which any bad frame may draw)
        here, until ``linger`` seconds after the first - which also paces the bad frames
        below the device's NACK rate limit (section 3.5). ``settle``: wait ``linger``
        after the answer all the same (a state change to show)."""
        i = self.link.mark()
        self.link.send(b"\x00" + raw)

        def mine() -> list[Frame]:
            return [f for f in self.link.since(i) if f.type in (T_ACK, T_NACK)
                    and len(f.body) >= 1 and f.body[0] == token]
        self.link.wait(lambda: bool(mine()), timeout or self.timeout)
        if mine() and (token == 0 or settle):
            time.sleep(linger)
        a = Answer(mine())
        self.answers.append((what, a))
        self._asked.append((token, i))
        return a

    def answer_counts(self, linger: float = 0.15) -> list[int]:
        """Per ask, how many ACK/NACKs carried its token (see ``ask``), ``linger``
        seconds after the last ask."""
        time.sleep(linger)
        counts = []
        for k, ((_, a), (token, i)) in enumerate(zip(self.answers, self._asked, strict=True)):
            if token == 0:
                counts.append(len(a.frames))
                continue
            end = next((j for t, j in self._asked[k + 1:] if t == token), None)
            counts.append(sum(1 for f in self.link.since(i, until=end)
                              if f.type in (T_ACK, T_NACK) and len(f.body) >= 1
                              and f.body[0] == token))
        return counts

    def command(self, cmd: int, params: bytes = b"", timeout: float | None = None,
                version: int = 1) -> tuple[int, Answer]:
        t = self.token()
        return t, self.ask(f"0x{cmd:02X}", wire(frame(cmd, bytes([t]) + params, version)), t,
                           timeout, settle=cmd in C_CHANGES_STATE)

    def check(self, section: str, name: str, ok: bool | None, detail: str = "") -> bool:
        self.results.append(Result(section, name, ok, detail))
        return bool(ok)

    def expect_ack(self, section: str, name: str, cmd: int, params: bytes = b"",
                   result_len: int | None = None, timeout: float | None = None
                   ) -> bytes | None:
        t, a = self.command(cmd, params, timeout)
        f = a.first
        if f is None:
            self.check(section, name, False, "no answer")
            return None
        if f.type != T_ACK or len(f.body) < 2 or f.body[1] != cmd:
            self.check(section, name, False, f"got type {f.type} body {f.body.hex()}")
            return None
        res = f.body[2:]
        if result_len is not None and len(res) < result_len:
            self.check(section, name, False, f"result {len(res)} bytes, want {result_len}")
            return None
        self.check(section, name, True, f"token {t}")
        return res

    def expect_nack(self, section: str, name: str, raw: bytes, token: int,
                    want: tuple[int, int, int, int]) -> None:
        a = self.ask(name, raw, token)
        got = a.nack()
        self.check(section, name, got == want,
                   f"NACK {got}" if got == want else f"want NACK {want}, got "
                   + (f"{got}" if got else ("nothing" if a.first is None
                                            else f"type {a.first.type}")))

    def samples(self, i: int) -> list[tuple[int, int, bytes]]:
        """(seq, t_us, body) of SAMPLEs since mark i (section 3.1)."""
        return [(*struct.unpack_from("<HI", f.body), f.body)
                for f in self.link.since(i, T_SAMPLE) if len(f.body) >= 26]

    def sensor_ready(self, *sensors: int, timeout: float = 3.0) -> None:
        """Section 3.5: a sensor operation on a sensor that is not running is answered
        SENSOR_UNAVAILABLE. After an operation (or power-up) a BNO055 restarts its fusion,
        up to ~1 s, so wait for a SAMPLE with the sensor VALID (section 3.1) before the
        next one, as any host must; a sensor that never comes back fails the check."""
        m = self.link.mark()
        self.link.wait(lambda: any(all(b[15 + 10 * k] & VALID for k in sensors)
                                   for _, _, b in self.samples(m)[-1:]), timeout)

    # -- the checks --------------------------------------------------------------------
    def run(self) -> list[Result]:
        for step in (self.stream_checks, self.identify_checks, self.status_checks,
                     self.stop_start_checks, self.rate_checks, self.placement_checks,
                     self.offsets_checks, self.reset_checks, self.validation_checks,
                     self.framing_checks, self.rate_limit_checks, self.answer_checks):
            try:
                step()
            except Exception as e:  # a check that crashes is a failed check, not a crash
                self.check("-", step.__name__, False, f"{type(e).__name__}: {e}")
        return self.results

    def stream_checks(self) -> None:
        # section 1.3: a host sends a lone 0x00, then its first command once it has heard
        # the device (a stopped glove still sends STATUS once a second)
        self.link.send(b"\x00")
        heard = self.link.wait(lambda: self.link.mark() > 0, 2.5)
        self.check("1.3/3.2", "the device is heard within 2.5 s (STATUS at least)", heard)
        # section 4 START: the glove streams from power-up; a previous host may have
        # stopped it, so start it (START is idempotent) and then watch.
        self.command(C_START)
        i = self.link.mark()
        self._streaming_since = (i, time.monotonic())  # status_checks' window starts here
        time.sleep(1.2)
        s = self.samples(i)
        self.check("3.1", "SAMPLEs arrive while streaming", len(s) > 50, f"{len(s)} in 1.2 s")
        bodies = self.link.since(i, T_SAMPLE)
        self.check("3.1", "SAMPLE body is at least 26 bytes",
                   all(len(f.body) >= 26 for f in bodies))
        gaps = [(a[0], b[0]) for a, b in zip(s, s[1:], strict=False)
                if (b[0] - a[0]) % 65536 != 1]
        self.check("3.1", "seq is +1 per SAMPLE (wraps 65535 -> 0)", not gaps,
                   f"gaps {gaps[:3]}" if gaps else f"{len(s)} consecutive")
        dts = [(b[1] - a[1]) % 2**32 for a, b in zip(s, s[1:], strict=False)]
        med = statistics.median(dts) if dts else 0
        self.check("3.1", "t_us period is the rate's (100 Hz: 10 000 us, median)",
                   9_500 <= med <= 10_500, f"median {med} us")
        bad_reserved = bad_invalid = 0
        for _, _, b in s:
            for off in (6, 16):
                flags = b[off + 9]
                if flags & 0xF0:
                    bad_reserved += 1
                if not flags & VALID and any(b[off : off + 9]):
                    bad_invalid += 1
        self.check("3.1", "flags bits 4-7 are sent as 0", bad_reserved == 0,
                   f"{bad_reserved} blocks")
        self.check("3.1", "VALID clear: quaternion and CALIB_STAT are 0", bad_invalid == 0,
                   f"{bad_invalid} blocks")

    def identify_checks(self) -> None:
        res = self.expect_ack("3.4/4", "IDENTIFY is ACKed with an IDENTIFY body", C_IDENTIFY,
                              result_len=16)
        if res is None:
            return
        self.ident = res
        n = res[15]
        self.check("3.3", "IDENTIFY protocol_version is 1", res[3] == 1, f"{res[3]}")
        self.check("3.3", "IDENTIFY name_len <= 32 and body holds the name",
                   n <= 32 and len(res) >= 16 + n, f"name_len {n}, body {len(res)}")
        for k, name in ((7, "hand"), (11, "forearm")):
            self.check("3.3", f"IDENTIFY {name} CHIP_ID is 0xA0 (or 0) and placement 0-7",
                       res[k] in (0, 0xA0) and res[k + 3] <= 7,
                       f"chip 0x{res[k]:02X} placement {res[k + 3]}")

    def status_checks(self) -> None:
        # 2.2 s of STATUS while streaming: from the stream checks' start (a second of it
        # already passed there), else from now
        i, t0 = getattr(self, "_streaming_since", (self.link.mark(), time.monotonic()))
        time.sleep(max(0.0, t0 + 2.2 - time.monotonic()))
        st = self.link.since(i, T_STATUS)
        ts = [f.t for f in st]
        ivs = [b - a for a, b in zip(ts, ts[1:], strict=False)]
        self.check("3.2", "STATUS about once a second", len(st) >= 2
                   and all(0.5 <= x <= 1.5 for x in ivs), f"{len(st)} in 2.2 s, {ivs}")
        self.check("3.2", "STATUS body is at least 44 bytes (1.4)", bool(st)
                   and all(len(f.body) >= 44 for f in st))
        res = self.expect_ack("3.4/4", "GET_STATUS is ACKed with a STATUS body", C_GET_STATUS,
                              result_len=44)
        if res is not None:
            self.check("3.2", "STATUS streaming is 1 while streaming", res[10] == 1,
                       f"{res[10]}")
            states = [res[11 + 5], res[23 + 5]]
            self.check("3.2", "STATUS driver_state is 0-6", all(s <= 6 for s in states),
                       f"{states}")

    def stop_start_checks(self) -> None:
        if self.expect_ack("4", "STOP is ACKed", C_STOP) is None:
            return
        time.sleep(0.05)
        i = self.link.mark()
        time.sleep(0.4)
        s = self.samples(i)
        self.check("4", "no SAMPLE while stopped", not s, f"{len(s)} samples")
        res = self.expect_ack("3.2", "GET_STATUS while stopped", C_GET_STATUS, result_len=35)
        if res is not None:
            self.check("3.2", "STATUS streaming is 0 while stopped", res[10] == 0)
        before = self.samples(0)
        last = before[-1][0] if before else None
        i = self.link.mark()
        if self.expect_ack("4", "START is ACKed", C_START) is None:
            return
        self.link.wait(lambda: len(self.samples(i)) > 3, 1.0)
        s = self.samples(i)
        self.check("3.1", "seq does not advance while stopped", bool(s) and last is not None
                   and s[0][0] == (last + 1) % 65536,
                   f"last {last}, next {s[0][0] if s else None}")

    def rate_checks(self) -> None:
        if self.expect_ack("4", "SET_RATE 50 is ACKed", C_SET_RATE, struct.pack("<H", 50)) \
                is None:
            return
        time.sleep(0.1)
        i = self.link.mark()
        time.sleep(0.6)
        s = self.samples(i)
        dts = [(b[1] - a[1]) % 2**32 for a, b in zip(s, s[1:], strict=False)]
        med = statistics.median(dts) if dts else 0
        self.check("4", "SET_RATE 50: t_us period 20 000 us (median)",
                   19_000 <= med <= 21_000, f"median {med} us")
        res = self.expect_ack("3.3", "IDENTIFY after SET_RATE", C_IDENTIFY, result_len=16)
        if res is not None:
            rate = struct.unpack_from("<H", res, 4)[0]
            self.check("3.3", "IDENTIFY rate_hz follows SET_RATE", rate == 50, f"{rate}")
        self.expect_ack("4", "SET_RATE 100 is ACKed", C_SET_RATE, struct.pack("<H", 100))

    def placement_checks(self) -> None:
        ident = getattr(self, "ident", None)
        old = ident[14] if ident else 1
        new = 5 if old != 5 else 6
        self.sensor_ready(1)
        if self.expect_ack("4", f"SET_PLACEMENT forearm P{new} is ACKed", C_SET_PLACEMENT,
                           bytes([1, new])) is None:
            return
        res = self.expect_ack("3.3", "IDENTIFY after SET_PLACEMENT", C_IDENTIFY,
                              result_len=16)
        if res is not None:
            self.check("4", "IDENTIFY shows the new placement", res[14] == new, f"P{res[14]}")
        self.sensor_ready(1)
        self.expect_ack("4", f"SET_PLACEMENT forearm back to P{old}", C_SET_PLACEMENT,
                        bytes([1, old]))

    def offsets_checks(self) -> None:
        for sensor in (0, 1):
            self.sensor_ready(sensor)
            res = self.expect_ack("3.4", f"READ_OFFSETS {sensor}: sensor + 22 bytes",
                                  C_READ_OFFSETS, bytes([sensor]), result_len=23)
            if res is None:
                continue
            self.check("3.4", f"READ_OFFSETS {sensor} result names the sensor",
                       res[0] == sensor, f"{res[0]}")
            self.sensor_ready(sensor)
            self.expect_ack("4", f"WRITE_OFFSETS {sensor} (what it holds) is ACKed",
                            C_WRITE_OFFSETS, bytes([sensor]) + res[1:23])
        if not self.save:
            self.check("3.4", "SAVE_OFFSETS both: 0xFF + 44 bytes", None, "--no-save")
            return
        self.sensor_ready(0, 1)
        res = self.expect_ack("3.4", "SAVE_OFFSETS both: 0xFF + 44 bytes", C_SAVE_OFFSETS,
                              b"\xff", result_len=45)
        if res is not None:
            self.check("3.4", "SAVE_OFFSETS both result starts with 0xFF", res[0] == 0xFF)

    def reset_checks(self) -> None:
        # WRITE_OFFSETS just switched the chips through CONFIG, and a BNO055's first fused
        # output after NDOF may take ~1 s: start from both VALID, so that the forearm's own
        # restart is not taken for the hand's reset stopping it.
        m = self.link.mark()
        self.link.wait(lambda: any(b[15] & b[25] & VALID for _, _, b in self.samples(m)[-1:]),
                       3.0)
        i = self.link.mark()
        t0 = time.monotonic()
        if self.expect_ack("4", "RESET_SENSOR hand is ACKed when it runs again",
                           C_RESET_SENSOR, b"\x00", timeout=5.0) is None:
            return
        self.check("4", "RESET_SENSOR takes at least the BNO055's 650 ms reboot",
                   time.monotonic() - t0 >= 0.6, f"{time.monotonic() - t0:.2f} s")
        # running again is not fused yet: the first fused output may take ~1 s more
        self.link.wait(lambda: any(b[15] & VALID for _, _, b in self.samples(i)[-3:]), 3.0)
        s = self.samples(i)
        for r in reset_flag_checks([b[15] for _, _, b in s], [b[25] for _, _, b in s]):
            self.results.append(r)

    def validation_checks(self) -> None:
        def nack(section: str, name: str, cmd: int, params: bytes, err: int, detail: int,
                 version: int = 1) -> None:
            t = self.token()
            raw = wire(frame(cmd, bytes([t]) + params, version))
            self.expect_nack(section, name, raw, t, (t, cmd, err, detail))

        nack("4", "version 2 command: BAD_VERSION, detail 2", C_IDENTIFY, b"",
             E_BAD_VERSION, 2, version=2)
        nack("4", "unknown type 0x99: UNKNOWN_COMMAND, detail 0x99", 0x99, b"",
             E_UNKNOWN_COMMAND, 0x99)
        nack("4", "device-to-host type 0x01 sent: UNKNOWN_COMMAND", 0x01, b"",
             E_UNKNOWN_COMMAND, 0x01)
        nack("4", "IDENTIFY with 2-byte body: BAD_LENGTH, detail 1", C_IDENTIFY, b"\x00",
             E_BAD_LENGTH, 1)
        nack("4", "SET_RATE with 2-byte body: BAD_LENGTH, detail 3", C_SET_RATE, b"\x32",
             E_BAD_LENGTH, 3)
        nack("4", "WRITE_OFFSETS with 23-byte body: BAD_LENGTH, detail 24", C_WRITE_OFFSETS,
             bytes(22), E_BAD_LENGTH, 24)
        nack("4", "SET_RATE 0: BAD_VALUE, detail 1", C_SET_RATE, struct.pack("<H", 0),
             E_BAD_VALUE, 1)
        nack("4", "SET_RATE 101: BAD_VALUE, detail 1", C_SET_RATE, struct.pack("<H", 101),
             E_BAD_VALUE, 1)
        nack("4", "SET_PLACEMENT sensor 2: BAD_VALUE, detail 1", C_SET_PLACEMENT, b"\x02\x00",
             E_BAD_VALUE, 1)
        nack("4", "SET_PLACEMENT P8: BAD_VALUE, detail 2", C_SET_PLACEMENT, b"\x00\x08",
             E_BAD_VALUE, 2)
        for cmd, name in ((C_READ_OFFSETS, "READ_OFFSETS"), (C_SAVE_OFFSETS, "SAVE_OFFSETS"),
                          (C_RESET_SENSOR, "RESET_SENSOR")):
            nack("4", f"{name} sensor 2: BAD_VALUE, detail 1", cmd, b"\x02", E_BAD_VALUE, 1)
        nack("4", "WRITE_OFFSETS sensor 2: BAD_VALUE, detail 1", C_WRITE_OFFSETS,
             b"\x02" + bytes(22), E_BAD_VALUE, 1)

    def framing_checks(self) -> None:
        _, a = self.command(C_GET_STATUS)
        before = struct.unpack_from("<H", a.first.body, 10)[0] if a.first and len(
            a.first.body) >= 12 else None
        good = frame(C_IDENTIFY, b"\x07")
        bad_crc = good[:-2] + bytes([good[-2] ^ 0xFF, good[-1]])
        self.expect_nack("1.3/4", "CRC error: NACK BAD_FRAME token 0, detail 1",
                         wire(bad_crc), 0, (0, 0, E_BAD_FRAME, 1))
        self.expect_nack("1.3/4", "run decoding to < 4 bytes: BAD_FRAME, detail 2",
                         cobs_encode(b"\x01\x81") + b"\x00", 0, (0, 0, E_BAD_FRAME, 2))
        self.expect_nack("1.3/4", "code byte past the end: BAD_FRAME, detail 2",
                         b"\x09\x01\x81" + b"\x00", 0, (0, 0, E_BAD_FRAME, 2))
        self.expect_nack("1.3/4", "run of 300 bytes: BAD_FRAME, detail 3",
                         b"\x55" * 300 + b"\x00", 0, (0, 0, E_BAD_FRAME, 3))
        self.expect_nack("1.3/4", "258-byte run decoding to 257 bytes: BAD_FRAME, detail 3",
                         run_257() + b"\x00", 0, (0, 0, E_BAD_FRAME, 3))
        i = self.link.mark()
        self.link.send(b"\x00\x00\x00")
        time.sleep(0.3)
        n = [f for f in self.link.since(i, T_NACK)]
        self.check("1.3", "empty runs are ignored (no NACK)", not n, f"{len(n)} NACKs")
        _, a = self.command(C_GET_STATUS)
        after = struct.unpack_from("<H", a.first.body, 10)[0] if a.first and len(
            a.first.body) >= 12 else None
        self.check("3.2", "rx_errors counts the 5 bad frames", before is not None
                   and after is not None and (after - before) % 65536 == 5,
                   f"{before} -> {after}")

    def rate_limit_checks(self) -> None:
        """Section 3.5 "Samples first": BAD_FRAME NACKs are rate-limited (a burst of 4,
        then at most 10 a second) and STATUS counts the suppressed ones (section 3.2)."""
        time.sleep(0.5)  # let the limiter's burst refill after the framing checks
        _, a = self.command(C_GET_STATUS)
        r0 = a.first.body[2:] if a.first and a.first.type == T_ACK else b""
        i = self.link.mark()
        self.link.send(b"\x01\x00" * 200)  # 200 truncated frames at once
        time.sleep(0.3)
        n = len([f for f in self.link.since(i, T_NACK) if f.body[:3] == b"\x00\x00\x01"])
        self.check("3.5", "200 bad frames at once: at most 4 + 10/s BAD_FRAME NACKs",
                   1 <= n <= 8, f"{n} NACKs")
        _, a = self.command(C_GET_STATUS)
        r1 = a.first.body[2:] if a.first and a.first.type == T_ACK else b""
        ok = len(r0) >= 44 and len(r1) >= 44  # nacks_suppressed at offset 42 (SPEC 3.2)
        d = (struct.unpack_from("<H", r1, 42)[0] - struct.unpack_from("<H", r0, 42)[0]) \
            % 65536 if ok else None
        self.check("3.2", "STATUS nacks_suppressed counts the NACKs not sent",
                   ok and d == 200 - n, f"+{d}, want {200 - n}")

    def answer_checks(self) -> None:
        many = [(w, n) for (w, _), n in zip(self.answers, self.answer_counts(), strict=True)
                if n > 1]
        none = [w for w, a in self.answers if not a.frames]
        self.check("4", "every command answered by exactly one ACK or NACK",
                   not many and not none, f"{len(self.answers)} commands; >1: {many[:3]}, "
                   f"none: {none[:3]}")
        lone = [w for w, a in self.answers if a.first and not a.first.after_lone_zero]
        self.check("1.3", "a lone 0x00 right before every ACK and NACK", not lone,
                   f"missing before {lone[:3]}")
        e = self.link.errors
        self.check("1.3", "every device frame decodes (no CRC/truncated/oversize/version)",
                   not any(e.values()), f"{e}")


def format_table(results: Sequence[Result]) -> str:
    w = max(len(r.name) for r in results)
    sw = max(len(r.section) for r in results) + 1
    lines = [f"{'SPEC':<{sw}}  {'check':<{w}}  result  detail"]
    for r in results:
        mark = "SKIP" if r.ok is None else ("pass" if r.ok else "FAIL")
        lines.append(f"§{r.section:<{sw - 1}}  {r.name:<{w}}  {mark:<6}  {r.detail}")
    n_fail = sum(1 for r in results if r.ok is False)
    n_pass = sum(1 for r in results if r.ok)
    lines.append(f"{n_pass} passed, {n_fail} failed, {len(results) - n_pass - n_fail} skipped")
    return "\n".join(lines)


def run_port(port: str, baudrate: int = 921600, save: bool = True) -> list[Result]:
    link = Link(port, baudrate)
    link.open()
    try:
        return Conformance(link, save=save).run()
    finally:
        link.close()


def add_args(p: argparse.ArgumentParser, port_required: bool = True) -> None:
    p.add_argument("--port", "-p", required=port_required, default=None,
                   help="serial port or pyserial URL (a pty, /dev/ttyACM0, socket://...)")
    p.add_argument("--baudrate", type=int, default=921600, help="(default 921600)")
    p.add_argument("--no-save", action="store_true",
                   help="skip SAVE_OFFSETS (the only check that writes persistent storage)")


def run_args(a: argparse.Namespace) -> int:
    t0 = time.monotonic()
    results = run_port(a.port, a.baudrate, save=not a.no_save)
    print(format_table(results))
    print(f"run took {time.monotonic() - t0:.1f} s")  # what docs/conformance.md points to
    return 1 if any(r.ok is False for r in results) else 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``ergoglove conformance``."""
    p = sub.add_parser("conformance", help="check a device against protocol/SPEC.md",
                       description="Drive every command and edge case of protocol/SPEC.md "
                       "over a port and print a pass/fail table (exit 1 if a check fails).")
    add_args(p, port_required=False)  # the CLI may take the port from the config file
    p.set_defaults(run=run_args)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m ergoglove.conformance",
                                description="Check a device against protocol/SPEC.md.")
    add_args(p)
    a = p.parse_args(argv)
    try:
        return run_args(a)
    except (OSError, ValueError) as e:
        print(f"ergoglove.conformance: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
