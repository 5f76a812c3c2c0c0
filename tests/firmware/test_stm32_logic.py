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


def test_port_logic_on_the_host(tmp_path: Path) -> None:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.fail("no host C compiler")
    exe = tmp_path / "test_stm32_logic"
    cmd = [cc, "-std=c11", "-Wall", "-Wextra", "-Werror", "-g",
           "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
           f"-I{PORT}", f"-I{ROOT / 'firmware' / 'core'}",
           str(ROOT / "tests" / "firmware" / "c" / "test_stm32_logic.c"),
           str(PORT / "can_util.c"), str(PORT / "i2c_timing.c"), str(PORT / "flash_log.c"),
           "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr
    assert " 0 failures" in r.stdout


def test_clock_security_on_the_host(tmp_path: Path) -> None:
    """sys.c against fake RCC/FLASH/TIM2/SysTick registers: the clock security system
    is on once the core runs from the crystal, and a runtime HSE failure (CSSF, the NMI)
    leaves the clocks of an HSI-only start, reported once (test_stm32_clock.c)."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.fail("no host C compiler")
    exe = tmp_path / "test_stm32_clock"
    cmd = [cc, "-std=c11", "-Wall", "-Wextra", "-Werror", "-g",
           "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
           "-DEG_STM32_HOST_TEST", f"-I{PORT}", f"-I{ROOT / 'firmware' / 'core'}",
           str(ROOT / "tests" / "firmware" / "c" / "test_stm32_clock.c"),
           str(PORT / "sys.c"), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr
    assert " 0 failures" in r.stdout


def test_board_retimes_after_a_clock_failure(tmp_path: Path) -> None:
    """board_hw.c against fake I2C/CAN registers: after an HSE failure the I2C
    controllers are retimed for 16 MHz and CAN stops (node 0), as an HSI-only start
    refuses it; a change CAN tolerates keeps it (test_stm32_board_clock.c)."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.fail("no host C compiler")
    exe = tmp_path / "test_stm32_board_clock"
    port = [PORT / f for f in ("board_hw.c", "i2c.c", "i2c_timing.c", "can.c", "can_util.c",
                               "flash_log.c", "sys.c")]
    core = [ROOT / "firmware" / "core" / f for f in ("eg_can.c", "eg_proto.c", "eg_i2c_gap.c")]
    cmd = [cc, "-std=c11", "-Wall", "-Wextra", "-Werror", "-g",
           "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
           "-DEG_STM32_HOST_TEST", f"-I{PORT}", f"-I{ROOT / 'firmware' / 'core'}",
           str(ROOT / "tests" / "firmware" / "c" / "test_stm32_board_clock.c"),
           *map(str, port), *map(str, core), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr
    assert " 0 failures" in r.stdout
