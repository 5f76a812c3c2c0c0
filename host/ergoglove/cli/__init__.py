"""The ``ergoglove`` command. Each subcommand lives in its own module with a
``register(subparsers)`` function; add a module name to ``SUBCOMMANDS`` to add one."""

from __future__ import annotations

import importlib
import signal
import sys
from collections.abc import Sequence

from ._common import CliError, Parser, interrupted_exit, resolve_port, stop_on_sigterm

SUBCOMMANDS = ["sim_glove", "stream", "identify", "offsets", "ports", "flash", "config",
               "record", "replay", "plot", "report", "experiment", "calibrate", "demo",
               "monitor", "station", "fleet", "info", "conformance"]


def build_parser() -> Parser:
    from .. import __version__
    from ..protocol.framing import VERSION as PROTOCOL_VERSION
    p = Parser(prog="ergoglove", description="Host tools for the ergoglove IMU glove.")
    p.add_argument("--version", action="version",
                   version=f"ergoglove {__version__} (wire protocol {PROTOCOL_VERSION})")
    sub = p.add_subparsers(title="commands", metavar="COMMAND", parser_class=Parser)
    for name in SUBCOMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from ..device import DeviceError
    from ..transport import TransportError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        parser.print_help(sys.stderr)
        return 2
    old_sigterm = stop_on_sigterm()
    try:
        resolve_port(args)
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        return interrupted_exit()
    except BrokenPipeError:
        return 0
    except (CliError, DeviceError, TransportError, TimeoutError, OSError, ValueError) as e:
        print(f"ergoglove: error: {e}", file=sys.stderr)
        return 1
    finally:
        if old_sigterm is not None:
            signal.signal(signal.SIGTERM, old_sigterm)
        if argv is None:  # the process's own run (not a test's call): threads of
            _stop_library_threads()  # libraries end before the interpreter does


def _stop_library_threads() -> None:
    """Event loops that third-party libraries left running on daemon threads, stopped
    at the end of the process (robot/rosbridge.py stop_event_loop): a daemon thread
    still inside a C call when the interpreter finalises is told to exit there, which
    crashed a monitor at its exit once (the head-screen thread's, RosbridgeBaxter.close)."""
    if "ergoglove.robot.rosbridge" in sys.modules:
        from ..robot.rosbridge import stop_event_loop
        stop_event_loop()


if __name__ == "__main__":
    sys.exit(main())
