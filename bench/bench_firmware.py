"""Firmware figures: instructions per SAMPLE frame (callgrind), bytes per sample, and the
STM32F405 images' flash and RAM (arm-none-eabi-size) against the 32 KiB / 8 KiB budgets.

    python bench/bench_firmware.py [--json bench/results.json]

Callgrind counts instructions, not seconds, so the figure is the same on a loaded
machine. Per-sample cost = (I(2N) - I(N)) / N, which cancels start-up and libc set-up.
The baseline is the same two quaternions printed as an Arduino-style text line.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, Figure, json_arg, report  # noqa: E402

N = 20000
FLASH_BUDGET, RAM_BUDGET = 32 * 1024, 8 * 1024
IMAGES = {"board": ROOT / "build/stm32f405/ergoglove.elf",
          "qemu": ROOT / "build/stm32f405-qemu/ergoglove.elf"}


def image_figures() -> list[Figure]:
    """flash = text + data, RAM = data + bss (what tests/firmware/test_image_size.py checks)."""
    if shutil.which("arm-none-eabi-size") is None:
        raise SystemExit("arm-none-eabi-size not found (apt-get install binutils-arm-none-eabi)")
    if not all(p.exists() for p in IMAGES.values()):
        subprocess.run(["make", "-s", "firmware-stm32"], cwd=ROOT, check=True)
    out = []
    cmd = "make firmware-stm32 && python bench/bench_firmware.py"
    for name, elf in IMAGES.items():
        line = subprocess.run(["arm-none-eabi-size", str(elf)], capture_output=True, text=True,
                              check=True).stdout.splitlines()[1].split()
        text, data, bss = (int(v) for v in line[:3])
        what = "board image" if name == "board" else "QEMU image (with the BNO055 model)"
        out += [Figure(f"firmware: STM32F405 {what} flash", text + data, "B",
                       "32 KiB flash budget", FLASH_BUDGET, "lower", cmd),
                Figure(f"firmware: STM32F405 {what} RAM", data + bss, "B",
                       "8 KiB RAM budget", RAM_BUDGET, "lower", cmd)]
    return out


def build(out: Path) -> Path:
    exe = out / "bench_encoder"
    srcs = [ROOT / "bench/c/bench_encoder.c", *sorted((ROOT / "firmware/core").glob("*.c"))]
    subprocess.run(["cc", "-std=c11", "-O2", f"-I{ROOT / 'firmware/core'}", *map(str, srcs),
                    "-lm", "-o", str(exe)], check=True)
    return exe


def instructions(exe: Path, mode: str, n: int, tmp: Path) -> int:
    out = tmp / f"cg.{mode}.{n}"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                    str(exe), mode, str(n)], check=True, capture_output=True)
    text = out.read_text()
    m = re.search(r"^summary:\s+(\d+)", text, re.M) or re.search(r"^totals:\s+(\d+)", text, re.M)
    if m is None:
        raise RuntimeError("no callgrind summary")
    return int(m.group(1))


def per_sample(exe: Path, mode: str, tmp: Path) -> float:
    return (instructions(exe, mode, 2 * N, tmp) - instructions(exe, mode, N, tmp)) / N


def main() -> int:
    if shutil.which("valgrind") is None:
        print("valgrind not found: install it (apt-get install valgrind)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        exe = build(tmp)
        binary = per_sample(exe, "binary", tmp)
        text = per_sample(exe, "text", tmp)
        b_bytes = int(subprocess.run([str(exe), "binary", str(N)], capture_output=True,
                                     text=True, check=True).stdout) / N
        t_bytes = int(subprocess.run([str(exe), "text", str(N)], capture_output=True,
                                     text=True, check=True).stdout) / N
    cmd = "python bench/bench_firmware.py"
    report([
        Figure("firmware: instructions per SAMPLE frame (encode + CRC + COBS)", binary,
               "instructions", "Arduino-style text line of the same quaternions", text,
               "lower", cmd),
        Figure("wire: bytes per sample", b_bytes, "bytes",
               "Arduino-style text line (8 floats, 4 decimals)", t_bytes, "lower", cmd),
        *image_figures(),
    ], json_arg())
    return 0


if __name__ == "__main__":
    sys.exit(main())
