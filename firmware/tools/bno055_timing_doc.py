#!/usr/bin/env python3
"""Run bno055-timing and write its figures into docs/bno055-model.md between the
``bno055-timing`` markers (no figure in that doc is typed by hand).

Usage: bno055_timing_doc.py BINARY DOC [N_SEEDS]
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

BEGIN, END = "<!-- bno055-timing:begin -->", "<!-- bno055-timing:end -->"


def table(r: dict) -> str:
    rows = [("power-on → first valid sample (offsets written, read back)", "power_on_to_valid",
             "power_on_overhead"),
            ("RESET_SENSOR → first valid sample with the offsets back",
             "reset_to_valid_with_offsets", "reset_overhead")]
    out = [f"{r['chips']} chips drawn from T_POR {r['t_por_range_ms'][0]}–{r['t_por_range_ms'][1]}"
           f" ms and first fused output {r['first_output_range_ms'][0]}–"
           f"{r['first_output_range_ms'][1]} ms; {r['failures']} failed.", "",
           "| what | min | median | max | driver overhead (max) |", "|---|---|---|---|---|"]
    for label, key, over in rows:
        s, o = r[key], r[over]
        out.append(f"| {label} | {s['min_ms']:.0f} ms | {s['median_ms']:.0f} ms | "
                   f"{s['max_ms']:.0f} ms | {o['max_ms']:.0f} ms |")
    return "\n".join(out)


def main() -> int:
    if len(sys.argv) not in (3, 4):
        print(__doc__, file=sys.stderr)
        return 2
    binary, doc = sys.argv[1], Path(sys.argv[2])
    n = sys.argv[3] if len(sys.argv) == 4 else "500"
    run = subprocess.run([binary, n], capture_output=True, text=True, check=False)
    if run.returncode not in (0, 1):
        print(f"bno055_timing_doc: {binary} failed: {run.stderr.strip()}", file=sys.stderr)
        return 1
    r = json.loads(run.stdout)
    text = doc.read_text()
    if BEGIN not in text or END not in text:
        print(f"bno055_timing_doc: {doc} has no {BEGIN} ... {END} block", file=sys.stderr)
        return 1
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(f"{head}{BEGIN}\n{table(r)}\n{END}{tail}")
    print(json.dumps(r))
    return 0 if r["failures"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
