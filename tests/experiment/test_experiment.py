"""The study: the outcome's shape as the paper reports it, determinism, and the CLI."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ergoglove.experiment import StudyConfig, participants, run_session, run_study

# The default study's protocol (six targets, 20 s holds, both modes) with two participants
# and one trial each; ERGOGLOVE_FULL_STUDY=1 runs the whole default study (5 x 3: `make
# experiment-docs` runs it and writes docs/experiment.md).
DEFAULT = StudyConfig() if os.environ.get("ERGOGLOVE_FULL_STUDY") else StudyConfig(
    participants=2, trials=1)
# Determinism needs a study run twice, not the whole protocol.
SMALL = StudyConfig(participants=2, trials=1, hold_s=4.0, seed=3, modes=("robot_assisted",),
                    targets=("1", "2"))


@pytest.fixture(scope="module")
def default_study() -> dict:
    return run_study(DEFAULT, jobs=2).summary()


def test_shape_of_figure_9(default_study: dict) -> None:
    ho, ra = default_study["human_only"], default_study["robot_assisted"]
    assert set(ho) == set(ra) == {"1", "2", "3", "4", "5", "6"}
    for k in ra:
        assert ra[k] <= 1.5, f"robot-assisted target {k}: {ra[k]}"
    odd = [ho[k] for k in ("1", "3", "5")]
    even = [ho[k] for k in ("2", "4", "6")]
    assert min(odd) > max(even)  # the lower side is the awkward one
    assert sum(odd) / 3 >= 1.5 and sum(even) / 3 <= 1.3
    r = default_study["responses"]
    assert r["human_only"]["total"] == 0
    assert r["robot_assisted"]["total"] >= 2 and r["robot_assisted"]["refused"] == 0
    assert 0.0 <= r["robot_assisted"]["latency_s"]["mean"] < 0.2


def test_deterministic_for_a_seed_and_independent_of_jobs() -> None:
    # The sessions in worker processes (jobs=2) and in this one (jobs=1): the same study.
    parallel = run_study(SMALL, jobs=2)
    again = run_study(SMALL, jobs=1)
    assert json.dumps(again.summary(), sort_keys=True) == json.dumps(parallel.summary(),
                                                                     sort_keys=True)
    # Another seed is another study: its first session already differs.
    spec = parallel.sessions[0].spec
    other = run_session(spec, dataclasses.replace(SMALL, seed=4))
    def fingerprint(session: object) -> str:
        return json.dumps([dataclasses.asdict(t) for t in session.targets])  # type: ignore[attr-defined]

    assert fingerprint(other) != fingerprint(parallel.sessions[0])


def test_participants_span_the_paper_range() -> None:
    ps = participants(StudyConfig())
    hs = [h for h, _ in ps]
    assert len(ps) == 5 and min(hs) == 1.68 and max(hs) == 1.90
    assert sum(hs) / 5 == pytest.approx(1.79)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2] / "host"))
    return subprocess.run([sys.executable, "-m", "ergoglove.cli", *args], capture_output=True,
                          text=True, env=env, timeout=120)


@pytest.mark.parametrize("args", [["--participants", "0"], ["--trials", "-1"],
                                  ["--hold", "0"], ["--seed", "-2"], ["--jobs", "0"],
                                  ["--task", "nothing"], ["--hysteresis", "-1"],
                                  ["--docs", "/nonexistent.md"], ["--docs", "README.md"]])
def test_cli_rejects_bad_arguments(args: list[str], capsys: pytest.CaptureFixture[str]
                                   ) -> None:
    # In this process (the command line's own entry point, not a fresh interpreter per
    # case: 2 s of imports each); test_cli_small_run runs the real command.
    from ergoglove.cli import main

    try:
        rc = main(["experiment", *args])
    except SystemExit as e:  # argparse's own refusals
        rc = e.code
    assert rc not in (0, None)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0]


def test_cli_small_run(tmp_path: Path) -> None:
    out, js, doc = tmp_path / "out", tmp_path / "r.json", tmp_path / "doc.md"
    doc.write_text("before\n<!-- experiment:paper:default:begin -->\nOLD-CONTENT\n"
                   "<!-- experiment:paper:default:end -->\nafter\n")
    r = _cli("experiment", "--participants", "1", "--trials", "1", "--hold", "1",
             "--out", str(out), "--json", str(js), "--jobs", "1", "--docs", str(doc))
    assert r.returncode == 0, r.stderr
    text = doc.read_text()
    assert text.startswith("before\n") and text.endswith("after\n") and "OLD-CONTENT" not in text
    block = text.split("begin -->")[1].split("<!--")[0]
    assert "--participants 1 --trials 1" in block and "| 1 (lower) |" in block
    assert "human-only >= 2.5 at the odd targets" in block and "Goals:" in r.stdout + block
    assert "robot_assisted" in r.stdout and "[1/2]" in r.stderr  # plain progress lines
    d = json.loads(js.read_text())
    assert set(d["human_only"]) == {"1", "2", "3", "4", "5", "6"}
    assert set(d["robot_assisted"]) == {"1", "2", "3", "4", "5", "6"}
    assert (out / "figure9.png").stat().st_size > 10_000


def test_default_study(default_study: dict) -> None:
    s = default_study
    assert all(v <= 1.5 for v in s["robot_assisted"].values())
    assert min(s["human_only"][k] for k in "135") > max(s["human_only"][k] for k in "246")
