"""Shared pieces of the command line: the error type, a one-line-error parser, opening
a device from --port."""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn


class CliError(Exception):
    """A user mistake or an unusable environment: printed as one line, exit status 1."""


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit status 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_port_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", "-p", required=True,
                   help="serial port or URL: /dev/ttyACM0, socket://host:port, loop://, "
                        "rfc2217://host:port, replay:FILE")
    p.add_argument("--baudrate", type=int, default=921600, help="(default 921600)")
    p.add_argument("--timeout", type=float, default=2.0,
                   help="seconds to wait for each answer (default 2)")


def eprint(msg: str) -> None:
    print(msg, file=sys.stderr)
