"""``ergoglove experiment``: the paper's study (section III, Figure 9) in simulation.

Prints the RULA table, writes the Figure 9 plot (PNG) and, with --json, the numbers."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from ._common import CliError, add_config_args, add_force_arg, refuse_overwrite, settings


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "experiment", help="run the paper's study with simulated workers and Baxter",
        description="Human-only vs robot-assisted RULA per target (Shafti et al. 2019, "
                    "Figure 9), with simulated participants, sensors and robot.")
    p.add_argument("--participants", type=int, default=5, help="(default 5)")
    p.add_argument("--trials", type=int, default=3, help="per mode and participant (default 3)")
    p.add_argument("--seed", type=int, default=0, help="(default 0)")
    p.add_argument("--hold", type=float, default=20.0, metavar="S",
                   help="seconds on each target after the response (default 20)")
    p.add_argument("--task", default="paper", metavar="SET",
                   help="the targets: paper (the paper's six, default), reach (beside, "
                        "across, below, into the box), full (the six and one target per "
                        "cause) or a .json task file (see docs/experiment.md)")
    p.add_argument("--hysteresis", type=float, default=None, metavar="DEG",
                   help="the assistant's hysteresis (default: the settings' "
                        "assistant.hysteresis_deg, 3 deg; 0: the paper's rules to the letter)")
    p.add_argument("--docs", default=None, metavar="FILE",
                   help="write the results and goals into FILE between its "
                        "<!-- experiment:TASK:H:begin/end --> markers (docs/experiment.md)")
    p.add_argument("--out", default="experiment-out", metavar="DIR",
                   help="directory for the plot (default ./experiment-out)")
    p.add_argument("--json", nargs="?", const="-", default=None, metavar="FILE",
                   help="print the results as one JSON object on stdout (the table then "
                        "goes to stderr), as --json does in every command; --json FILE "
                        "(deprecated: use --summary-out FILE) writes them to FILE")
    p.add_argument("--summary-out", default=None, metavar="FILE",
                   help="also write the results as JSON to FILE")
    p.add_argument("--jobs", type=int, default=None,
                   help="parallel processes (default: all cores)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_force_arg(p)
    add_config_args(p)  # the study takes assistant.* and scoring.* (docs/experiment.md)
    p.set_defaults(run=run)


def _validate(a: argparse.Namespace) -> None:
    if a.json not in (None, "-"):
        print("ergoglove experiment: warning: --json FILE is deprecated, use "
              "--summary-out FILE (--json alone prints JSON on stdout)", file=sys.stderr)
        a.summary_out, a.json = a.summary_out or a.json, None
    if not 1 <= a.participants <= 100:
        raise CliError(f"--participants must be 1..100, got {a.participants}")
    if not 1 <= a.trials <= 50:
        raise CliError(f"--trials must be 1..50, got {a.trials}")
    if a.seed < 0:
        raise CliError(f"--seed must be >= 0, got {a.seed}")
    if not 0.5 <= a.hold <= 600:
        raise CliError(f"--hold must be 0.5..600 s, got {a.hold}")
    if a.hysteresis is not None and not 0 <= a.hysteresis <= 20:
        raise CliError(f"--hysteresis must be 0..20 deg, got {a.hysteresis}")
    if a.docs is not None and not Path(a.docs).is_file():
        raise CliError(f"--docs {a.docs}: no such file")
    if a.jobs is not None and a.jobs < 1:
        raise CliError(f"--jobs must be >= 1, got {a.jobs}")
    out = Path(a.out)
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out} exists and is not a directory")
    refuse_overwrite([out / "figure9.png"] + ([a.summary_out] if a.summary_out else []),
                     a.force)
    if a.summary_out is not None:
        parent = Path(a.summary_out).resolve().parent
        if not parent.is_dir():
            raise CliError(f"--summary-out: directory {parent} does not exist")
        if Path(a.summary_out).is_dir():
            raise CliError(f"--summary-out {a.summary_out} is a directory")


class _Progress:
    """A rich progress bar on a terminal, plain lines otherwise (both on stderr)."""

    def __init__(self, total: int, quiet: bool) -> None:
        self.total, self.quiet = total, quiet
        self.bar: Any = None
        self.task: Any = None
        self.t0 = time.monotonic()
        if not quiet and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

            self.bar = Progress("[progress.description]{task.description}", BarColumn(),
                                MofNCompleteColumn(), TimeElapsedColumn(),
                                console=Console(file=sys.stderr), transient=True)
            self.bar.start()
            self.task = self.bar.add_task("sessions", total=total)

    def __call__(self, done: int, total: int, result: Any) -> None:
        if self.quiet:
            return
        s = result.spec
        what = f"participant {s.participant + 1} {s.mode} trial {s.trial + 1}"
        if self.bar is not None:
            self.bar.update(self.task, completed=done, description=what)
        else:
            print(f"[{done}/{total}] {what} ({time.monotonic() - self.t0:.1f} s)",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def run(a: argparse.Namespace) -> int:
    _validate(a)
    from ..experiment import (
        StudyConfig,
        docs_block,
        docs_marker,
        format_table,
        goals,
        run_study,
        session_specs,
        study_configs,
        study_settings,
        write_docs,
    )
    from ..sim.study import task_set

    try:
        cfg = StudyConfig(participants=a.participants, trials=a.trials, seed=a.seed,
                          hold_s=a.hold, tasks=task_set(a.task),
                          hysteresis_deg=a.hysteresis, settings=study_settings(settings(a)))
        study_configs(cfg)  # a combination the assistant refuses stops here, not in a worker
        if a.docs is not None:  # before the run: a wrong file must not cost a study
            write_docs(a.docs, docs_marker(cfg), _probe(a.docs, docs_marker(cfg)))
    except ValueError as e:
        raise CliError(str(e)) from e
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    n = len(session_specs(cfg))
    progress = _Progress(n, a.quiet)
    t0 = time.perf_counter()
    try:
        result = run_study(cfg, jobs=a.jobs, progress=progress)
    finally:
        progress.close()
    wall = time.perf_counter() - t0
    summary = result.summary()
    human = sys.stderr if a.json else sys.stdout  # --json: stdout is the JSON alone
    print(format_table(result), file=human)
    png = out / "figure9.png"
    # One Figure 9: the very drawing `ergoglove plot` makes of this summary (targets.png)
    from ..report.data import load_experiment
    from ..report.figures import targets
    targets(load_experiment(png.with_suffix(".json"), doc=summary), png)
    sim = summary["simulated_s"] or 0.0
    print(f"plot: {png}", file=human)
    print(f"{n} sessions, {sim:.0f} s simulated in {wall:.1f} s wall "
          f"({sim / wall if wall else 0:.0f}x real time, {a.jobs or os.cpu_count()} jobs)",
          file=sys.stderr)
    for goal, measured, met in goals(summary):
        print(f"goal {'met' if met else 'NOT met'}: {goal} ({measured})", file=human)
    if a.summary_out:
        Path(a.summary_out).write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
        print(f"json: {a.summary_out}", file=human)
    if a.docs:
        words = ["ergoglove experiment"]
        if a.task != "paper":
            words.append(f"--task {a.task}")
        if a.hysteresis is not None:
            words.append(f"--hysteresis {a.hysteresis:g}")
        words += [f"--set {k}={_toml(v)}" for k, v in cfg.settings]
        if (a.participants, a.trials, a.seed, a.hold) != (5, 3, 0, 20.0):
            words.append(f"--participants {a.participants} --trials {a.trials} "
                         f"--seed {a.seed} --hold {a.hold:g}")
        write_docs(a.docs, docs_marker(cfg), docs_block(result, " ".join(words), wall))
        print(f"docs: {a.docs} ({docs_marker(cfg)})", file=human)
    if a.json:
        print(json.dumps(summary, sort_keys=True))
    return 0


def _probe(path: str, marker: str) -> str:
    """The block now between the markers (so the early check rewrites it unchanged)."""
    text = Path(path).read_text(encoding="utf-8")
    begin, end = f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->"
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"{path}: needs one {begin} ... {end} pair")
    return text[i + len(begin):j].removeprefix("\n")


def _toml(v: object) -> str:
    """A setting's value as --set takes it (TOML)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    return json.dumps(v) if isinstance(v, str) else f"{v}"
