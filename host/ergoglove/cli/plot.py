"""``ergoglove plot IN --out DIR``: the figures of a recording (.mcap) or an experiment
result (.json) as PNG files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import CliError, add_force_arg, refuse_overwrite


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "plot", help="figures of a recording or an experiment (PNG)",
        description="From a recording: RULA over time with the causes and decisions "
        "(rula_timeline.png, 1400x600 px) and the time per action level "
        "(action_levels.png, 900x450). From an experiment JSON (keys human_only and "
        "robot_assisted, targets '1'..'6' -> mean score): the per-target bars of the "
        "paper's Figure 9 (targets.png, 900x560).")
    p.add_argument("input", metavar="IN", help="a recording (.mcap) or experiment (.json)")
    p.add_argument("--out", "-o", required=True, metavar="DIR",
                   help="directory for the PNG files (created if missing)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    add_force_arg(p)
    p.set_defaults(run=run)


def load(path: str, quiet: bool):  # type: ignore[no-untyped-def]
    """The input, with a progress bar while a recording is read; user errors as CliError."""
    from ..recording import RecordingError
    from ..report import ReportInputError, load_input
    from ..report.progress import Progress
    try:
        size = Path(path).stat().st_size if Path(path).is_file() else 1
        with Progress(f"read {Path(path).name}", size, enabled=not quiet) as bar:
            data = load_input(path, progress=bar.update)
    except (RecordingError, ReportInputError) as e:
        raise CliError(str(e)) from None
    damage = getattr(data, "damage", None)
    if damage:  # the figures cover what was read: say what was not
        print(f"ergoglove: warning: {path}: {damage}", file=sys.stderr)
    return data


def run(a: argparse.Namespace) -> int:
    from ..report import write_figures
    from ..report.figures import SIZES

    out = Path(a.out)
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out} exists and is not a directory")
    data = load(a.input, a.quiet)
    from ..report import ExperimentData, RecordingData
    if not isinstance(data, RecordingData | ExperimentData):
        raise CliError(f"{a.input} is a fleet recording: `ergoglove report` draws its page")
    names = (("targets",) if isinstance(data, ExperimentData)
             else ("rula_timeline", "action_levels"))
    refuse_overwrite([out / f"{n}.png" for n in names], a.force)
    figs = write_figures(data, out)
    for name, path in figs.items():
        w, h = SIZES[name]
        print(f"{path} ({w}x{h} px)")
    sys.stdout.flush()
    return 0
