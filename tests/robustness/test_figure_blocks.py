"""The figures quoted in README.md and hw/README.md are the ones bench/results.json holds.

Every measured number outside the scripts lives between markers that ``bench/run_all.py``
writes from ``bench/results.json`` (the FIGURES table and the blocks of
``bench/common.BLOCKS``). This checks that each committed block has the layout the
results file gives: the same rows, names, units, baselines and commands, with the
numbers masked (the values are the last ``make bench`` run's, not this machine's).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
import common  # noqa: E402
import run_all  # noqa: E402

NUMBER = re.compile(r"[-+]?\d(?:[\d,.\u2009 ]*\d)?(?:e[-+]?\d+)?")


def mask(text: str) -> str:
    return NUMBER.sub("#", text)


def block(text: str, name: str) -> str:
    begin, end = f"<!-- {name}:BEGIN -->", f"<!-- {name}:END -->"
    assert text.count(begin) == 1 and text.count(end) == 1, f"markers of {name}"
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n")


def mismatches(committed: str, expected: str) -> list[str]:
    a, b = mask(committed).splitlines(), mask(expected).splitlines()
    out = [f"committed: {x}\n expected: {y}" for x, y in zip(a, b, strict=False) if x != y]
    if len(a) != len(b):
        out.append(f"{len(a)} lines committed, {len(b)} expected")
    return out


RESULTS = json.loads((ROOT / "bench/results.json").read_text())


def test_the_figures_table_has_the_results_files_rows() -> None:
    committed = block((ROOT / "README.md").read_text(), "FIGURES")
    bad = mismatches(committed, run_all.table(RESULTS, "2000-01-01"))
    assert not bad, "README figures table differs from bench/results.json (run " \
        "`python bench/run_all.py --blocks-only` after a bench):\n" + "\n".join(bad[:5])


@pytest.mark.parametrize("rel, name, render", common.BLOCKS,
                         ids=[f"{r}:{n}" for r, n, _ in common.BLOCKS])
def test_quoted_figures_come_from_the_results_file(rel: str, name: str, render) -> None:
    committed = block((ROOT / rel).read_text(), name)
    bad = mismatches(committed, render(RESULTS))
    assert not bad, f"{rel} {name} block differs from bench/results.json:\n" + "\n".join(bad)


def test_the_check_sees_a_missing_row_and_a_renamed_figure() -> None:
    committed = run_all.table(RESULTS, "2000-01-01")
    fewer = dict(list(RESULTS.items())[1:])
    assert mismatches(committed, run_all.table(fewer, "2000-01-01"))
    k = next(iter(RESULTS))
    renamed = {**fewer, k + " (renamed)": RESULTS[k]}
    assert mismatches(committed, run_all.table(renamed, "2000-01-01"))
    # values alone may differ: a re-run on another machine is the same layout
    other = {k: {**v, "value": v["value"] * 1.37 + 1} for k, v in RESULTS.items()}
    assert not mismatches(committed, run_all.table(other, "2000-01-01"))
