"""Start the STM32F405 image under QEMU (``-M netduinoplus2``) as a glove on a pty.

The image's USART1 is QEMU's first serial port, a unix socket here; a small proxy thread
moves bytes between that socket and a pty whose path is kept in a symlink, so that the
host opens it exactly like ``glove-sim --pty --link``. The proxy is also where a link
drop (a USB unplug) happens: the pty is closed for the drop and a new one appears behind
the same symlink, while the glove keeps running (its bytes meanwhile are lost).

Test options reach the image as a block that QEMU's generic loader writes into its RAM
before the CPU starts (see firmware/ports/stm32f405/board_qemu.c). Offsets saved by the
glove persist in ``store/qemu-offsets.bin``: saved from guest RAM at exit (QMP
``pmemsave``) and loaded at the next start. Ground truth comes from the image's USART2
(QEMU's second serial port, a file) and is written as glove-sim's text truth log.

Timing: without ``-icount`` QEMU's virtual clock, which drives SysTick, follows the
host's clock, so the glove samples at 100 Hz of real time, like the board.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import shutil
import socket
import struct
import subprocess
import tempfile
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

ROOT = Path(__file__).resolve().parents[2]
ELF = ROOT / "build" / "stm32f405-qemu" / "ergoglove.elf"
BOARD_NAME = "stm32f405-qemu"

CFG_MAGIC = 0x43514745  # "EGQC"
CFG_VERSION = 2
CFG_TRUTH = 1 << 0
CFG_STORE_LOADED = 1 << 1
CFG_TIMING = 1 << 2
MAX_FAULTS = 8
RAM_SECTOR_SIZE = 1024
#: egsim_fault_t (firmware/sim/egsim_bno055.h), by glove-sim's --fault names
FAULT_KINDS = {"nack": 1, "stuck": 2, "zeros": 3, "reset": 4, "unplug": 5, "syserr": 6,
               "wedged": 7}
SENSORS = {"hand": 0, "forearm": 1}
TRUTH_RECORD = struct.Struct("<HHI8d")


class Options(Protocol):
    """The fields of tests/hil/conftest.py's GloveOptions this launcher understands."""

    rate: int | None
    seq0: int | None
    t0_us: int | None
    faults: list[str]
    link_drop: str | None
    truth: bool
    store: Path | None
    seed: int | None
    timing_seed: int | None


def missing_tools() -> str | None:
    """Why the QEMU glove cannot run here (None if it can)."""
    for tool in ("qemu-system-arm", "arm-none-eabi-gcc", "arm-none-eabi-nm"):
        if shutil.which(tool) is None:
            return f"{tool} not found (apt-get install gcc-arm-none-eabi " \
                   "libnewlib-arm-none-eabi qemu-system-arm)"
    return None


def build_image() -> None:
    """``make firmware-stm32`` (incremental); raises with the output if it fails."""
    r = subprocess.run(["make", "-s", "firmware-stm32"], cwd=ROOT, capture_output=True,
                       text=True)
    if r.returncode != 0 or not ELF.exists():
        raise RuntimeError(f"make firmware-stm32 failed:\n{r.stdout}\n{r.stderr}")


def symbols(elf: Path = ELF) -> dict[str, int]:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    syms: dict[str, int] = {}
    for line in out.splitlines():
        f = line.split()
        if len(f) == 3:
            syms[f[2]] = int(f[0], 16)
    return syms


def parse_fault(spec: str) -> tuple[int, int, int, int]:
    """``"hand:nack:1.6:1.0"`` -> (sensor, kind, at_ms, dur_ms or -1)."""
    parts = spec.split(":")
    if len(parts) not in (3, 4) or parts[0] not in SENSORS or parts[1] not in FAULT_KINDS:
        raise ValueError(f"bad fault spec {spec!r} (SENSOR:KIND:AT[:DUR])")
    at_ms = round(float(parts[2]) * 1000)
    dur_ms = round(float(parts[3]) * 1000) if len(parts) == 4 else -1
    return SENSORS[parts[0]], FAULT_KINDS[parts[1]], at_ms, dur_ms


def config_block(o: Options, store_loaded: bool) -> bytes:
    faults = [parse_fault(f) for f in o.faults]
    if len(faults) > MAX_FAULTS:
        raise ValueError(f"at most {MAX_FAULTS} faults")
    flags = (CFG_TRUTH if o.truth else 0) | (CFG_STORE_LOADED if store_loaded else 0)
    if o.timing_seed is not None:
        flags |= CFG_TIMING
    head = struct.pack("<8I", CFG_MAGIC, CFG_VERSION, flags, o.rate or 0, o.seq0 or 0,
                       (o.t0_us or 0) & 0xFFFFFFFF, o.seed or 0, len(faults))
    body = b"".join(struct.pack("<IIIi", *f) for f in faults)
    tail = struct.pack("<I", (o.timing_seed or 0) & 0xFFFFFFFF)
    return head + body.ljust(16 * MAX_FAULTS, b"\0") + tail


def truth_to_text(src: Path, dst: Path) -> None:
    data = src.read_bytes() if src.exists() else b""
    n = len(data) // TRUTH_RECORD.size
    with dst.open("w") as f:
        for i in range(n):
            seq, _, t_us, *q = TRUTH_RECORD.unpack_from(data, i * TRUTH_RECORD.size)
            f.write(f"{seq} {t_us} " + " ".join(f"{v:.9f}" for v in q) + "\n")


@dataclass
class PtyProxy:
    """Bytes between QEMU's serial socket and a pty behind the symlink ``link``."""

    sock: socket.socket
    link: Path
    drop_at: float | None = None  # seconds after start
    drop_for: float = 0.0
    max_buffer: int = 65536
    stop_event: threading.Event = field(default_factory=threading.Event)

    def start(self) -> None:
        self.t0 = time.monotonic()
        self._open_pty()
        self.thread = threading.Thread(target=self._run, daemon=True, name="qemu-pty-proxy")
        self.thread.start()

    def _open_pty(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # held open: the master never sees a hang-up
        os.set_blocking(self.master, False)
        tmp = self.link.with_name(self.link.name + ".tmp")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(os.ttyname(self.slave))
        tmp.replace(self.link)

    def _close_pty(self) -> None:
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self.master = self.slave = -1
        with contextlib.suppress(FileNotFoundError):
            self.link.unlink()

    def _run(self) -> None:
        out = bytearray()
        dropped = False
        while not self.stop_event.is_set():
            t = time.monotonic() - self.t0
            if self.drop_at is not None and not dropped and t >= self.drop_at:
                self._close_pty()
                out.clear()  # in flight with the cable
                dropped = True
            if dropped and self.master < 0 and t >= (self.drop_at or 0) + self.drop_for:
                self._open_pty()
            fds = [self.sock] + ([self.master] if self.master >= 0 else [])
            wfds = [self.master] if out and self.master >= 0 else []
            r, w, _ = select.select(fds, wfds, [], 0.01)
            if self.sock in r:
                data = self.sock.recv(65536)
                if not data:
                    return  # QEMU exited
                if self.master >= 0 and len(out) + len(data) <= self.max_buffer:
                    out += data
            if self.master >= 0 and self.master in r:
                with contextlib.suppress(BlockingIOError, OSError):
                    self.sock.sendall(os.read(self.master, 4096))
            if out and self.master >= 0:
                with contextlib.suppress(BlockingIOError, OSError):
                    n = os.write(self.master, out)
                    del out[:n]

    def close(self) -> None:
        self.stop_event.set()
        self.thread.join(timeout=2)
        self._close_pty()


class QemuGlove:
    """A running QEMU glove: ``port`` (the pty symlink), ``pid``, ``truth_path``,
    ``board_name``; ``stop()`` saves the offsets RAM (with a store) and ends QEMU."""

    board_name = BOARD_NAME

    def __init__(self, o: Options, workdir: Path) -> None:
        syms = symbols()
        self.workdir = workdir
        self.store = o.store
        self._rundir = Path(tempfile.mkdtemp(prefix="egq"))  # short unix socket paths
        self._serial = self._rundir / "serial.sock"
        self._qmp = self._rundir / "qmp.sock"
        self._truth_bin = workdir / "truth.bin"
        self.truth_path: Path | None = workdir / "truth.txt" if o.truth else None
        self._ram_sector = syms["g_ram_sector"]
        store_file = self.store / "qemu-offsets.bin" if self.store else None
        store_loaded = (store_file is not None and store_file.exists()
                        and store_file.stat().st_size == RAM_SECTOR_SIZE)
        cfg = workdir / "qemu-cfg.bin"
        cfg.write_bytes(config_block(o, store_loaded))
        cmd = ["qemu-system-arm", "-M", "netduinoplus2", "-nographic", "-monitor", "none",
               "-kernel", str(ELF),
               "-serial", f"unix:{self._serial},server=on,wait=on",
               "-serial", f"file:{self._truth_bin}" if o.truth else "null",
               "-qmp", f"unix:{self._qmp},server=on,wait=off",
               "-device", f"loader,file={cfg},addr={syms['g_qemu_cfg']:#x},force-raw=on"]
        if store_loaded:
            cmd += ["-device", f"loader,file={store_file},addr={self._ram_sector:#x},"
                    "force-raw=on"]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT)
        sock = self._connect(self._serial, 10.0)
        drop_at, drop_for = None, 0.0
        if o.link_drop:
            a, _, d = o.link_drop.partition(":")
            drop_at, drop_for = float(a), float(d)
        self.link = workdir / "glove.pty"
        self.proxy = PtyProxy(sock, self.link, drop_at, drop_for)
        self.proxy.start()
        self.port = str(self.link)

    def _connect(self, path: Path, timeout: float) -> socket.socket:
        deadline = time.monotonic() + timeout
        while True:
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                s.connect(str(path))
                return s
            except OSError:
                s.close()
                if self.proc.poll() is not None:
                    out = self.proc.stdout.read().decode() if self.proc.stdout else ""
                    raise RuntimeError(f"qemu-system-arm exited: {out}") from None
                if time.monotonic() > deadline:
                    raise TimeoutError(f"QEMU did not open {path}") from None
                time.sleep(0.02)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def _qmp_command(self, *commands: dict[str, object]) -> None:
        with self._connect(self._qmp, 5.0) as s:
            f = s.makefile("rw")
            f.readline()  # greeting
            for c in ({"execute": "qmp_capabilities"}, *commands):
                f.write(json.dumps(c) + "\n")
                f.flush()
                while True:  # skip asynchronous events
                    reply = json.loads(f.readline() or "{}")
                    if "return" in reply or "error" in reply or not reply:
                        break
                if "error" in reply:
                    raise RuntimeError(f"QMP {c}: {reply['error']}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                if self.store is not None:
                    self._qmp_command({"execute": "pmemsave", "arguments": {
                        "val": self._ram_sector, "size": RAM_SECTOR_SIZE,
                        "filename": str(self.store / "qemu-offsets.bin")}})
                self._qmp_command({"execute": "quit"})
            except (OSError, RuntimeError, TimeoutError, ValueError):
                pass
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proxy.close()
        if self.truth_path is not None:
            truth_to_text(self._truth_bin, self.truth_path)
        shutil.rmtree(self._rundir, ignore_errors=True)


def qemu_launcher(o: Options, workdir: Path) -> QemuGlove:
    """The ``ERGOGLOVE_HIL_LAUNCHER`` factory (tests/hil/conftest.py)."""
    return QemuGlove(o, workdir)
