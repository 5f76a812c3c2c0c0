"""Fixtures for the firmware image checks: the STM32F405 images, built on demand.

Tests that need the ARM toolchain skip, with the reason, where it is missing, except
under CI=true, where they fail (CI installs gcc-arm-none-eabi libnewlib-arm-none-eabi)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from fw_helpers import need_tool

ROOT = Path(__file__).resolve().parents[2]
BOARD_ELF = ROOT / "build" / "stm32f405" / "ergoglove.elf"
QEMU_ELF = ROOT / "build" / "stm32f405-qemu" / "ergoglove.elf"


@pytest.fixture(scope="session")
def stm32_images() -> tuple[Path, Path]:
    """(board ELF, QEMU ELF), after an incremental ``make firmware-stm32``."""
    need_tool("arm-none-eabi-gcc")
    r = subprocess.run(["make", "-s", "firmware-stm32"], cwd=ROOT, capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.fail(f"make firmware-stm32 failed:\n{r.stdout}\n{r.stderr}")
    return BOARD_ELF, QEMU_ELF
