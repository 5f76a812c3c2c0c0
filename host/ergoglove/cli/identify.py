"""``ergoglove identify --port PORT``: ask the glove who it is."""

from __future__ import annotations

import argparse
import json

from ..device import Device
from ._common import add_port_args


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("identify", help="print the glove's IDENTIFY answer",
                       description="Send IDENTIFY and print firmware, protocol, rate, "
                       "sensors and board name.")
    add_port_args(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    with Device.open(a.port, timeout=a.timeout, baudrate=a.baudrate) as dev:
        ident = dev.identify()
    if a.json:
        print(json.dumps({
            "board_name": ident.board_name, "fw_version": list(ident.fw_version),
            "protocol_version": ident.protocol_version, "rate_hz": ident.rate_hz,
            "node_id": ident.node_id,
            "sensors": [{"chip_id": s.chip_id, "sw_rev": s.sw_rev, "placement": s.placement}
                        for s in ident.sensors]}))
        return 0
    print(f"board      {ident.board_name}")
    print(f"firmware   {'.'.join(map(str, ident.fw_version))}")
    print(f"protocol   {ident.protocol_version}")
    print(f"rate       {ident.rate_hz} Hz")
    print(f"node id    {ident.node_id}")
    for name, s in zip(("hand", "forearm"), ident.sensors, strict=True):
        chip = f"0x{s.chip_id:02X}" if s.chip_id else "not reached"
        print(f"{name:<10} chip {chip}  sw 0x{s.sw_rev:04X}  placement P{s.placement}")
    return 0
