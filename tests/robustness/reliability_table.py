"""Write the README's reliability table from what the suites recorded.

    python tests/robustness/reliability_table.py [--fuzz-log build/fuzz/fuzz.log]
        [--fuzz-long-log build/fuzz/fuzz-long.log] [--junit-dir build/robustness] [--no-readme]

Inputs, all written by a run (``make soak`` produces every one): ``build/robustness/
summary.json`` (tests/robustness/conftest.py, after every pytest run that included the
suite: counts per suite for the short form and, once ``make soak`` ran, the long form,
with the tests that failed); the output of ``make fuzz`` / ``make fuzz-long`` (each
libFuzzer target's ``stat::number_of_executed_units``, and its ERROR/SUMMARY lines); the
JUnit XML of the suites covered elsewhere (``recording-killed.xml``, ``config.xml``). A
cell says "nothing" only when its run finished and found nothing: a failed test, a fuzzer
crash or a run whose log has no final statistics is reported as found, a missing log as
"not run". The table replaces what is between the RELIABILITY markers of README.md.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
from common import replace_readme_block  # noqa: E402

SUMMARY = ROOT / "build" / "robustness" / "summary.json"
JUNIT_DIR = ROOT / "build" / "robustness"
BEGIN, END = "<!-- RELIABILITY:BEGIN -->", "<!-- RELIABILITY:END -->"

FILES = {
    "fuzz: serial": "test_fuzz_decoders.py", "fuzz: CAN": "test_fuzz_decoders.py",
    "fuzz: recording": "test_fuzz_decoders.py", "adversarial": "test_assistant_adversarial.py",
    "faults": "test_faults_end_to_end.py", "soak": "test_soak.py",
    "robot safety": "test_robot_safety_properties.py",
}
CHECKS = {
    "fuzz: serial decoder (damaged streams)":
        "bytes flipped/dropped/inserted/zeroed in a frame stream: every untouched frame "
        "decoded, in order; everything emitted is an input frame exactly; losses counted",
    "fuzz: CAN decoder (frame loss)":
        "frames lost among other nodes' traffic: no sample mixed from two, a lost frame "
        "makes its sensor invalid, seq right",
    "fuzz: recording reader (damaged files)":
        "a real recording flipped/zeroed/cut/extended: RecordingError or an ordered "
        "subsequence of the messages; replay of it exact",
    "adversarial: pipeline + assistant":
        "NaN joints, joints km away, jumps, zero/NaN/huge quaternions, silent glove or "
        "camera: no decision within a transient of bad input or on stale data",
    "adversarial: closed loop, glove stalls":
        "ClosedLoop, glove stalled at a random moment, camera NaN/far/jumping: the "
        "workpiece never moves after the watchdog's time",
    "faults: glove-sim sensor faults through the pipeline":
        "nack, stuck, zeros, reset, unplug, syserr on hand and forearm, real firmware "
        "over a pty into Session: other sensor streams on, no decision from invalid data, "
        "recovery",
    "faults: link drop and return":
        "--link-drop 1.5:1.0: one gap of ~1 s, frames GLOVE_STALE during it, stream and "
        "decisions resume",
    "soak: session at full rate, simulated clock":
        "100 Hz glove bytes + 30 Hz camera, 50 ppm clock drift, t_us and seq wraps: no "
        "lost sample, no mapping drift, steady decisions, flat memory",
    "robot safety: random and adversarial command sequences":
        "NaN/inf/huge moves, rotations of any size, stale/future stamps, pre-emption, "
        "stop: bounds and workspace hold",
    "robot safety: stale commands": "data older than 0.5 s: refused, the robot holds",
}


@dataclass
class FuzzRun:
    seconds: int
    units: int | None = None  # None: the run printed no final statistics
    errors: list[str] = field(default_factory=list)


def fuzz_runs(log: Path) -> dict[str, FuzzRun]:
    """target -> what ``make fuzz`` logged for it (see the Makefile's fuzz loop)."""
    out: dict[str, FuzzRun] = {}
    current: FuzzRun | None = None
    for line in log.read_text(errors="replace").splitlines():
        m = re.match(r"fuzz: (\S+) for (\d+) s", line)
        if m:
            current = out[m.group(1)] = FuzzRun(int(m.group(2)))
            continue
        if current is None:
            continue
        m = re.search(r"stat::number_of_executed_units:\s*(\d+)", line)
        if m:
            current.units = int(m.group(1))
        elif re.search(r"ERROR|SUMMARY", line):
            current.errors.append(line.strip().lstrip("=0123456789").strip())
    return out


def _fuzz_found(runs: list[FuzzRun | None]) -> str:
    found: list[str] = []
    for r in runs:
        if r is None:
            continue
        for e in r.errors:
            if e not in found:
                found.append(e)
        if r.units is None and not r.errors:
            found.append(f"the {r.seconds} s run ended without final statistics")
    return "; ".join(found) or "nothing"


@dataclass
class JUnit:
    tests: int
    failed: list[str]


def junit(path: Path) -> JUnit | None:
    """Counts and failed test names of a pytest ``--junitxml`` file; None if absent."""
    if not path.exists():
        return None
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        return JUnit(0, [f"{path.name} unreadable ({e})"])
    tests, failed = 0, []
    for case in root.iter("testcase"):
        if case.find("skipped") is not None:
            continue
        tests += 1
        if case.find("failure") is not None or case.find("error") is not None:
            failed.append(f"{case.get('name')} failed")
    return JUnit(tests, failed)


def _cell(entry: dict | None) -> str:
    if not entry:
        return "not run"
    return f"{entry['tried']:,} {entry['unit']}" + ("" if entry["passed"] else " (FAILED run)")


ELSEWHERE = (  # (junit file, suite, what it tried, checks, command)
    ("recording-killed.xml", "recording killed mid-write",
     "SIGKILL of `ergoglove record` on a glove-sim pty; an unclosed writer",
     "readable to the last second, replay exact",
     "pytest tests/recording -k 'sigkill or killed'"),
    ("config.xml", "configuration with wrong values",
     "every key: wrong type, out of range, NaN, misspelt (did-you-mean), structural errors",
     "one message naming file and key", "pytest tests/config"),
)


def _found(summary: dict, suite: str) -> str:
    s = summary[suite]
    found = sorted({f for mode in ("short", "soak") for f in s.get(mode, {}).get("found", [])})
    failed = summary.get("_failed", {})
    f = next((v for k, v in FILES.items() if suite.startswith(k)), "")
    for mode in ("short", "soak"):
        if s.get(mode) and not s[mode]["passed"]:
            names = [t.split("::")[-1] for t in failed.get(mode, []) if f and f in t]
            found.append(f"{mode} run failed: {', '.join(names) or 'see its pytest output'}")
    return "; ".join(found) or "nothing"


def table(summary: dict, fuzz: dict[str, FuzzRun], fuzz_long: dict[str, FuzzRun],
          junit_dir: Path = JUNIT_DIR) -> str:
    lines = ["## Reliability", "",
             "What the robustness suites (`tests/robustness/`, [docs/reliability.md]"
             "(docs/reliability.md)) tried and found. The short form runs in `make test`, "
             "the long form in `make soak`; produced by "
             "`tests/robustness/reliability_table.py` from `build/robustness/summary.json`, "
             "the logs of `make fuzz` and `make fuzz-long` and the JUnit files of the suites "
             "covered elsewhere; \"nothing\" means the run finished and found nothing.", "",
             "| suite | what it tried (short form / `make soak`) | checks | what it found | "
             "command |", "|---|---|---|---|---|"]
    for suite in sorted(k for k in summary if not k.startswith("_")):
        if suite.endswith(")") and "(" in suite and suite.split(" (")[0] in summary:
            continue  # a secondary count, shown with its suite
        s = summary[suite]
        tried = f"{_cell(s.get('short'))} / {_cell(s.get('soak'))}"
        for extra in sorted(k for k in summary if k.startswith(suite + " (")):
            e = summary[extra]
            tried += f"; {_cell(e.get('short'))} / {_cell(e.get('soak'))}"
        f = next((v for k, v in FILES.items() if suite.startswith(k)), "")
        lines.append(f"| {suite} | {tried} | {CHECKS.get(suite, '')} | {_found(summary, suite)} "
                     f"| `pytest tests/robustness/{f}` |")
    targets = {p.stem for p in (ROOT / "firmware" / "fuzz").glob("fuzz_*.c")}
    for name in sorted(set(fuzz) | set(fuzz_long) | targets):
        runs = [fuzz.get(name), fuzz_long.get(name)]
        cells = [("not run" if r is None else
                  f"{r.units:,} inputs in {r.seconds} s" if r.units is not None else
                  f"stopped within {r.seconds} s") for r in runs]
        lines.append(f"| libFuzzer: {name} (C, ASan + UBSan) | {' / '.join(cells)} | never "
                     f"crashes, no sanitizer report | {_fuzz_found(runs)} | `make fuzz` |")
    for fname, suite, tried, checks, cmd in ELSEWHERE:
        j = junit(junit_dir / fname)
        ran = "not run" if j is None else f"{j.tests} tests"
        found = "not run" if j is None else ("; ".join(j.failed) or "nothing")
        lines.append(f"| {suite} | {tried} ({ran}) | {checks} | {found} | `{cmd}` |")
    lines += ["", "Found and fixed by these suites (details in "
              "[docs/reliability.md](docs/reliability.md)): a CAN sample losing its TIME "
              "frame before any other was numbered 256 too high; a recording chunk whose "
              "header a crash zero-filled lost its messages silently (the reader now ends "
              "the readable prefix at the gap in message numbers); a BNO055 in system error "
              "streamed VALID samples for up to a second (SYS_STATUS is now read with every "
              "sample)."]
    return "\n".join(lines)


def update_readme(text_block: str) -> None:
    replace_readme_block(BEGIN, END, text_block)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fuzz-log", type=Path, help="output of make fuzz")
    ap.add_argument("--fuzz-long-log", type=Path, help="output of make fuzz-long")
    ap.add_argument("--junit-dir", type=Path, default=JUNIT_DIR,
                    help="where recording-killed.xml and config.xml are")
    ap.add_argument("--no-readme", action="store_true")
    a = ap.parse_args()
    if not SUMMARY.exists():
        print(f"{SUMMARY} missing: run pytest tests/robustness first", file=sys.stderr)
        return 1
    summary = json.loads(SUMMARY.read_text())
    fuzz = fuzz_runs(a.fuzz_log) if a.fuzz_log and a.fuzz_log.exists() else {}
    fuzz_long = fuzz_runs(a.fuzz_long_log) if a.fuzz_long_log and a.fuzz_long_log.exists() \
        else {}
    t = table(summary, fuzz, fuzz_long, a.junit_dir)
    print(t)
    if not a.no_readme:
        update_readme(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
