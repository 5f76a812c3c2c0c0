"""``ergoglove offsets {read,write,save}``: calibration offsets between glove and host.

read  --port P [--sensor S] [--out FILE]   read from the sensors (to a JSON file)
write --port P FILE [--sensor S]           load a JSON file into the sensors
save  --port P [--sensor S] [--out FILE]   store in the glove's flash (and to a file)
"""

from __future__ import annotations

import argparse
import json

from ..device import Device, load_offsets_file, parse_sensor, save_offsets_file
from ..protocol import Offsets, Sensor
from ._common import CliError, add_force_arg, add_port_args, refuse_overwrite


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("offsets", help="read, write or save calibration offsets",
                       description=__doc__,  # its lines are a table: keep them
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    osub = p.add_subparsers(title="actions", metavar="ACTION", required=True,
                            parser_class=type(p))
    r = osub.add_parser("read", help="read the sensors' offsets (optionally to a file)")
    add_port_args(r)
    r.add_argument("--sensor", choices=["hand", "forearm", "both"], default="both")
    r.add_argument("--out", "-o", help="write them to this JSON file")
    add_force_arg(r)
    r.set_defaults(run=run_read)
    w = osub.add_parser("write", help="write offsets from a JSON file into the sensors")
    add_port_args(w)
    w.add_argument("file", help="a file written by `offsets read --out`")
    w.add_argument("--sensor", choices=["hand", "forearm", "both"], default="both")
    w.set_defaults(run=run_write)
    s = osub.add_parser("save", help="store the current offsets in the glove's flash")
    add_port_args(s)
    s.add_argument("--sensor", choices=["hand", "forearm", "both"], default="both")
    s.add_argument("--out", "-o", help="also write what was stored to this JSON file")
    add_force_arg(s)
    s.set_defaults(run=run_save)


def _sensors(name: str) -> list[Sensor]:
    return list(Sensor) if name == "both" else [parse_sensor(name)]


def _show(offs: dict[Sensor, Offsets]) -> None:
    for s, o in sorted(offs.items()):
        print(f"{s.name.lower():<8} {json.dumps(o.as_dict())}")


def run_read(a: argparse.Namespace) -> int:
    if a.out:
        refuse_overwrite(a.out, a.force)  # before asking the glove anything
    with Device.open(a.port, timeout=a.timeout, baudrate=a.baudrate) as dev:
        offs = {s: dev.read_offsets(s) for s in _sensors(a.sensor)}
        ident = dev.stream.identify
    if a.out:
        save_offsets_file(a.out, offs, ident)
    _show(offs)
    return 0


def run_write(a: argparse.Namespace) -> int:
    offs = load_offsets_file(a.file)  # validate before touching the glove
    wanted = _sensors(a.sensor)
    missing = [s.name.lower() for s in wanted if s not in offs]
    if missing and a.sensor != "both":
        raise CliError(f"{a.file} has no offsets for {', '.join(missing)}")
    with Device.open(a.port, timeout=a.timeout, baudrate=a.baudrate) as dev:
        for s in wanted:
            if s in offs:
                dev.write_offsets(s, offs[s])
                print(f"wrote {s.name.lower()}")
    return 0


def run_save(a: argparse.Namespace) -> int:
    if a.out:
        refuse_overwrite(a.out, a.force)
    with Device.open(a.port, timeout=a.timeout, baudrate=a.baudrate) as dev:
        stored = dev.save_offsets(None if a.sensor == "both" else a.sensor)
        ident = dev.stream.identify
    if a.out:
        save_offsets_file(a.out, stored, ident)
    _show(stored)
    return 0
