"""``ergoglove sim-glove``: start the simulated glove (the firmware built for Linux) and
print the port it serves. The launcher itself (:class:`SimGlove`) lives below the CLI, in
``sim/glove_sim.py``; it is re-exported here for the programs and tests that import it.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from typing import TYPE_CHECKING, Any

from ._common import CliError, Renamed, interrupted_exit, note_stop_signal

if TYPE_CHECKING:
    from ..sim.glove_sim import GloveSimError, SimGlove, find_sim_binary

__all__ = ["GloveSimError", "SimGlove", "find_sim_binary", "register", "run"]


def __getattr__(name: str) -> Any:
    # Imported on first use: ergoglove.sim brings numpy and the simulated worker, which
    # every command's start-up (the parser registers this module) would otherwise pay.
    if name in ("GloveSimError", "SimGlove", "find_sim_binary"):
        from ..sim import glove_sim

        return getattr(glove_sim, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

PASSTHROUGH = ["--rate", "--seq0", "--t0-us", "--seed", "--noise", "--motion-hand",
               "--motion-forearm", "--link-drop", "--truth", "--store", "--duration",
               "--board"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("sim-glove", help="start the simulated glove and print its port",
                       description="Start build/glove-sim (the firmware built for Linux with "
                       "two simulated BNO055s). With --pty, print the pty it serves and run "
                       "until Ctrl-C; without, speak the protocol on stdin/stdout.")
    p.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal")
    p.add_argument("--link", help="keep a symlink at this path to the pty")
    p.add_argument("--glove-sim", "--binary", dest="binary", metavar="PATH", action=Renamed,
                   help="the simulator executable (default: build/glove-sim; --binary is "
                        "the deprecated spelling)")
    p.add_argument("--node", "--node-id", dest="node_id", metavar="N", action=Renamed,
                   help="CAN node id 1..127 (glove-sim's --node-id; default: no CAN, 1 "
                        "with --slcan)")
    p.add_argument("--slcan", action="store_true",
                   help="serve as a SLCAN (Lawicel) USB-CAN adapter with the glove behind "
                        "it: read it with --can slcan:PORT --node N")
    p.add_argument("--gloves", metavar="N", help="with --slcan: N gloves on the bus")
    for opt in PASSTHROUGH:
        p.add_argument(opt, metavar=opt.lstrip("-").upper().replace("-", "_"),
                       help="passed to glove-sim (see glove-sim --help)")
    p.add_argument("--fault", action="append", default=[],
                   metavar="SENSOR:KIND:AT[:DUR]", help="inject a fault (repeatable)")
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    from ..sim.glove_sim import SimGlove, find_sim_binary

    args: list[str] = []
    for opt in PASSTHROUGH:
        v = getattr(a, opt.lstrip("-").replace("-", "_"))
        if v is not None:
            args += [opt, v]
    for f in a.fault:
        args += ["--fault", f]
    if a.node_id is not None:
        args += ["--node-id", a.node_id]
    if a.slcan:
        args.append("--slcan")
    if a.gloves is not None:
        args += ["--gloves", a.gloves]
    binary = find_sim_binary(a.binary)
    if not a.pty:
        if a.link:
            raise CliError("--link needs --pty")
        os.execv(binary, [str(binary), *args])  # stdin/stdout become the link
    sim = SimGlove(args, binary=binary, link=a.link)
    print(sim.port, flush=True)
    stop = False

    def on_term(signum: int, frame: object) -> None:
        nonlocal stop
        stop = True
        note_stop_signal(signum)

    signal.signal(signal.SIGTERM, on_term)
    try:
        while not stop and sim.alive():
            time.sleep(0.1)
    except KeyboardInterrupt:
        stop = True
    rc = sim.stop()
    if rc not in (0, -signal.SIGTERM) and not stop:
        print(f"ergoglove sim-glove: simulator exited with status {rc}", file=sys.stderr)
        return 1
    # stopped by a signal: 130 for Ctrl-C, 143 for SIGTERM, as every command
    return interrupted_exit() if stop else 0
