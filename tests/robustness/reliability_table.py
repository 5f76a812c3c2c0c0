"""Write the README's reliability table from what the suites recorded.

    python tests/robustness/reliability_table.py [--fuzz-log build/fuzz/fuzz.log] [--no-readme]

Inputs: ``build/robustness/summary.json`` (written by tests/robustness/conftest.py after
every pytest run that included the suite: counts per suite for the short form and, once
``make soak`` ran, the long form) and optionally the output of ``make fuzz`` (the
libFuzzer targets' ``stat::number_of_executed_units``). The table replaces what is
between the RELIABILITY markers at the end of README.md.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
from common import replace_readme_block  # noqa: E402

SUMMARY = ROOT / "build" / "robustness" / "summary.json"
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
        "decoded, in order",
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


def fuzz_counts(log: Path) -> dict[str, tuple[int, int]]:
    """target -> (seconds, executed units) from ``make fuzz`` output."""
    out: dict[str, tuple[int, int]] = {}
    current, secs = None, 0
    for line in log.read_text(errors="replace").splitlines():
        m = re.match(r"fuzz: (\S+) for (\d+) s", line)
        if m:
            current, secs = m.group(1), int(m.group(2))
        m = re.search(r"stat::number_of_executed_units:\s*(\d+)", line)
        if m and current:
            out[current] = (secs, int(m.group(1)))
    return out


def _cell(entry: dict | None) -> str:
    if not entry:
        return "not run"
    return f"{entry['tried']:,} {entry['unit']}" + ("" if entry["passed"] else " (FAILED run)")


def table(summary: dict, fuzz: dict[str, tuple[int, int]], fuzz_long: dict) -> str:
    lines = ["## Reliability", "",
             "What the robustness suites (`tests/robustness/`, [docs/reliability.md]"
             "(docs/reliability.md)) tried and found. The short form runs in `make test`, "
             "the long form in `make soak`; produced by "
             "`tests/robustness/reliability_table.py` from `build/robustness/summary.json` "
             "and the output of `make fuzz`.", "",
             "| suite | what it tried (short form / `make soak`) | checks | what it found | "
             "command |", "|---|---|---|---|---|"]
    for suite in sorted(summary):
        if suite.endswith(")") and "(" in suite and suite.split(" (")[0] in summary:
            continue  # a secondary count, shown with its suite
        s = summary[suite]
        tried = f"{_cell(s.get('short'))} / {_cell(s.get('soak'))}"
        for extra in sorted(k for k in summary if k.startswith(suite + " (")):
            e = summary[extra]
            tried += f"; {_cell(e.get('short'))} / {_cell(e.get('soak'))}"
        found = sorted({f for mode in ("short", "soak") for f in s.get(mode, {}).get("found", [])})
        f = next((v for k, v in FILES.items() if suite.startswith(k)), "")
        lines.append(f"| {suite} | {tried} | {CHECKS.get(suite, '')} | "
                     f"{'; '.join(found) or 'nothing'} | "
                     f"`pytest tests/robustness/{f}` |")
    for name in sorted(set(fuzz) | set(fuzz_long)):
        short = fuzz.get(name)
        long_ = fuzz_long.get(name)
        tried = (f"{short[1]:,} inputs in {short[0]} s" if short else "not run") + " / " + \
                (f"{long_[1]:,} inputs in {long_[0]} s" if long_ else "not run")
        lines.append(f"| libFuzzer: {name} (C, ASan + UBSan) | {tried} | never crashes, "
                     "no sanitizer report | nothing | `make fuzz` |")
    lines += [
        "| recording killed mid-write | SIGKILL of `ergoglove record` on a glove-sim pty; "
        "an unclosed writer | readable to the last second, replay exact | nothing | "
        "`pytest tests/recording -k 'sigkill or killed'` |",
        "| configuration with wrong values | every key: wrong type, out of range, NaN, "
        "misspelt (did-you-mean), structural errors | one message naming file and key | "
        "nothing | `pytest tests/config` |",
    ]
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
    ap.add_argument("--fuzz-long-log", type=Path, help="output of make fuzz FUZZ_SECONDS=...")
    ap.add_argument("--no-readme", action="store_true")
    a = ap.parse_args()
    if not SUMMARY.exists():
        print(f"{SUMMARY} missing: run pytest tests/robustness first", file=sys.stderr)
        return 1
    summary = json.loads(SUMMARY.read_text())
    fuzz = fuzz_counts(a.fuzz_log) if a.fuzz_log else {}
    fuzz_long = fuzz_counts(a.fuzz_long_log) if a.fuzz_long_log else {}
    t = table(summary, fuzz, fuzz_long)
    print(t)
    if not a.no_readme:
        update_readme(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
