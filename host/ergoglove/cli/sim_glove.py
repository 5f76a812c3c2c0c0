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

from ..sim.glove_sim import GloveSimError, SimGlove, find_sim_binary
from ._common import CliError

__all__ = ["GloveSimError", "SimGlove", "find_sim_binary", "register", "run"]

PASSTHROUGH = ["--rate", "--seq0", "--t0-us", "--seed", "--noise", "--motion-hand",
               "--motion-forearm", "--link-drop", "--truth", "--store", "--duration",
               "--board", "--node-id"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("sim-glove", help="start the simulated glove and print its port",
                       description="Start build/glove-sim (the firmware built for Linux with "
                       "two simulated BNO055s). With --pty, print the pty it serves and run "
                       "until Ctrl-C; without, speak the protocol on stdin/stdout.")
    p.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal")
    p.add_argument("--link", help="keep a symlink at this path to the pty")
    p.add_argument("--binary", help="the simulator executable (default: build/glove-sim)")
    for opt in PASSTHROUGH:
        p.add_argument(opt, metavar=opt.lstrip("-").upper().replace("-", "_"),
                       help="passed to glove-sim (see glove-sim --help)")
    p.add_argument("--fault", action="append", default=[],
                   metavar="SENSOR:KIND:AT[:DUR]", help="inject a fault (repeatable)")
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    args: list[str] = []
    for opt in PASSTHROUGH:
        v = getattr(a, opt.lstrip("-").replace("-", "_"))
        if v is not None:
            args += [opt, v]
    for f in a.fault:
        args += ["--fault", f]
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

    signal.signal(signal.SIGTERM, on_term)
    try:
        while not stop and sim.alive():
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    rc = sim.stop()
    if rc not in (0, -signal.SIGTERM) and not stop:
        print(f"ergoglove sim-glove: simulator exited with status {rc}", file=sys.stderr)
        return 1
    return 0
