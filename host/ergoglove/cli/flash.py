"""``ergoglove flash``: write a firmware image with the board's usual tool, then check with
IDENTIFY that the glove answers with the expected firmware version.

    ergoglove flash --board stm32f405 --port /dev/ttyUSB0              # st-flash
    ergoglove flash --board stm32f405 --tool dfu-util --port /dev/ttyUSB0
    ergoglove flash --board esp32 --port /dev/ttyUSB0                  # pio run -t upload
    ergoglove flash --board esp32 --tool esptool --image firmware.bin --port /dev/ttyUSB0

The tool's executable can be replaced (a wrapper, a fake in tests) with ``--tool-path``
or the ``ERGOGLOVE_FLASH_TOOL`` environment variable; ``--dry-run`` prints the command.
The expected version is ``--expect-version``, else that of this source tree
(firmware/core/eg_glove.h); without either, the check is skipped with a warning.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import time
from pathlib import Path

from ._common import CliError, add_port_args, eprint

ROOT = Path(__file__).resolve().parents[3]
GLOVE_H = ROOT / "firmware" / "core" / "eg_glove.h"

#: board -> (default tool, default image)
BOARDS: dict[str, tuple[str, Path]] = {
    "stm32f405": ("st-flash", ROOT / "build" / "stm32f405" / "ergoglove.bin"),
    "esp32": ("pio", ROOT / ".pio" / "build" / "esp32" / "firmware.bin"),
}
TOOLS = ("st-flash", "dfu-util", "pio", "esptool")


def image_candidates(board: str, env: dict[str, str] | None = None) -> list[Path]:
    """Where ``flash`` looks for a board's image when --image is not given, in order
    (docs/host.md): $ERGOGLOVE_FIRMWARE_DIR/<board>/, the per-user
    $XDG_DATA_HOME/ergoglove/firmware/<board>/ (~/.local/share/...), then the build
    directory of the source tree this package runs from, if it is one."""
    env = dict(os.environ) if env is None else env
    name = BOARDS[board][1].name
    out = []
    if env.get("ERGOGLOVE_FIRMWARE_DIR"):
        out.append(Path(env["ERGOGLOVE_FIRMWARE_DIR"]).expanduser() / board / name)
    data = env.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    out.append(Path(data) / "ergoglove" / "firmware" / board / name)
    if (ROOT / "firmware").is_dir():  # a source tree, not an installed wheel
        out.append(BOARDS[board][1])
    return out


def default_image(board: str) -> Path:
    found = [p for p in image_candidates(board) if p.is_file()]
    return found[0] if found else image_candidates(board)[0]
STM32_FLASH_BASE = "0x08000000"
ESP32_APP_OFFSET = "0x10000"


def tree_version(header: Path = GLOVE_H) -> tuple[int, int, int] | None:
    """EG_FW_VERSION_MAJOR/MINOR/PATCH from the firmware core, if the tree is here."""
    try:
        text = header.read_text()
    except OSError:
        return None
    parts = []
    for name in ("MAJOR", "MINOR", "PATCH"):
        m = re.search(rf"#define\s+EG_FW_VERSION_{name}\s+(\d+)u?", text)
        if m is None:
            return None
        parts.append(int(m.group(1)))
    return parts[0], parts[1], parts[2]


def parse_version(s: str) -> tuple[int, int, int]:
    m = re.fullmatch(r"(\d+)\.(\d+)\.(\d+)", s.strip())
    if m is None:
        raise argparse.ArgumentTypeError(f"version must be MAJOR.MINOR.PATCH, not {s!r}")
    return int(m.group(1)), int(m.group(2)), int(m.group(3))


def tool_command(tool: str, exe: str, board: str, image: Path, port: str | None,
                 baud: int) -> list[str]:
    """The command line of the board's usual tool."""
    if tool == "st-flash":
        return [exe, "--reset", "write", str(image), STM32_FLASH_BASE]
    if tool == "dfu-util":
        return [exe, "-a", "0", "-s", f"{STM32_FLASH_BASE}:leave", "-D", str(image)]
    if tool == "pio":
        cmd = [exe, "run", "-d", str(ROOT), "-e", board, "-t", "upload"]
        return cmd + (["--upload-port", port] if port and board == "esp32" else [])
    if tool == "esptool":
        if not port:
            raise CliError("esptool needs --port")
        return [exe, "--chip", "esp32", "--port", port, "--baud", str(baud), "write_flash",
                "-z", ESP32_APP_OFFSET, str(image)]
    raise CliError(f"unknown tool {tool!r}")


def default_exe(tool: str) -> str:
    return {"esptool": "esptool.py"}.get(tool, tool)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("flash", help="flash the firmware, then check the glove's version",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_port_args(p, can=False)
    p.add_argument("--board", choices=sorted(BOARDS), required=True)
    p.add_argument("--tool", choices=TOOLS, help="flashing tool (default: st-flash for "
                   "stm32f405, pio for esp32)")
    p.add_argument("--tool-path", default=os.environ.get("ERGOGLOVE_FLASH_TOOL"),
                   help="executable to run instead of the tool's usual name "
                        "(default: $ERGOGLOVE_FLASH_TOOL)")
    p.add_argument("--image", type=Path, help="image to write (default: this tree's build)")
    p.add_argument("--expect-version", type=parse_version,
                   help="firmware version the glove must report (default: this tree's)")
    p.add_argument("--boot-wait", type=float, default=1.0,
                   help="seconds to wait after flashing before IDENTIFY (default 1)")
    p.add_argument("--identify-tries", type=int, default=5,
                   help="IDENTIFY attempts while the glove boots (default 5)")
    p.add_argument("--no-verify", action="store_true", help="skip the IDENTIFY check")
    p.add_argument("--dry-run", action="store_true", help="print the command, run nothing")
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    if not (a.boot_wait >= 0):
        raise CliError(f"--boot-wait must be >= 0 seconds, not {a.boot_wait}")
    tool, image = BOARDS[a.board]
    tool = a.tool or tool
    if tool in ("st-flash", "dfu-util") and a.board != "stm32f405":
        raise CliError(f"{tool} flashes the stm32f405, not {a.board}")
    if tool == "esptool" and a.board != "esp32":
        raise CliError(f"esptool flashes the esp32, not {a.board}")
    image = a.image or (image if tool == "pio" else default_image(a.board))
    exe = a.tool_path or default_exe(tool)
    cmd = tool_command(tool, exe, a.board, image, a.port, a.baudrate)
    if tool != "pio" and not image.exists():
        where = (str(image) if a.image else
                 " or ".join(str(p) for p in image_candidates(a.board)))
        if a.dry_run:
            eprint(f"flash: warning: no image at {where} yet (build it first, or give "
                   "--image)")
        else:
            raise CliError(f"no image at {where} (build it first, or give --image)")
    if a.dry_run:
        print(shlex.join(cmd))
        return 0
    eprint(f"flash: {shlex.join(cmd)}")
    try:
        r = subprocess.run(cmd)
    except FileNotFoundError:
        raise CliError(f"{exe} not found (install it, or give --tool-path)") from None
    if r.returncode != 0:
        raise CliError(f"{tool} failed with exit status {r.returncode}")
    if a.no_verify:
        return 0
    expected = a.expect_version or tree_version()
    if expected is None:
        eprint("flash: warning: no expected version (no firmware tree here and no "
               "--expect-version): only checking that the glove answers")
    return verify(a, expected)


def verify(a: argparse.Namespace, expected: tuple[int, int, int] | None) -> int:
    from ..device import Device, DeviceError
    from ..transport import TransportError

    time.sleep(a.boot_wait)
    last: Exception | None = None
    for _ in range(max(1, a.identify_tries)):
        try:
            with Device.open(a.port, timeout=a.timeout, baudrate=a.baudrate) as dev:
                ident = dev.identify()
            break
        except (DeviceError, TransportError, TimeoutError, OSError) as e:
            last = e
            time.sleep(0.5)
    else:
        raise CliError(f"flashed, but the glove on {a.port} does not answer IDENTIFY: {last}")
    got = tuple(ident.fw_version)
    version = ".".join(map(str, got))
    if expected is not None and got != expected:
        raise CliError(f"the glove on {a.port} ({ident.board_name}) reports firmware "
                       f"{version}, expected {'.'.join(map(str, expected))}")
    print(f"flashed {ident.board_name}: firmware {version}, protocol {ident.protocol_version}")
    return 0
