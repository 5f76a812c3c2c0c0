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


def add_port_args(p: argparse.ArgumentParser, can: bool = True) -> None:
    p.add_argument("--port", "-p", default=None,
                   help="serial port or URL: /dev/ttyACM0, socket://host:port, loop://, "
                        "rfc2217://host:port, replay:FILE, can://IFACE/CHANNEL?node=N, "
                        "canlog:FILE.blf?node=N")
    p.add_argument("--baudrate", type=int, default=921600, help="(default 921600)")
    if can:
        g = p.add_argument_group("CAN (instead of --port)")
        g.add_argument("--can", metavar="INTERFACE:CHANNEL", default=None,
                       help="a python-can interface and channel, e.g. slcan:/dev/ttyACM0, "
                            "socketcan:can0, pcan:PCAN_USBBUS1, virtual:0; either part may "
                            "be left to python-can's configuration")
        g.add_argument("--node", type=int, default=1, help="the glove's CAN node id (1-127)")
        g.add_argument("--bitrate", type=int, default=None,
                       help="CAN bit rate (default: the interface's or python-can config)")
    p.add_argument("--timeout", type=float, default=2.0,
                   help="seconds to wait for each answer (default 2)")


def resolve_port(a: argparse.Namespace) -> None:
    """Turn --can/--node/--bitrate into a can:// URL in ``a.port``; require a port."""
    if not hasattr(a, "port"):
        return
    can_spec = getattr(a, "can", None)
    if can_spec is not None:
        if a.port is not None:
            raise CliError("give either --port or --can, not both")
        if not 1 <= a.node <= 127:
            raise CliError(f"--node must be 1..127, not {a.node}")
        if a.bitrate is not None and a.bitrate <= 0:
            raise CliError("--bitrate must be positive")
        interface, _, channel = can_spec.partition(":")
        from urllib.parse import quote
        url = f"can://{interface}/{quote(channel, safe='')}?node={a.node}"
        if a.bitrate:
            url += f"&bitrate={a.bitrate}"
        a.port = url
    if a.port is None:
        a.port = _configured_port(getattr(a, "config", None))
    if a.port is None:
        raise CliError("a glove port is needed: --port PORT" +
                       (" or --can INTERFACE:CHANNEL" if hasattr(a, "can") else ""))


def _configured_port(path: object) -> str | None:
    """The glove port from the configuration ([glove] port, else [can] if it names an
    interface), or None. A broken configuration is the user's to fix: say so."""
    from ..config import ConfigError, load
    try:
        cfg = load(path if isinstance(path, str) else None)
    except ConfigError as e:
        raise CliError(str(e)) from None
    if cfg.glove.port:
        return cfg.glove.port
    return cfg.can_url()


def eprint(msg: str) -> None:
    print(msg, file=sys.stderr)
