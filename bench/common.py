"""Shared by the benchmarks: one result record, printed and collected the same way.

Every figure is a ratio against a baseline measured in the same run, with the absolute
values beside it (README, "Figures").
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Figure:
    name: str            # what is measured
    value: float         # the absolute figure
    unit: str
    baseline: str        # what it is compared with, measured in the same run
    baseline_value: float
    better: str          # "lower" or "higher"
    command: str         # how to reproduce it

    @property
    def ratio(self) -> float:
        """How many times better than the baseline (> 1 is better)."""
        if self.better == "lower":
            return self.baseline_value / self.value if self.value else float("inf")
        return self.value / self.baseline_value if self.baseline_value else float("inf")

    def line(self) -> str:
        return (f"{self.name}: {self.ratio:.2f}x the baseline  "
                f"({self.value:,.4g} {self.unit}; baseline {self.baseline}: "
                f"{self.baseline_value:,.4g} {self.unit})")


def report(figures: list[Figure], json_path: str | None,
           details: dict[str, dict] | None = None) -> None:
    """Print the figures and add them to ``json_path``; ``details``: more fields for a
    figure's record by name (a latency breakdown, the machine's load), which the README
    table leaves out except ``load``."""
    details = details or {}
    for f in figures:
        print(f.line() + (f"  [load {details[f.name]['load']:.2f}]"
                          if "load" in details.get(f.name, {}) else ""))
    if json_path:
        path = Path(json_path)
        data = json.loads(path.read_text()) if path.exists() else {}
        for f in figures:
            data[f.name] = asdict(f) | {"ratio": f.ratio} | details.get(f.name, {})
        path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


# ---- figures outside the main table, rendered from bench/results.json ------------------
# (file, marker name, renderer): every measured number in README.md, docs/ and hw/ is
# written between <!-- NAME:BEGIN --> / <!-- NAME:END --> by bench/run_all.py from the
# results file, and tests/robustness/test_figure_blocks.py checks that the committed
# blocks have the layout the results file gives (not the values).

def _b(results: dict, name: str) -> str:
    r = results.get(name)
    return "not measured" if r is None else f"{r['value']:,.0f} B".replace(",", " ")


IMG = "firmware: STM32F405 {} {}"


def images_readme(results: dict) -> str:
    board, qemu = "board image", "QEMU image (with the BNO055 model)"
    return "\n".join([
        "| image | flash | RAM |", "|---|---|---|",
        f"| `build/stm32f405/ergoglove.elf` (board) | {_b(results, IMG.format(board, 'flash'))}"
        f" | {_b(results, IMG.format(board, 'RAM'))} (3 KiB of it stack) |",
        "| `build/stm32f405-qemu/ergoglove.elf` (with the BNO055 model) | "
        f"{_b(results, IMG.format(qemu, 'flash'))} | {_b(results, IMG.format(qemu, 'RAM'))} |"])


def images_hw(results: dict) -> str:
    board, qemu = "board image", "QEMU image (with the BNO055 model)"
    return "\n".join([
        "| image | flash (text + data) | RAM (data + bss) |", "|---|---|---|",
        f"| board, `build/stm32f405/` | {_b(results, IMG.format(board, 'flash'))} | "
        f"{_b(results, IMG.format(board, 'RAM'))}, of it the 3 KiB stack the linker script "
        "reserves |",
        f"| QEMU variant, `build/stm32f405-qemu/` | {_b(results, IMG.format(qemu, 'flash'))} "
        "(soft-float doubles and libm of the simulated sensors) | "
        f"{_b(results, IMG.format(qemu, 'RAM'))} |"])


LAT_CALLBACK = "glove-sim frame written -> host callback latency (exact, one clock), p99"
LAT_E2E = ("end to end, glove-sim frame written -> assistant decision (exact, one clock), p99, "
           "against the goal of issue 18")


def latency_breakdown(results: dict) -> str:
    """docs/reliability.md: bench_latency's and bench_e2e's stages, with their load."""
    from latency_stages import EXTRA, SPLITS, STAGES  # bench/ is on every bench's path

    runs = [("sample callback", results.get(LAT_CALLBACK, {})),
            ("assistant decision", results.get(LAT_E2E, {}))]
    lines = ["| stage | " + " | ".join(f"to the {w}: median / p99 / max" for w, _ in runs)
             + " |", "|---|---|---|"]
    for stage in (*STAGES, *SPLITS, *EXTRA):
        cells = []
        for _, r in runs:
            b = r.get("breakdown_ms", {}).get(stage)
            cells.append("not measured" if b is None else "none (0 samples)"
                         if not b.get("n", 1) or "median_ms" not in b else
                         f"{b['median_ms']:.3f} / {b['p99_ms']:.3f} / {b['max_ms']:.3f} ms"
                         f" ({b['n']})")
        lines.append(f"| {stage} | " + " | ".join(cells) + " |")
    for what, r in runs:
        if "load_text" in r:
            lines.append(f"\nTo the {what}: {r['load_text']}.")
    return "\n".join(lines)


BLOCKS: tuple[tuple[str, str, Callable[[dict], str]], ...] = (
    ("README.md", "IMAGES", images_readme),
    ("hw/README.md", "IMAGES", images_hw),
    ("docs/reliability.md", "LATENCY", latency_breakdown),
)


def write_blocks(results: dict) -> None:
    for rel, name, render in BLOCKS:
        replace_readme_block(f"<!-- {name}:BEGIN -->", f"<!-- {name}:END -->",
                             render(results), path=ROOT / rel)


def json_arg(argv: list[str] | None = None) -> str | None:
    argv = sys.argv[1:] if argv is None else argv
    if "--json" in argv:
        i = argv.index("--json")
        if i + 1 >= len(argv):
            raise SystemExit("--json needs a path")
        return argv[i + 1]
    return None


def replace_readme_block(begin: str, end: str, body: str, heading: str = "",
                         path: Path | None = None) -> None:
    """Put ``body`` between the ``begin``/``end`` markers of README.md (or ``path``;
    appended, after ``heading``, where the markers are missing): generated tables live
    between markers so that regenerating them never touches the hand-written text around
    them."""
    path = path or ROOT / "README.md"
    text = path.read_text()
    block = f"{begin}\n{body}\n{end}"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = head + block + tail
    else:
        text = text.rstrip() + "\n\n" + (f"{heading}\n\n" if heading else "") + block + "\n"
    path.write_text(text)


def write_paced_samples(master: int, seconds: float, hand: object, forearm: object,
                        written: dict[int, float]) -> None:
    """The latency baseline's writer: SAMPLE frames at 100 Hz on a pty master, each
    write's time stamped in ``written`` (by seq), so the host path is timed exactly."""
    import os
    import time

    from ergoglove.protocol import Sample, encode_message  # the bench puts host/ on the path

    os.write(master, b"\x00")
    t_next = time.monotonic()
    for i in range(int(seconds * 100)):
        frame = encode_message(Sample(i, i * 10_000, (hand, forearm)))  # type: ignore[arg-type]
        t_next += 0.01
        while time.monotonic() < t_next:
            time.sleep(0.0005)
        written[i] = time.monotonic()
        os.write(master, frame)
    time.sleep(0.2)

