"""The STM32F405 port's register-free logic (bxCAN timing and encodings, I2C/USART
timing, the byte ring, the flash record log) compiled for the host and run under
AddressSanitizer + UndefinedBehaviorSanitizer (tests/firmware/c/test_stm32_logic.c)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PORT = ROOT / "firmware" / "ports" / "stm32f405"


C_TESTS = ROOT / "tests" / "firmware" / "c"


def run_c_test(tmp_path: Path, name: str, sources: list[Path], defines: tuple[str, ...] = ()
               ) -> None:
    """Compile ``tests/firmware/c/<name>.c`` with ``sources`` for the host under ASan and
    UBSan, run it, and require its "0 failures" summary."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.fail("no host C compiler")
    exe = tmp_path / name
    cmd = [cc, "-std=c11", "-Wall", "-Wextra", "-Werror", "-g",
           "-fsanitize=address,undefined", "-fno-sanitize-recover=all", *defines,
           f"-I{PORT}", f"-I{ROOT / 'firmware' / 'core'}", str(C_TESTS / f"{name}.c"),
           *map(str, sources), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr
    assert " 0 failures" in r.stdout


def test_port_logic_on_the_host(tmp_path: Path) -> None:
    run_c_test(tmp_path, "test_stm32_logic",
               [PORT / f for f in ("can_util.c", "i2c_timing.c", "flash_log.c")])


def test_clock_security_on_the_host(tmp_path: Path) -> None:
    """sys.c against fake RCC/FLASH/TIM2/SysTick registers: the clock security system
    is on once the core runs from the crystal, and a runtime HSE failure (CSSF, the NMI)
    leaves the clocks of an HSI-only start, reported once (test_stm32_clock.c)."""
    run_c_test(tmp_path, "test_stm32_clock", [PORT / "sys.c"], ("-DEG_STM32_HOST_TEST",))


def test_board_retimes_after_a_clock_failure(tmp_path: Path) -> None:
    """board_hw.c against fake I2C/CAN registers: after an HSE failure the I2C
    controllers are retimed for 16 MHz and CAN stops (node 0), as an HSI-only start
    refuses it; a change CAN tolerates keeps it (test_stm32_board_clock.c)."""
    port = [PORT / f for f in ("board_hw.c", "i2c.c", "i2c_timing.c", "can.c", "can_util.c",
                               "flash_log.c", "sys.c")]
    core = [ROOT / "firmware" / "core" / f for f in ("eg_can.c", "eg_proto.c", "eg_i2c_gap.c")]
    run_c_test(tmp_path, "test_stm32_board_clock", port + core, ("-DEG_STM32_HOST_TEST",))

