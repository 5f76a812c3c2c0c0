"""``ergoglove config``: the settings in effect, as TOML (docs/config.md)."""

from __future__ import annotations

import argparse

from ..config import defaults, describe, to_toml
from ._common import add_config_args, settings


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "config", help="show the settings in effect",
        description="Print the settings in effect as TOML: defaults, then the file "
        "(--config, else $ERGOGLOVE_CONFIG, else $XDG_CONFIG_HOME/ergoglove/config.toml or "
        "~/.config/ergoglove/config.toml), then ERGOGLOVE_<SECTION>_<KEY> variables, then "
        "--set. The output is a valid configuration file.")
    add_config_args(p)
    p.add_argument("--show-source", action="store_true",
                   help="note where each value comes from (default, file, env, cli)")
    p.add_argument("--default", action="store_true",
                   help="print the defaults only (ignore every file and variable)")
    p.add_argument("--summary", action="store_true",
                   help="print only the file and the values that are not defaults")
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    cfg = defaults() if a.default else settings(a)
    print(describe(cfg) + "\n" if a.summary else to_toml(cfg, show_source=a.show_source),
          end="")
    return 0
