"""Run every benchmark (bench/bench_*.py) and rewrite the README's figures table.

    python bench/run_all.py [--json bench/results.json] [--only NAME ...] [--no-readme]

Each benchmark appends its figures to the JSON file (see bench/common.py); the README
table between the FIGURES markers is then produced from that file, so that the README
always shows the figures of the last full run and the command that made them. A full
run starts the file afresh (no figure of an older run survives it); ``--only`` keeps the
file's other figures and replaces those of the benchmarks it runs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
from common import replace_readme_block, write_blocks  # noqa: E402

BEGIN, END = "<!-- FIGURES:BEGIN -->", "<!-- FIGURES:END -->"


def table(results: dict, when: str) -> str:
    lines = [f"Latest run: {when}, on this project's CI machine kind (2 cores). "
             "Produced by `make bench` from `bench/results.json`.", "",
             "| figure | value | baseline (same run) | ratio | command |",
             "|---|---|---|---|---|"]
    for name in sorted(results):
        r = results[name]
        # a figure measured on a shared machine says how loaded it was (bench_latency)
        load = f" (load {r['load']:.2f})" if "load" in r else ""
        lines.append(f"| {name} | {r['value']:,.4g} {r['unit']}{load} | {r['baseline']}: "
                     f"{r['baseline_value']:,.4g} {r['unit']} | {r['ratio']:.2f}× "
                     f"({'lower' if r['better'] == 'lower' else 'higher'} is better) | "
                     f"`{r['command']}` |")
    return "\n".join(lines)


def update_readme(results: dict, when: str) -> None:
    replace_readme_block(BEGIN, END, table(results, when), heading="## Figures")
    write_blocks(results)  # the figures quoted elsewhere (README, hw/README.md)


def selected(only: list[str] | None) -> list[Path]:
    """The benchmarks to run: all, or those ``only`` names (bench_X.py, bench_X or X);
    a name that is none of them ends the run before anything is measured or removed."""
    scripts = sorted((ROOT / "bench").glob("bench_*.py"))
    if only is None:
        return scripts
    names = {s.stem: s for s in scripts}
    want = [n.removesuffix(".py") for n in only]
    bad = [n for n in want if n not in names and f"bench_{n}" not in names]
    if bad or not want:
        raise SystemExit(f"run_all.py: --only {' '.join(bad) or '(nothing)'}: not a benchmark; "
                         f"they are {', '.join(s.stem[6:] for s in scripts)}")
    return [s for s in scripts if s.stem in want or s.stem[6:] in want]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(ROOT / "bench/results.json"))
    ap.add_argument("--only", nargs="*", default=None, help="benchmark names (bench_X.py)")
    ap.add_argument("--no-readme", action="store_true")
    ap.add_argument("--blocks-only", action="store_true",
                    help="measure nothing: rewrite the blocks outside the table from --json")
    a = ap.parse_args()
    if a.blocks_only:
        write_blocks(json.loads(Path(a.json).read_text()))
        return 0
    out = Path(a.json)
    scripts = selected(a.only)
    if a.only is None:
        out.unlink(missing_ok=True)
    failed = []
    t_run = time.monotonic()
    for script in scripts:
        print(f"== {script.name}", flush=True)
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, str(script), "--json", str(out)], cwd=ROOT)
        print(f"== {script.name}: {time.monotonic() - t0:.0f} s", flush=True)
        if r.returncode != 0:
            failed.append(script.name)
    print(f"== {len(scripts)} benchmark(s) in {time.monotonic() - t_run:.0f} s", flush=True)
    results = json.loads(out.read_text()) if out.exists() else {}
    if not a.no_readme and results:
        update_readme(results, time.strftime("%Y-%m-%d"))
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
