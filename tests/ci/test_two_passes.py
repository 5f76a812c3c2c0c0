"""make test-py's two passes (tests/run_passes.py) and the rules that split the suite
(tests/conftest.py), on a small suite made here: which tests the rules mark ``timing``,
that those run alone and the rest on xdist workers, that one summary line sums both and a
failure in either fails the run, and that the robustness tally is summed over workers."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(TESTS))

import run_passes  # noqa: E402

SUITE = {
    "hil/test_h.py": """
import os
def test_any_hil_test():
    assert "PYTEST_XDIST_WORKER" not in os.environ  # the timing pass runs alone
""",
    "test_a.py": """
import os, time
import pytest

@pytest.fixture
def start_glove():
    return None

def test_plain():
    assert "PYTEST_XDIST_WORKER" in os.environ  # the others run on workers

def test_clocked():
    t0 = time.monotonic()
    gap = time.monotonic() - t0
    assert gap < 5  # a name computed from a clock reading

def test_direct_clock():
    t0 = time.perf_counter()
    assert time.perf_counter() - t0 < 5

def test_a_wait_loop_alone_is_no_bound():
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        break
    assert 1 + 1 == 2

def test_reply_within_100_ms():
    pass

def test_latency_value():
    latency_s = 0.01
    assert latency_s < 0.2

def test_uses_the_glove(start_glove):
    pass

@pytest.mark.timing
def test_marked_by_hand():
    pass

def test_fails_on_a_worker():
    assert os.environ.get("FAIL_ONE") != "1"
""",
    "test_b_hil.py": """
def test_in_a_hil_file():
    pass
""",
    "robustness/test_r1.py": """
from robust_tally import tally
def test_one():
    tally("suite x", tried=3, unit="inputs")
""",
    "robustness/test_r2.py": """
from robust_tally import tally
def test_two():
    tally("suite x", tried=4, unit="inputs", found="a finding")
""",
}
TIMING = {"hil/test_h.py::test_any_hil_test", "test_a.py::test_clocked",
          "test_a.py::test_direct_clock", "test_a.py::test_reply_within_100_ms",
          "test_a.py::test_latency_value", "test_a.py::test_uses_the_glove",
          "test_a.py::test_marked_by_hand", "test_b_hil.py::test_in_a_hil_file"}


@pytest.fixture(scope="module")
def suite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("suite")
    (root / "pytest.ini").write_text("[pytest]\n")
    tests = root / "tests"
    for rel, text in SUITE.items():
        (tests / rel).parent.mkdir(parents=True, exist_ok=True)
        (tests / rel).write_text(text)
    shutil.copy(TESTS / "conftest.py", tests / "conftest.py")
    for name in ("conftest.py", "robust_tally.py"):  # the real bookkeeping
        shutil.copy(TESTS / "robustness" / name, tests / "robustness" / name)
    return root


def pytest_args(root: Path) -> list[str]:
    return ["-q", "-ra", "-p", "no:cacheprovider", "-c", str(root / "pytest.ini"),
            "--rootdir", str(root), str(root / "tests")]


def env(**extra: str) -> dict[str, str]:
    e = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "ERGOGLOVE_"))}
    return {**e, **extra}


def test_two_passes_split_by_the_rules_and_sum_into_one_line(suite: Path,
                                                              tmp_path: Path) -> None:
    p = subprocess.run([sys.executable, str(TESTS / "run_passes.py"), "-j", "2",
                        "--results", str(tmp_path), *pytest_args(suite)],
                       capture_output=True, text=True, timeout=300, env=env(FAIL_ONE="1"))
    out = p.stdout
    # what the rules marked ran in the first pass, alone (its tests check they are not
    # on a worker, the others that they are)
    ran_alone = {f"{tc.get('classname', '').replace('.', '/')}.py::{tc.get('name')}"
                 for tc in ET.parse(tmp_path / "timing.xml").getroot().iter("testcase")}
    assert {t.removeprefix("tests/") for t in ran_alone} == TIMING
    # one line sums both passes; the failure in the second fails the run
    n = len(TIMING) + 5  # + test_plain, the deadline, the failing one, two robustness
    assert p.returncode == 1, out + p.stderr
    assert out.strip().splitlines()[-1] == f"{n - 1} passed, 1 failed, 0 skipped", out
    assert "test_fails_on_a_worker" in out.split("short test summary info")[-1], out
    # the robustness tally of two workers (loadfile: one file each), summed once
    assert out.count("suite x: 7 inputs tried; found: a finding") == 1, out
    summary = json.loads((suite / "build" / "robustness" / "summary.json").read_text())
    assert summary["suite x"]["short"]["tried"] == 7
    assert summary["_failed"]["short"] == ["tests/test_a.py::test_fails_on_a_worker"]


def test_a_pass_that_breaks_before_reporting_fails_the_run() -> None:
    def done(rc: int, tests: int = 0, failures: int = 0) -> run_passes.Pass:
        p = run_passes.Pass("p", [], Path("/nonexistent"), rc=rc, tests=tests,
                            failures=failures)
        return p

    assert run_passes.summarise([done(0, 3), done(0, 4)])[1] == 0
    assert run_passes.summarise([done(5), done(0, 4)])[1] == 0  # one empty selection
    lines, rc = run_passes.summarise([done(5), done(5)])
    assert rc == 1 and lines[-1] == "0 passed, 2 failed, 0 skipped"  # nothing ran
    lines, rc = run_passes.summarise([done(0, 3), done(4)])  # a usage error, say
    assert rc == 1 and lines[-1] == "3 passed, 1 failed, 0 skipped"
    lines, rc = run_passes.summarise([done(1, 3, 1), done(0, 4)])
    assert rc == 1 and lines[-1] == "6 passed, 1 failed, 0 skipped"
