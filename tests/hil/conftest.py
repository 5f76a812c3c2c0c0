"""Hardware-in-the-loop fixtures: start a glove, talk to it through the real serial
transport as a host talks to the board.

How the glove is started is pluggable: ``ERGOGLOVE_HIL_LAUNCHER=package.module:factory``
names a callable ``factory(options: GloveOptions, workdir: Path) -> GloveHandle`` (e.g. a
QEMU image serving a pty). Without it every test runs three times: against build/glove-sim
(built with ``make glove-sim`` if it is missing; a failing build fails the tests, it
never skips them), against build/glove-sim-esp32 (the ESP32 port's main.cpp on the host
Arduino-ESP32 API, ``make glove-sim-esp32``, built the same way; rate, seq0, truth and
the link drop are its host layer's options, main.cpp is as on the board) and against
the STM32F405 image under QEMU (tests/hil_qemu/qemu_glove.py,
built with ``make firmware-stm32``); the QEMU run skips, with the reason, where
qemu-system-arm or the ARM toolchain is missing, except under CI=true, where it fails.

Each glove's simulated BNO055s draw their timings (power-on time, first fused output,
clock stretching) from the datasheet ranges (docs/bno055-model.md) with one seed per
session: ``ERGOGLOVE_HIL_TIMING_SEED`` if set, else under CI=true the fixed FIXED_SEED, else
a random seed; and the start-up test also runs with RANDOM_SEED, drawn anew every session
(CI included). Both are printed in the session header; rerun a failure with them.
"""

from __future__ import annotations

import importlib
import os
import random
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import pytest

from ergoglove.cli.sim_glove import SimGlove

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "build" / "glove-sim"
SIM_ESP32 = ROOT / "build" / "glove-sim-esp32"
sys.path.insert(0, str(ROOT / "tests" / "hil_qemu"))


@dataclass
class GloveOptions:
    """What a test needs from the glove; a launcher maps it to its own flags."""

    rate: int | None = None
    seq0: int | None = None
    t0_us: int | None = None
    faults: list[str] = field(default_factory=list)  # "hand:nack:2.0:1.0"
    link_drop: str | None = None  # "AT:DUR"
    truth: bool = False
    store: Path | None = None
    seed: int | None = None
    timing_seed: int | None = None  # None: the session's TIMING_SEED


def _timing_seed() -> int:
    env = os.environ.get("ERGOGLOVE_HIL_TIMING_SEED")
    if env:
        try:
            return int(env)
        except ValueError:
            raise pytest.UsageError(
                f"ERGOGLOVE_HIL_TIMING_SEED must be an integer, not {env!r}") from None
    if os.environ.get("CI") == "true":
        return FIXED_SEED
    return random.SystemRandom().randrange(1, 2**31)


FIXED_SEED = 20190520
#: the BNO055 timing seed of this session (see the module docstring)
TIMING_SEED = _timing_seed()
#: a seed drawn anew every session, also under CI, for the start-up test
RANDOM_SEED = random.SystemRandom().randrange(1, 2**31)


def pytest_report_header() -> str:
    return (f"HIL BNO055 timing seed: {TIMING_SEED} "
            f"(rerun with ERGOGLOVE_HIL_TIMING_SEED={TIMING_SEED}); "
            f"start-up test also with random seed {RANDOM_SEED}")


class GloveHandle(Protocol):
    port: str  # a path or URL the serial transport opens (stable across link drops)
    truth_path: Path | None
    board_name: str  # what IDENTIFY says

    def stop(self) -> None: ...


@dataclass
class SimHandle:
    sim: SimGlove
    port: str
    truth_path: Path | None
    board_name: str = "glove-sim"

    def stop(self) -> None:
        self.sim.stop()

    @property
    def pid(self) -> int:
        return self.sim.proc.pid


def sim_launcher(o: GloveOptions, workdir: Path) -> SimHandle:
    args: list[str] = []
    for flag, v in (("--rate", o.rate), ("--seq0", o.seq0), ("--t0-us", o.t0_us),
                    ("--link-drop", o.link_drop), ("--seed", o.seed),
                    ("--store", o.store), ("--timing-seed", o.timing_seed)):
        if v is not None:
            args += [flag, str(v)]
    for f in o.faults:
        args += ["--fault", f]
    truth = None
    if o.truth:
        truth = workdir / "truth.txt"
        args += ["--truth", str(truth)]
    link = workdir / "glove.pty"
    sim = SimGlove(args, binary=SIM, link=link)
    return SimHandle(sim, str(link), truth)


def esp32_launcher(o: GloveOptions, workdir: Path) -> SimHandle:
    # main.cpp runs as on the board; --rate, --seq0 and --truth are the host layer's
    # (they adjust what main.cpp passes to eg_glove_init), --link-drop its pty's
    args: list[str] = []
    for flag, v in (("--rate", o.rate), ("--seq0", o.seq0), ("--t0-us", o.t0_us),
                    ("--link-drop", o.link_drop), ("--seed", o.seed), ("--store", o.store),
                    ("--timing-seed", o.timing_seed)):
        if v is not None:
            args += [flag, str(v)]
    for f in o.faults:
        args += ["--fault", f]
    truth = None
    if o.truth:
        truth = workdir / "truth.txt"
        args += ["--truth", str(truth)]
    link = workdir / "glove.pty"
    sim = SimGlove(args, binary=SIM_ESP32, link=link)
    return SimHandle(sim, str(link), truth, board_name="esp32")


Launcher = Callable[[GloveOptions, Path], GloveHandle]


def _built(binary: Path, target: str) -> None:
    if not binary.exists():
        r = subprocess.run(["make", target], cwd=ROOT, capture_output=True, text=True)
        if r.returncode != 0 or not binary.exists():
            pytest.fail(f"`make {target}` failed, HIL tests cannot run:\n{r.stdout}\n"
                        f"{r.stderr}")


def qemu_launcher(o: GloveOptions, workdir: Path) -> GloveHandle:
    import qemu_glove

    return qemu_glove.qemu_launcher(o, workdir)


@pytest.fixture(scope="session",
                params=["env"] if os.environ.get("ERGOGLOVE_HIL_LAUNCHER")
                else ["glove-sim", "glove-sim-esp32", "qemu-stm32f405"])
def launcher(request: pytest.FixtureRequest) -> Launcher:
    """How gloves are started in this session: glove-sim, the QEMU image, or the
    ERGOGLOVE_HIL_LAUNCHER factory."""
    if request.param == "env":
        spec = os.environ["ERGOGLOVE_HIL_LAUNCHER"]
        mod, _, name = spec.partition(":")
        return getattr(importlib.import_module(mod), name)  # type: ignore[no-any-return]
    if request.param == "glove-sim":
        _built(SIM, "glove-sim")
        return sim_launcher
    if request.param == "glove-sim-esp32":
        _built(SIM_ESP32, "glove-sim-esp32")
        return esp32_launcher
    import qemu_glove

    reason = qemu_glove.missing_tools()
    if reason:
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but the QEMU HIL run cannot start: {reason}")
        pytest.skip(f"QEMU HIL run skipped: {reason}")
    try:
        qemu_glove.build_image()
    except RuntimeError as e:
        pytest.fail(str(e))
    return qemu_launcher


StartGlove = Callable[..., GloveHandle]


@pytest.fixture
def start_glove(tmp_path: Path, launcher: Launcher) -> Iterator[StartGlove]:
    """``start_glove(rate=..., faults=[...], ...)`` -> a running glove, stopped after."""
    handles: list[GloveHandle] = []

    def start(**kw: object) -> GloveHandle:
        d = tmp_path / f"glove{len(handles)}"
        d.mkdir()
        kw.setdefault("timing_seed", TIMING_SEED)
        h = launcher(GloveOptions(**kw), d)  # type: ignore[arg-type]
        handles.append(h)
        return h

    yield start
    for h in handles:
        h.stop()
    for h in handles:
        if isinstance(h, SimHandle):
            _check_write_idle_time(h)


def _check_write_idle_time(h: SimHandle) -> None:
    """glove-sim and glove-sim-esp32 report at exit what their simulated chips saw:
    every write must have kept the BNO055's idle time after the previous one (Table 4-8,
    eg_i2c_gap on every port), on the real clock, whatever the test did."""
    err = h.sim.stderr_text()
    seen = re.findall(r"(\w+): (\d+) writes, (\d+) sooner than t_IDLE_wacc", err)
    if h.sim.proc.returncode != 0:
        return  # killed: it reported nothing
    assert seen, err
    assert all(int(soon) == 0 for _, _, soon in seen), f"writes too soon: {seen}"
