"""Run the Python suite in two passes and report them as one (``make test-py``).

    python tests/run_passes.py [-j N] [PYTEST ARGS...]

Pass 1, the tests marked ``timing`` (tests/conftest.py says which and why): one at a time,
so nothing else loads the machine while they check wall-clock bounds. Pass 2, all the
others on N xdist workers (``-n N --dist loadfile``: a file's tests share a worker, so
module fixtures are built once). PYTEST ARGS go to both passes. Each pass writes a JUnit
file in build/test-results/; the last line sums both ("N passed, N failed, N skipped"), and
the exit status is non-zero if either pass failed (a pass that selected no test is fine
while the other ran some).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "build" / "test-results"
NO_TESTS = 5  # pytest's exit status when a selection is empty


@dataclass
class Pass:
    name: str
    args: list[str]
    junit: Path
    rc: int = 0
    wall_s: float = 0.0
    tests: int = 0
    failures: int = 0
    errors: int = 0
    skipped: int = 0

    def read_junit(self) -> None:
        try:
            root = ET.parse(self.junit).getroot()
        except (OSError, ET.ParseError):
            return  # pytest died before writing it: rc says so
        for suite in root.iter("testsuite"):
            self.tests += int(suite.get("tests", 0))
            self.failures += int(suite.get("failures", 0))
            self.errors += int(suite.get("errors", 0))
            self.skipped += int(suite.get("skipped", 0))

    @property
    def passed(self) -> int:
        return self.tests - self.failures - self.errors - self.skipped

    @property
    def ok(self) -> bool:
        return self.rc in (0, NO_TESTS)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-j", "--jobs", type=int, default=2, help="xdist workers of pass 2")
    ap.add_argument("--results", type=Path, default=RESULTS, metavar="DIR",
                    help=f"where the passes' JUnit files go (default {RESULTS})")
    opts, rest = ap.parse_known_args(argv)
    if opts.jobs < 1:
        ap.error("--jobs must be >= 1")
    opts.results.mkdir(parents=True, exist_ok=True)
    passes = [
        Pass("timing (serial)", ["-m", "timing", "-p", "no:xdist"],
             opts.results / "timing.xml"),
        Pass(f"others (-n {opts.jobs})",
             ["-m", "not timing", "-n", str(opts.jobs), "--dist", "loadfile"],
             opts.results / "others.xml"),
    ]
    for p in passes:
        p.junit.unlink(missing_ok=True)
        cmd = [sys.executable, "-m", "pytest", *p.args, f"--junitxml={p.junit}", *rest]
        print(f"==== pass: {p.name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.monotonic()
        p.rc = subprocess.run(cmd, cwd=ROOT).returncode
        p.wall_s = time.monotonic() - t0
        p.read_junit()
    lines, rc = summarise(passes)
    print("\n".join(lines))
    return rc


def summarise(passes: list[Pass]) -> tuple[list[str], int]:
    """The closing lines (the last one alone in pytest's form) and the exit status."""
    ran = sum(p.tests for p in passes)
    failed = sum(p.failures + p.errors for p in passes)
    lines = ["==== both passes: " + "; ".join(
        f"{p.name}: {p.tests} tests, {p.failures + p.errors} failed, exit {p.rc}, "
        f"{p.wall_s:.0f} s" for p in passes)]
    bad = [p for p in passes if not p.ok]
    if all(p.rc == NO_TESTS for p in passes):
        bad = passes  # nothing ran at all
    failed += sum(1 for p in bad if p.failures + p.errors == 0)  # broke before reporting
    lines.append(f"==== {ran} tests in {sum(p.wall_s for p in passes):.0f} s; together:")
    # alone on the last line, in the form CI's log reader takes for a test runner's
    lines.append(f"{sum(p.passed for p in passes)} passed, {failed} failed, "
                 f"{sum(p.skipped for p in passes)} skipped")
    return lines, 1 if bad or failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
