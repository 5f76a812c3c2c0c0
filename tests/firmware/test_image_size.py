"""Budgets of the STM32F405 board image, from arm-none-eabi-size, and no heap in it."""

from __future__ import annotations

import subprocess
from pathlib import Path

from fw_helpers import need_tool

FLASH_BUDGET = 32 * 1024
RAM_BUDGET = 8 * 1024
HEAP_SYMBOLS = {"malloc", "free", "calloc", "realloc", "_malloc_r", "_free_r", "_sbrk",
                "_sbrk_r", "__malloc_av_"}


def size(elf: Path) -> tuple[int, int, int]:
    """(text, data, bss) in Berkeley format; flash = text + data, RAM = data + bss."""
    out = subprocess.run([need_tool("arm-none-eabi-size"), str(elf)], capture_output=True,
                         text=True, check=True).stdout.splitlines()
    text, data, bss = (int(x) for x in out[1].split()[:3])
    return text, data, bss


def test_board_image_within_budget(stm32_images: tuple[Path, Path]) -> None:
    board, _ = stm32_images
    text, data, bss = size(board)
    flash, ram = text + data, data + bss
    print(f"stm32f405 board image: flash {flash} B ({flash / 1024:.1f} KiB), "
          f"RAM {ram} B ({ram / 1024:.1f} KiB, stack included)")
    assert flash < FLASH_BUDGET, f"flash {flash} B >= {FLASH_BUDGET} B"
    assert ram < RAM_BUDGET, f"RAM {ram} B >= {RAM_BUDGET} B"


def test_qemu_image_fits_the_chip(stm32_images: tuple[Path, Path]) -> None:
    # The QEMU variant carries the simulated sensors (double-precision soft float): no
    # budget, but it must fit the STM32F405RG's 896 KiB image area and 128 KiB SRAM.
    _, qemu = stm32_images
    text, data, bss = size(qemu)
    print(f"stm32f405-qemu image: flash {text + data} B, RAM {data + bss} B")
    assert text + data < 896 * 1024 and data + bss < 128 * 1024


def test_no_heap_in_either_image(stm32_images: tuple[Path, Path]) -> None:
    nm = need_tool("arm-none-eabi-nm")
    for elf in stm32_images:
        out = subprocess.run([nm, str(elf)], capture_output=True, text=True,
                             check=True).stdout
        names = {line.split()[-1] for line in out.splitlines() if line.strip()}
        assert not names & HEAP_SYMBOLS, f"{elf.parent.name}: {sorted(names & HEAP_SYMBOLS)}"


def test_offsets_sector_is_outside_the_image(stm32_images: tuple[Path, Path]) -> None:
    # sector 11 (0x080E0000..) is the offsets log; the image must end before it
    board, _ = stm32_images
    text, data, _ = size(board)
    assert 0x08000000 + text + data <= 0x080E0000
    nm = subprocess.run([need_tool("arm-none-eabi-nm"), str(board)], capture_output=True,
                        text=True, check=True).stdout
    syms = {f[-1]: int(f[0], 16) for f in (ln.split() for ln in nm.splitlines()) if len(f) == 3}
    assert syms["__storage_start"] == 0x080E0000
    assert syms["__storage_sector"] == 11
