"""Shared pieces of the command line: the error type, a one-line-error parser, opening
a device from --port."""

from __future__ import annotations

import argparse
import signal
import sys
from types import FrameType
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    from ..config import Config


class CliError(Exception):
    """A user mistake or an unusable environment: printed as one line, exit status 1."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (a service manager, ``kill``, ``timeout``) unwinds a command exactly as
    Ctrl-C does: the same summary, the same closed files; only the exit status differs."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


# The signal that interrupted the command; Ctrl-C unless a Terminated was raised.
_stopped_by: list[int] = [int(signal.SIGINT)]


def _on_terminate(signum: int, frame: FrameType | None) -> None:
    _stopped_by[0] = signum
    # A second SIGTERM during the cleanup kills at once, as a second Ctrl-C would.
    signal.signal(signum, signal.SIG_DFL)
    raise Terminated(signum)


def stop_on_sigterm() -> Any:
    """Make SIGTERM raise :class:`Terminated` in the main thread (``main`` does this for
    every command, so each one's ``except KeyboardInterrupt`` path serves both). Returns
    the previous handler, None when not on the main thread (``main`` called by a test)."""
    import threading
    _stopped_by[0] = int(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _on_terminate)


def note_stop_signal(signum: int) -> None:
    """Record the signal a command handled itself (``record`` stops its loop on SIGTERM
    instead of unwinding), so :func:`interrupted_exit` reports it."""
    _stopped_by[0] = int(signum)


def interrupted_exit() -> int:
    """The shell's status for a command stopped by a signal after its summary: 128 + the
    signal's number (130 for Ctrl-C, 143 for SIGTERM)."""
    return 128 + _stopped_by[0]


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit status 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_config_args(p: argparse.ArgumentParser) -> None:
    """--config and --set: every command that uses settings loads them through
    :func:`settings`, so what ``ergoglove config`` shows is what the command uses."""
    g = p.add_argument_group("settings (docs/config.md)")
    g.add_argument("--config", "-c", metavar="PATH",
                   help="configuration file (default: $ERGOGLOVE_CONFIG, else the per-user "
                        "file); then ERGOGLOVE_<SECTION>_<KEY> variables, then --set")
    g.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override one setting, e.g. --set assistant.threshold=3 (VALUE in "
                        "TOML syntax; repeatable)")


def set_overrides(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise CliError(f"--set expects KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def settings(a: argparse.Namespace) -> Config:
    """The settings in effect for this command: defaults < file (--config, else
    $ERGOGLOVE_CONFIG, else the per-user file) < ERGOGLOVE_* variables < --set. Loaded
    once per command; a broken configuration is one line."""
    cached = getattr(a, "_settings", None)
    if cached is not None:
        return cached  # type: ignore[no-any-return]
    from ..config import ConfigError, load
    try:
        cfg = load(getattr(a, "config", None), overrides=set_overrides(getattr(a, "set", [])))
    except ConfigError as e:
        raise CliError(str(e)) from None
    a._settings = cfg
    return cfg


def settings_record(cfg: Config) -> dict[str, object]:
    """The settings as written into recordings and reports: the file, every value that
    is not a default and where it came from (the full set is the defaults plus these)."""
    from ..config import all_keys
    changed = {k: cfg.get(k) for k in all_keys() if cfg.source_of(k) != "default"}
    return {"file": str(cfg.file) if cfg.file else None, "values": changed,
            "sources": {k: cfg.source_of(k) for k in changed}}


def add_port_args(p: argparse.ArgumentParser, can: bool = True) -> None:
    add_config_args(p)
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
    """Turn --can/--node/--bitrate into a can:// URL in ``a.port``; require a port. Every
    command with settings loads them here, first: a broken configuration stops each
    command the same way, whether it would have needed the broken key or not."""
    if hasattr(a, "set"):
        settings(a)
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
    if a.port is None and not getattr(a, "port_optional", lambda _a: False)(a):
        a.port = _configured_port(settings(a))
    if a.port is None and getattr(a, "port_optional", lambda _a: False)(a):
        return  # the command brings its own (calibrate --skeleton sim: a glove-sim)
    if a.port is None:
        raise CliError("a glove port is needed: --port PORT" +
                       (" or --can INTERFACE:CHANNEL" if hasattr(a, "can") else ""))


def _configured_port(cfg: Config) -> str | None:
    """The glove port from the configuration ([glove] port, else [can] if it names an
    interface), or None."""
    if cfg.glove.port:
        return cfg.glove.port
    return cfg.can_url()


def eprint(msg: str) -> None:
    print(msg, file=sys.stderr)


def pipeline_kwargs(cfg: Config) -> dict[str, object]:
    """The Pipeline's scoring and assistant settings from the configuration."""
    return {"scoring": cfg.scoring_config(), "assistant": cfg.assistant_config()}


ARM_HELP = ("the working arm, the one the assistant acts on (issue 12); both arms are "
            "scored in every frame and recorded side by side whatever it is. auto "
            "(default): the arm that wears the glove while its data is fresh, else the "
            "more active one over 3 s; left/right fix it; both = auto. Without "
            "--calibration, left/right also give the glove's arm, else person.arm of "
            "the settings")


def add_arm_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--arm", choices=("right", "left", "auto", "both"), default=None,
                   help=ARM_HELP)


def glove_arm(arm: str | None, cfg: Config) -> str:
    """The arm of a nominal calibration (no --calibration): --arm left/right, else the
    settings' person.arm."""
    return arm if arm in ("right", "left") else cfg.person.arm


def settings_line(pipeline_config: object, arm: str) -> str:
    """The settings that decide what the assistant does, in one line (the monitor shows
    it; a test reads it)."""
    c: Any = pipeline_config
    sm = c.smoothing
    smooth = ("off" if sm is None else
              f"One Euro {sm.min_cutoff_hz:g} Hz, beta {sm.beta:g}")
    choice = getattr(c, "arm", None)
    arm_text = arm if choice is None else f"{arm} (glove), --arm {choice}"
    return (f"threshold {c.assistant.threshold:g}, hysteresis "
            f"{c.assistant.hysteresis_deg:g} deg, arm {arm_text}, smoothing {smooth}")


def add_force_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", "-f", action="store_true",
                   help="overwrite output files that exist (default: refuse)")


def refuse_overwrite(paths: object, force: bool, what: str = "--out") -> None:
    """An existing output is never replaced unless asked: one line naming it."""
    from pathlib import Path
    items = [paths] if isinstance(paths, str | Path) else list(paths)  # type: ignore[call-overload]
    existing = [str(p) for p in items if Path(p).is_file()]
    if existing and not force:
        names = ", ".join(existing[:3]) + (" ..." if len(existing) > 3 else "")
        raise CliError(f"{what}: {names} exists; give --force to overwrite it")


def no_data(port: str, waited: str = "") -> CliError:
    """The error for a command that received no glove sample: why, and a hint when the
    port's scheme does not fit the file it names."""
    msg = f"no samples from {port}" + (f" {waited}" if waited else "")
    scheme, sep, rest = port.partition(":")
    path = rest.split("?", 1)[0].removeprefix("//")
    if sep and scheme == "replay" and path.endswith(".mcap"):
        msg += f" (replay: plays raw wire bytes; for an MCAP recording use mcap:{path})"
    elif sep and scheme == "mcap" and not path.endswith(".mcap"):
        msg += f" (mcap: reads MCAP recordings; for raw wire bytes use replay:{path})"
    elif sep and scheme == "canlog":
        msg += " (is ?node= the glove's CAN node id?)"
    elif "://" not in port and not sep:
        msg += " (is the glove powered and streaming? `ergoglove identify` asks it)"
    return CliError(msg)


class Renamed(argparse.Action):
    """An option with an old spelling kept as a deprecated alias: both work, the old one
    says what to use instead (one name per concept across the commands)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        if option_string is not None and option_string != self.option_strings[0]:
            eprint(f"{parser.prog}: warning: {option_string} is deprecated, use "
                   f"{self.option_strings[0]}")
        setattr(namespace, self.dest, values)
