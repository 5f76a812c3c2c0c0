"""``ergoglove demo [--duration S] [--headless] [--seed N] [--out DIR]``: the whole system
with no hardware (see ``ergoglove.demo``)."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from ._common import (
    CliError,
    Renamed,
    add_arm_arg,
    add_config_args,
    settings,
    settings_record,
)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from ..demo import DEFAULT_DURATION_S, DEFAULT_SEED, DEFAULT_TARGETS, MIN_TARGET_S
    p = sub.add_parser(
        "demo", help="the simulated glove, worker and Baxter in a live assisted session",
        description="Start the glove firmware built for this machine (build/glove-sim) on "
        "a pty, a simulated worker of the study's population and the simulated Baxter "
        "holding the box; the worker calibrates, then reaches for a few targets in real "
        "time while the assistant scores RULA and moves the box. Shown through the live "
        "monitor (plain progress lines with --headless or when stdout is not a terminal). "
        "Writes the MCAP recording (which `ergoglove replay` reproduces exactly), the "
        "plots, the HTML report and a JSON summary to --out. Exit status 0 only if "
        "samples flowed, there were no decoder errors, the assistant acted and the score "
        "settled in the ergonomic window.")
    p.add_argument("--duration", "-d", type=float, default=DEFAULT_DURATION_S, metavar="S",
                   help=f"seconds of assisted work after the calibration (~8 s), split "
                        f"over the targets, at least {MIN_TARGET_S:g} s each "
                        f"(default {DEFAULT_DURATION_S:g})")
    p.add_argument("--headless", action="store_true",
                   help="plain text progress lines instead of the live monitor")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"draws the worker and the sensors' noise (default {DEFAULT_SEED})")
    p.add_argument("--out", "-o", default=".", metavar="DIR",
                   help="where to write the files (default: the current directory)")
    p.add_argument("--targets", default=",".join(DEFAULT_TARGETS), metavar="LIST",
                   help=f"the box's targets in order (default {','.join(DEFAULT_TARGETS)})")
    p.add_argument("--foxglove", type=int, nargs="?", const=8765, default=None,
                   metavar="PORT", help="also serve the session live to Foxglove on "
                   "ws://localhost:PORT (default 8765; loopback only)")
    p.add_argument("--robot", default="baxter-sim", metavar="SPEC",
                   help="baxter-sim (default) or rosbridge://HOST:9090: a real Baxter, its "
                        "arm already holding the box at the hold pose (docs/robot.md)")
    p.add_argument("--glove-sim", "--binary", dest="glove_sim", metavar="PATH",
                   action=Renamed, help="the simulator executable (default: build/glove-sim)")
    add_arm_arg(p)
    add_config_args(p)  # the session takes assistant.* and scoring.* (docs/demo.md)
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    from ..demo import DemoError, DemoOptions, run_demo
    from ..experiment import study_settings

    cfg = settings(a)
    try:
        opts = DemoOptions(duration_s=a.duration, seed=a.seed, out=Path(a.out),
                           targets=tuple(t.strip() for t in a.targets.split(",") if t.strip()),
                           headless=a.headless or not sys.stdout.isatty(),
                           glove_sim=a.glove_sim, foxglove=a.foxglove, robot=a.robot,
                           settings=study_settings(cfg), settings_record=settings_record(cfg),
                           arm=a.arm or "auto")
        live = None
        if not opts.headless:
            from ..monitor.live import live_display
            live = live_display
        res = run_demo(opts, sys.stdout, live=live)
    except DemoError as e:
        raise CliError(str(e)) from None
    if res.interrupted:
        # 128 + the signal's number: 130 for Ctrl-C, 143 for SIGTERM, as a shell expects
        return 128 + int(getattr(signal.Signals, res.interrupted, signal.SIGINT))
    return 0 if res.ok else 1
