"""bench/run_all.py: which benchmarks a run takes, and what it does to the results file
(a full run starts it afresh; ``--only`` keeps the other benchmarks' figures)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))

import run_all  # noqa: E402


@pytest.mark.parametrize("name", ["bench_e2e.py", "bench_e2e", "e2e"])
def test_only_takes_a_benchmark_by_any_of_its_names(name: str) -> None:
    assert [s.name for s in run_all.selected([name])] == ["bench_e2e.py"]


def test_a_full_run_takes_every_benchmark() -> None:
    assert run_all.selected(None) == sorted((ROOT / "bench").glob("bench_*.py"))


def _fake_benches(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """subprocess.run of a benchmark: it adds one figure named after itself to --json,
    as common.report does."""
    ran: list[str] = []

    def run(cmd: list[str], **_: Any) -> subprocess.CompletedProcess[str]:
        script, out = Path(cmd[1]), Path(cmd[3])
        data = json.loads(out.read_text()) if out.exists() else {}
        data[script.stem] = {"value": 2.0}
        out.write_text(json.dumps(data))
        ran.append(script.name)
        return subprocess.CompletedProcess(cmd, 0)

    monkeypatch.setattr(run_all.subprocess, "run", run)
    return ran


def _main(monkeypatch: pytest.MonkeyPatch, *args: str) -> int:
    monkeypatch.setattr(sys, "argv", ["run_all.py", *args, "--no-readme"])
    return run_all.main()


def test_only_keeps_the_other_benchmarks_figures(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "results.json"
    out.write_text(json.dumps({"bench_robot": {"value": 1.0}, "bench_e2e": {"value": 1.0}}))
    ran = _fake_benches(monkeypatch)
    assert _main(monkeypatch, "--json", str(out), "--only", "e2e") == 0
    assert ran == ["bench_e2e.py"]
    out_text = capsys.readouterr().out
    assert "== bench_e2e.py: " in out_text and "== 1 benchmark(s) in " in out_text
    assert json.loads(out.read_text()) == {"bench_robot": {"value": 1.0},
                                           "bench_e2e": {"value": 2.0}}


def test_a_full_run_starts_the_file_afresh(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "results.json"
    out.write_text(json.dumps({"a figure no benchmark makes now": {"value": 1.0}}))
    ran = _fake_benches(monkeypatch)
    assert _main(monkeypatch, "--json", str(out)) == 0
    assert set(json.loads(out.read_text())) == {Path(r).stem for r in ran}


@pytest.mark.parametrize("only", [["no_such_bench"], ["e2e", "nope"], []])
def test_an_unknown_name_ends_the_run_before_anything_is_measured_or_removed(
        only: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "results.json"
    out.write_text("{}")
    ran = _fake_benches(monkeypatch)
    with pytest.raises(SystemExit) as e:
        _main(monkeypatch, "--json", str(out), "--only", *only)
    assert "not a benchmark" in str(e.value) and "e2e" in str(e.value)
    assert "\n" not in str(e.value)
    assert ran == [] and out.read_text() == "{}"
