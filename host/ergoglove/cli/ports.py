"""``ergoglove ports``: list serial ports, marking likely gloves."""

from __future__ import annotations

import argparse
import json

from ..discovery import list_serial_ports


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("ports", help="list serial ports, marking likely gloves",
                       description="List serial ports with USB vendor:product and "
                       "description; '*' marks a likely glove (see ergoglove.discovery).")
    p.add_argument("--json", action="store_true", help="one JSON object per port")
    p.add_argument("--likely", action="store_true", help="only likely gloves")
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    ports = list_serial_ports(include_all=not a.likely)
    for i in ports:
        if a.json:
            print(json.dumps({"device": i.device, "usb_id": i.usb_id or None,
                              "description": i.description, "manufacturer": i.manufacturer,
                              "serial_number": i.serial_number,
                              "likely_glove": i.likely_glove, "reason": i.reason}))
        else:
            mark = "*" if i.likely_glove else " "
            print(f"{mark} {i.device:<20} {i.usb_id or '-':<10} {i.description} ({i.reason})")
    if not ports and not a.json:
        print("no serial ports found")
    return 0
