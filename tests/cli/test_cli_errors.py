"""Every ``ergoglove`` subcommand (from ``cli.SUBCOMMANDS``, nested actions included):
``--help`` exits 0 and names each of its options; a mistake exits non-zero with one line
on stderr and no traceback - an unknown option (argparse, status 2) and a wrong value
that only the command itself can refuse (status 1).

``--help`` and unknown options are checked in-process (argparse prints and exits the
same way there); the wrong values run as real subprocesses, in parallel, once per
module, so that main's error handling is what prints the line."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from ergoglove import cli

ROOT = Path(__file__).resolve().parents[2]


def leaf_parsers() -> dict[tuple[str, ...], argparse.ArgumentParser]:
    """Command path -> parser, for every runnable (sub)command."""
    out: dict[tuple[str, ...], argparse.ArgumentParser] = {}

    def walk(p: argparse.ArgumentParser, path: tuple[str, ...]) -> None:
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            out[path] = p
        for s in subs:
            for name, child in s.choices.items():
                walk(child, (*path, name))

    walk(cli.build_parser(), ())
    return out


LEAVES = leaf_parsers()
COMMANDS = sorted(k for k in LEAVES if k)

# One wrong value per command that passes argparse, so the command's own checks must
# catch it; and the start of the one line it must print.
INVALID: dict[tuple[str, ...], tuple[list[str], str]] = {
    ("sim-glove",): (["--pty", "--glove-sim", "/nonexistent/glove-sim"],
                     "glove simulator /nonexistent/glove-sim not found"),
    ("stream",): (["--port", "loop://", "--count", "-1"], "--count must be >= 0"),
    ("identify",): (["--port", "/nonexistent/tty"], "cannot open /nonexistent/tty"),
    ("conformance",): (["--port", "/nonexistent/tty"], "cannot open /nonexistent/tty"),
    ("offsets", "read"): (["--port", "/nonexistent/tty"], "cannot open /nonexistent/tty"),
    ("offsets", "write"): (["--port", "loop://", "/nonexistent.json"],
                           "cannot read /nonexistent.json"),
    ("offsets", "save"): (["--port", "/nonexistent/tty"], "cannot open /nonexistent/tty"),
    ("ports",): (["--likely", "extra"], "unrecognized arguments: extra"),
    ("flash",): (["--port", "/dev/null", "--board", "esp32", "--tool", "st-flash",
                  "--dry-run"], "st-flash flashes the stm32f405, not esp32"),
    ("config",): (["--set", "nope=1"], "command line: nope: unknown section"),
    ("record",): (["--port", "loop://", "--out", "/nonexistent/dir/x.mcap"],
                  "--out: directory /nonexistent/dir does not exist"),
    ("replay",): (["/nonexistent.mcap"], "/nonexistent.mcap: cannot open"),
    ("info",): (["/nonexistent.mcap"], "/nonexistent.mcap: cannot open"),
    ("plot",): (["/nonexistent.mcap", "--out", "plots"], "/nonexistent.mcap: cannot open"),
    ("report",): (["/nonexistent.mcap", "--out", "r.html"], "/nonexistent.mcap: cannot open"),
    ("experiment",): (["--participants", "0"], "--participants must be 1..100"),
    ("calibrate",): (["--port", "loop://", "--person", "p01", "--hold", "1"],
                     "--hold must be at least"),
    ("demo",): (["--headless", "--targets", "9"], "--targets: 9: the box's targets are"),
    ("monitor",): (["--port", "loop://", "--once", "--interval", "-1"],
                   "--interval must be > 0"),
    ("station",): (["--name", "a/*", "--port", "loop://"], "station name 'a/*'"),
    ("fleet",): (["--window", "0"], "--window must be > 0"),
}


def options_of(p: argparse.ArgumentParser) -> list[str]:
    """Every option string a user can type (long ones; short-only ones too) and the
    positional arguments' names as shown in the help."""
    out: list[str] = []
    for a in p._actions:
        if isinstance(a, argparse._HelpAction | argparse._SubParsersAction):
            continue
        if a.option_strings:
            longs = [o for o in a.option_strings if o.startswith("--")]
            out += longs or a.option_strings
        else:
            out.append(str(a.metavar or a.dest))
    return out


def _env(home: Path) -> dict[str, str]:
    e = {k: v for k, v in os.environ.items() if not k.startswith("ERGOGLOVE_")}
    e["PYTHONPATH"] = str(ROOT / "host") + os.pathsep + e.get("PYTHONPATH", "")
    e["XDG_CONFIG_HOME"] = str(home / "xdg")  # no per-user configuration from the machine
    e["COLUMNS"] = "100"
    return e


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory
            ) -> Iterator[dict[tuple[str, ...], subprocess.CompletedProcess[str]]]:
    home = tmp_path_factory.mktemp("cli")
    calls: dict[tuple[str, ...], list[str]] = {("--help",): ["--help"],
                                               ("nosuchcommand",): ["nosuchcommand"]}
    for path, (args, _) in INVALID.items():
        calls[path] = [*path, *args]

    def run(args: list[str]) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "ergoglove.cli", *args],
                              capture_output=True, text=True, env=_env(home), cwd=home,
                              timeout=60, stdin=subprocess.DEVNULL)

    with ThreadPoolExecutor(max_workers=8) as ex:
        futures = {k: ex.submit(run, v) for k, v in calls.items()}
        yield {k: f.result() for k, f in futures.items()}


def in_process(args: list[str], capsys: pytest.CaptureFixture[str]
               ) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as e:
        cli.main(args)
    out, err = capsys.readouterr()
    return int(e.value.code or 0), out, err


def assert_one_line(p: subprocess.CompletedProcess[str]) -> str:
    assert p.returncode != 0, p
    assert "Traceback" not in p.stderr, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert "error: " in lines[0], lines[0]
    return lines[0]


def test_every_subcommand_is_covered() -> None:
    names = {path[0] for path in COMMANDS}
    assert names == {n.replace("_", "-") for n in cli.SUBCOMMANDS}
    missing = [" ".join(p) for p in COMMANDS if p not in INVALID]
    assert not missing, f"add an invalid invocation for {missing} to INVALID"


def test_top_level_help_lists_every_subcommand(results: dict) -> None:  # type: ignore[type-arg]
    p = results[("--help",)]
    assert p.returncode == 0 and p.stderr == ""
    for path in COMMANDS:
        assert path[0] in p.stdout


def test_an_unknown_subcommand_is_one_line(results: dict) -> None:  # type: ignore[type-arg]
    p = results[("nosuchcommand",)]
    assert p.returncode == 2
    assert "invalid choice: 'nosuchcommand'" in assert_one_line(p)


@pytest.mark.parametrize("path", COMMANDS, ids=" ".join)
def test_help_exits_0_and_names_every_option(path: tuple[str, ...],
                                             capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = in_process([*path, "--help"], capsys)
    assert code == 0 and err == ""
    assert out.startswith(f"usage: ergoglove {' '.join(path)}")
    missing = [o for o in options_of(LEAVES[path]) if o not in out]
    assert not missing, f"--help of {' '.join(path)} does not mention {missing}"


@pytest.mark.parametrize("path", COMMANDS, ids=" ".join)
def test_an_unknown_option_is_one_line(path: tuple[str, ...],
                                       capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = in_process([*path, "--no-such-option"], capsys)
    assert code == 2 and out == ""
    line = assert_one_line(subprocess.CompletedProcess([], code, out, err))
    # argparse names the unknown option, or first the required arguments left out
    assert "--no-such-option" in line or "arguments are required" in line, line


@pytest.mark.parametrize("path", sorted(INVALID), ids=" ".join)
def test_a_wrong_value_is_one_line(results: dict, path: tuple[str, ...]  # type: ignore[type-arg]
                                   ) -> None:
    if path not in LEAVES:
        pytest.fail(f"INVALID names {' '.join(path)}, which is not a command any more")
    p = results[path]
    line = assert_one_line(p)
    _, expect = INVALID[path]
    assert expect in line, line
    # argparse's own refusals are status 2, the commands' are 1
    assert p.returncode == (2 if "unrecognized arguments" in expect else 1), p
