"""``ergoglove flash`` with the flashing tool replaced by a fake, and glove-sim standing
in for the freshly flashed glove (it answers IDENTIFY with this tree's version)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from ergoglove.cli import flash
from ergoglove.cli._common import CliError, Parser
from ergoglove.cli.sim_glove import SimGlove

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "build" / "glove-sim"


def parse(argv: list[str]) -> argparse.Namespace:
    p = Parser(prog="ergoglove")
    flash.register(p.add_subparsers())
    return p.parse_args(["flash", *argv])


@pytest.fixture(scope="module")
def glove(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    if not SIM.exists():
        r = subprocess.run(["make", "glove-sim"], cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    link = tmp_path_factory.mktemp("glove") / "glove.pty"
    sim = SimGlove([], binary=SIM, link=link)
    try:
        yield sim.port
    finally:
        sim.stop()


@pytest.fixture
def fake_tool(tmp_path: Path) -> tuple[Path, Path]:
    """An executable that records its arguments (and fails if FAKE_FAIL is set)."""
    log = tmp_path / "calls.jsonl"
    tool = tmp_path / "fake-tool"
    tool.write_text(f"""#!{sys.executable}
import json, os, sys
with open({str(log)!r}, "a") as f:
    f.write(json.dumps(sys.argv[1:]) + "\\n")
sys.exit(int(os.environ.get("FAKE_FAIL", "0")))
""")
    tool.chmod(0o755)
    return tool, log


def calls(log: Path) -> list[list[str]]:
    return [json.loads(x) for x in log.read_text().splitlines()] if log.exists() else []


@pytest.fixture
def image(tmp_path: Path) -> Path:
    p = tmp_path / "ergoglove.bin"
    p.write_bytes(b"\0" * 64)
    return p


def test_stm32_st_flash_then_identify(glove: str, fake_tool: tuple[Path, Path], image: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    tool, log = fake_tool
    a = parse(["--board", "stm32f405", "--port", glove, "--tool-path", str(tool),
               "--image", str(image), "--boot-wait", "0"])
    assert a.run(a) == 0
    assert calls(log) == [["--reset", "write", str(image), "0x08000000"]]
    version = ".".join(map(str, flash.tree_version() or ()))
    assert f"flashed glove-sim: firmware {version}" in capsys.readouterr().out


def test_tool_from_the_environment_and_dfu_util(glove: str, fake_tool: tuple[Path, Path],
                                                image: Path, monkeypatch: pytest.MonkeyPatch
                                                ) -> None:
    tool, log = fake_tool
    monkeypatch.setenv("ERGOGLOVE_FLASH_TOOL", str(tool))
    a = parse(["--board", "stm32f405", "--tool", "dfu-util", "--port", glove,
               "--image", str(image), "--boot-wait", "0"])
    assert a.run(a) == 0
    assert calls(log) == [["-a", "0", "-s", "0x08000000:leave", "-D", str(image)]]


def test_wrong_version_is_an_error(glove: str, fake_tool: tuple[Path, Path],
                                   image: Path) -> None:
    tool, _ = fake_tool
    a = parse(["--board", "stm32f405", "--port", glove, "--tool-path", str(tool),
               "--image", str(image), "--boot-wait", "0", "--expect-version", "9.9.9"])
    with pytest.raises(CliError, match=r"reports firmware 0\.\d+\.\d+, expected 9\.9\.9"):
        a.run(a)


def test_failing_tool_stops_before_identify(fake_tool: tuple[Path, Path], image: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    tool, log = fake_tool
    monkeypatch.setenv("FAKE_FAIL", "3")
    a = parse(["--board", "stm32f405", "--port", "/nonexistent/port", "--tool-path",
               str(tool), "--image", str(image), "--boot-wait", "0"])
    with pytest.raises(CliError, match="exit status 3"):
        a.run(a)
    assert len(calls(log)) == 1


def test_missing_image_and_glove_that_does_not_answer(fake_tool: tuple[Path, Path],
                                                      image: Path, tmp_path: Path) -> None:
    tool, _ = fake_tool
    a = parse(["--board", "stm32f405", "--port", "/nonexistent/port", "--tool-path",
               str(tool), "--image", str(tmp_path / "none.bin")])
    with pytest.raises(CliError, match="no image"):
        a.run(a)
    a = parse(["--board", "stm32f405", "--port", str(tmp_path / "no-such-pty"), "--tool-path",
               str(tool), "--image", str(image), "--boot-wait", "0", "--identify-tries", "1",
               "--timeout", "0.3"])
    with pytest.raises(CliError, match="does not answer IDENTIFY"):
        a.run(a)


def test_esp32_commands(capsys: pytest.CaptureFixture[str], image: Path) -> None:
    for argv, want in (
        (["--board", "esp32", "--port", "/dev/ttyUSB0", "--dry-run"],
         f"pio run -d {ROOT} -e esp32 -t upload --upload-port /dev/ttyUSB0"),
        (["--board", "esp32", "--tool", "esptool", "--port", "/dev/ttyUSB0", "--image",
          str(image), "--dry-run"],
         f"esptool.py --chip esp32 --port /dev/ttyUSB0 --baud 921600 write_flash -z "
         f"0x10000 {image}"),
    ):
        a = parse(argv)
        assert a.run(a) == 0
        assert capsys.readouterr().out.strip() == want
    a = parse(["--board", "esp32", "--tool", "st-flash", "--port", "x", "--dry-run"])
    with pytest.raises(CliError, match="flashes the stm32f405"):
        a.run(a)


def test_tree_version_matches_the_header() -> None:
    text = (ROOT / "firmware" / "core" / "eg_glove.h").read_text()
    v = flash.tree_version()
    assert v is not None
    for name, n in zip(("MAJOR", "MINOR", "PATCH"), v, strict=True):
        assert f"EG_FW_VERSION_{name} {n}u" in text
    assert flash.tree_version(Path(os.devnull)) is None
