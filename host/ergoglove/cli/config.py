"""``ergoglove config``: the settings in effect, as TOML (docs/config.md)."""

from __future__ import annotations

import argparse

from ..config import ConfigError, defaults, describe, load, to_toml
from ._common import CliError


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "config", help="show the settings in effect",
        description="Print the settings in effect as TOML: defaults, then the file "
        "(--config, else $ERGOGLOVE_CONFIG, else $XDG_CONFIG_HOME/ergoglove/config.toml or "
        "~/.config/ergoglove/config.toml), then ERGOGLOVE_<SECTION>_<KEY> variables, then "
        "--set. The output is a valid configuration file.")
    p.add_argument("--config", "-c", metavar="PATH", help="configuration file to read")
    p.add_argument("--show-source", action="store_true",
                   help="note where each value comes from (default, file, env, cli)")
    p.add_argument("--default", action="store_true",
                   help="print the defaults only (ignore every file and variable)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override one setting, e.g. --set glove.port=/dev/ttyACM0 "
                        "(VALUE in TOML syntax; repeatable)")
    p.add_argument("--summary", action="store_true",
                   help="print only the file and the values that are not defaults")
    p.set_defaults(run=run)


def _overrides(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise CliError(f"--set expects KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def run(a: argparse.Namespace) -> int:
    try:
        cfg = defaults() if a.default else load(a.config, overrides=_overrides(a.set))
    except ConfigError as e:
        raise CliError(str(e)) from None
    print(describe(cfg) + "\n" if a.summary else to_toml(cfg, show_source=a.show_source),
          end="")
    return 0
