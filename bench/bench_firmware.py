"""Firmware figures: Cortex-M4 instructions per SAMPLE frame (QEMU), bytes per sample, and
the STM32F405 images' flash and RAM (arm-none-eabi-size) against the 32 KiB / 8 KiB budgets.

    python bench/bench_firmware.py [--json bench/results.json]

Instructions are counted on the target, not on x86: bench/c/bench_encoder.c is built
for the STM32F405 with the firmware's own flags (arm-none-eabi-gcc -mcpu=cortex-m4 -Os)
and run bare metal under ``qemu-system-arm -M netduinoplus2`` translating one guest
instruction per block (``-accel tcg,one-insn-per-tb=on``, ``-singlestep`` before QEMU 8.1)
with ``-d exec,nochain``: every executed instruction is one "Trace" line of the exec log.
Counts, not seconds, so the figure is the same on a loaded machine. Per-sample cost =
(I(2N) - I(N)) / N, which cancels start-up. QEMU has no cycle model of the M4, so no
cycles are claimed. Baselines, same fields on the same core: the line an Arduino sketch
prints with Print::printFloat(q, 4) (its algorithm, double precision as on ARM cores),
and the same line with the raw int16 quaternions as integers.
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


CORE = [ROOT / "firmware/core" / f for f in ("eg_frame.c", "eg_cobs.c", "eg_crc.c",
                                              "eg_proto.c")]
M4_FLAGS = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-std=c11",
            "-Os", "-ffunction-sections", "-fdata-sections"]  # as firmware/ports/stm32f405
MODES = {"binary": 0, "printfloat": 1, "intline": 2}
GOAL = 1000  # issue 18: encode + CRC + COBS under 1,000 Cortex-M4 instructions


def build_host(out: Path) -> Path:
    exe = out / "bench_encoder"
    subprocess.run(["cc", "-std=c11", "-O2", f"-I{ROOT / 'firmware/core'}",
                    str(ROOT / "bench/c/bench_encoder.c"), *map(str, CORE), "-lm", "-o",
                    str(exe)], check=True)
    return exe


def build_m4(out: Path) -> tuple[Path, int]:
    """The bare-metal ELF and the address of its g_bench_args (mode, N)."""
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-nm", "qemu-system-arm"):
        if shutil.which(tool) is None:
            raise SystemExit(f"{tool} not found (apt-get install gcc-arm-none-eabi "
                             "libnewlib-arm-none-eabi qemu-system-arm)")
    elf = out / "bench_encoder_m4.elf"
    port = ROOT / "firmware/ports/stm32f405"
    subprocess.run(["arm-none-eabi-gcc", *M4_FLAGS, "-DEG_BENCH_M4",
                    f"-I{ROOT / 'firmware/core'}", f"-I{port}",
                    str(ROOT / "bench/c/bench_encoder.c"), str(port / "startup.c"),
                    *map(str, CORE), "-nostartfiles", "--specs=nano.specs",
                    "-Wl,--gc-sections", f"-T{port / 'stm32f405.ld'}", "-lm", "-lc", "-lgcc",
                    "-o", str(elf)], check=True)
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True,
                        check=True).stdout
    m = re.search(r"^([0-9a-f]+) \w g_bench_args$", nm, re.M)
    if m is None:
        raise RuntimeError("g_bench_args not in the ELF")
    return elf, int(m.group(1), 16)


def _one_insn_flag() -> list[str]:
    v = subprocess.run(["qemu-system-arm", "--version"], capture_output=True, text=True,
                       check=True).stdout
    m = re.search(r"version (\d+)\.(\d+)", v)
    major, minor = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
    return ["-accel", "tcg,one-insn-per-tb=on"] if (major, minor) >= (8, 1) else ["-singlestep"]


def m4_instructions(elf: Path, args_addr: int, mode: str, n: int) -> int:
    """Instructions QEMU executed from reset to the semihosting exit."""
    cmd = ["qemu-system-arm", "-M", "netduinoplus2", "-nographic", "-monitor", "none",
           "-serial", "null", "-kernel", str(elf),
           "-semihosting-config", "enable=on,target=native",
           "-device", f"loader,addr={args_addr:#x},data={MODES[mode]},data-len=4",
           "-device", f"loader,addr={args_addr + 4:#x},data={n},data-len=4",
           *_one_insn_flag(), "-d", "exec,nochain", "-D", "/dev/stdout"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE)
    assert p.stdout is not None
    count = sum(1 for line in p.stdout if line.startswith(b"Trace "))
    if p.wait(timeout=300) != 0:
        raise RuntimeError(f"qemu exited with {p.returncode}: {' '.join(cmd)}")
    return count


def main() -> int:
    n = 128  # a multiple of the 64 orientations the program cycles through
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        elf, addr = build_m4(tmp)
        per = {m: (m4_instructions(elf, addr, m, 2 * n) - m4_instructions(elf, addr, m, n)) / n
               for m in MODES}
        host = build_host(tmp)
        size = {m: int(subprocess.run([str(host), m, str(n)], capture_output=True, text=True,
                                      check=True).stdout) / n for m in MODES}
    cmd = "python bench/bench_firmware.py"
    what = "firmware: Cortex-M4 instructions per SAMPLE frame (encode + CRC + COBS, QEMU)"
    pf = "Arduino Print::printFloat(q, 4) text line, same fields, Cortex-M4"
    il = "integer text line (raw int16 quaternions), same fields, Cortex-M4"
    report([
        Figure(what, per["binary"], "instructions", pf, per["printfloat"], "lower", cmd),
        Figure(f"{what}, against an integer line", per["binary"], "instructions", il,
               per["intline"], "lower", cmd),
        Figure(f"{what}, against the goal", per["binary"], "instructions",
               "goal of issue 18", GOAL, "lower", cmd),
        Figure("wire: bytes per sample", size["binary"], "bytes",
               "Arduino printFloat text line, same fields", size["printfloat"], "lower", cmd),
        Figure("wire: bytes per sample, against an integer line", size["binary"], "bytes",
               "integer text line, same fields", size["intline"], "lower", cmd),
        *image_figures(),
    ], json_arg())
    return 0


if __name__ == "__main__":
    sys.exit(main())
