"""Suite-wide rules: which tests are timing-sensitive.

``make test-py`` runs the suite in two passes (tests/run_passes.py): the tests marked
``timing`` alone, one at a time, on an otherwise quiet machine; everything else on two
xdist workers (``-n 2 --dist loadfile``). A test is ``timing`` when it asserts a wall-clock
bound, which another test running beside it could break. It is marked here, centrally, so
tests added anywhere are covered by default:

- by place: the HIL suites (a real-time firmware stream: period, jitter, grid, start-up
  bounds), any ``test_*_hil.py``, and the files in TIMING_FILES;
- by fixture: anything that starts a HIL glove (``start_glove``, ``launcher``);
- by name: a word of the test's name in TIMING_WORDS (``..._within_100_ms``, ``latency``);
- by body: the test's own code asserts on a clock reading (``time.monotonic()``,
  ``perf_counter()``, ``time.time()`` or a name computed from one) or on a ``latency``,
  ``elapsed``, ``took``, ``p99``... value;
- by hand: ``@pytest.mark.timing``, or a node id in TIMING_TESTS (bounds checked inside a
  helper or a subprocess, which the rules above cannot see); NOT_TIMING takes back what
  a rule marked that only runs on a simulated clock.

Marking too much costs only wall time; marking too little makes a flaky test, so when in
doubt a rule marks. ``pytest --timing-report`` lists what is marked and why.
"""

from __future__ import annotations

import ast
import functools
import inspect
import re
import sys
import textwrap
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent

#: directories whose every test is timing-sensitive (relative to tests/)
TIMING_DIRS = ("hil/", "hil_qemu/")
#: whole files: wall-clock bounds checked throughout, often in helpers or servers
TIMING_FILES = (
    "robot/test_rosbridge.py",  # 100 ms to stop on a fault; the server's own timing
    "robot/test_robot_live.py",  # data age < 0.5 s over a live glove-sim link
    "recording/test_foxglove_live.py",  # every channel to a subscriber within 100 ms
    "fleet/test_fleet_processes.py",  # a killed station reported within 2 s
    "monitor/test_monitor_fixes.py",  # rates fall to 0 Hz within a second
    # glove-sim captured in real time; fault windows and gaps judged on arrival times (a
    # busy second worker bunched the arrivals: 6 cases and the link drop failed with -n 2)
    "robustness/test_faults_end_to_end.py",
    # the demo is paced to the wall clock (glove-sim streams in real time, the robot and
    # the worker react on it): in a CI run at load 3 its responses at `side` came late
    # and the score never settled, so the run exited 1
    "demo/test_demo_cli.py",
)
#: single tests whose bound sits where the rules cannot see it
TIMING_TESTS = (
    # a simulated person follows the printed instructions in real time over UDP: under
    # load the holds turn "unsteady" (seen with -n 2); the session's elapsed_s < 25 s
    "calibrate/test_calibrate_cli.py::test_a_whole_session_saves_the_person_and_the_glove",
    "calibrate/test_calibrate_cli.py::test_a_posture_rejected_every_time_is_one_line",
    "calibrate/test_calibrate_cli.py::"
    "test_skeleton_sim_is_a_simulated_person_who_follows_the_instructions",
    # `record -d 1` must hold 0.8-1.3 s of glove data (0.50 s seen with -n 2 under load)
    "cli/test_settings_everywhere.py::test_record_uses_and_writes_the_variable",
)
#: tests a rule marks that run on a simulated clock only (checked by reading them): they
#: would cost serial time, and their file's module fixtures would be built in both passes
NOT_TIMING = (
    "experiment/test_experiment.py::test_shape_of_figure_9",  # the study's simulated clock
    "loop/test_loop.py::"  # loop.advance(): the closed loop's simulated clock
    "test_awkward_target_gets_a_response_and_the_score_falls_into_the_window",
    # "< 10 s" tells a refusal up front from one after a wait (BNO timeout 120 s, skeleton
    # 5 s); the refusal itself takes ~1 s of one core, so a second worker cannot reach 10 s
    "calibrate/test_calibrate_cli.py::test_mistakes_are_one_line_before_anything_happens",
    # "second" is the second reader of a port, not a time: refused at open; the only clock
    # is a 20 s guard while the first one opens it
    "cli/test_nothing_lost.py::test_a_second_reader_is_told_who_has_the_port",
    "host/test_transport.py::test_a_second_reader_of_a_device_is_refused_with_the_holder",
)
#: words of a test's name that mean a wall-clock bound
TIMING_WORDS = frozenset({
    "latency", "latencies", "jitter", "p50", "p90", "p95", "p99", "percentile", "period",
    "periods", "timing", "timings", "deadline", "watchdog", "within", "stale", "staleness",
    "timeout", "timeouts", "silent", "silence", "hz", "realtime", "wall", "ms",
    "second", "seconds"})
#: fixtures that start a real-time glove
TIMING_FIXTURES = frozenset({"start_glove", "launcher"})

_CLOCKS = re.compile(r"\b(monotonic|perf_counter|monotonic_ns|perf_counter_ns)\(\)|"
                     r"\btime\.time\(\)")
_TIMED_VALUES = re.compile(r"\b(latency\w*|elapsed\w*|took|wall\w*|p9[59]|p50|jitter)\b")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "timing: asserts a wall-clock bound; run alone (tests/conftest.py)")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--timing-report", action="store_true",
                     help="list the tests marked timing, with the rule that marked each")


def _assigned_names(tree: ast.AST) -> dict[str, str]:
    """name -> source of the value it was last assigned (plain ``a = ...`` only)."""
    out: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = ast.unparse(node.value)
    return out


@functools.cache
def _body_reason(func: object) -> str | None:
    """Why the function's own code is timing-sensitive, or None."""
    try:
        src = textwrap.dedent(inspect.getsource(func))  # type: ignore[arg-type]
        tree = ast.parse(src)
    except (OSError, TypeError, SyntaxError):
        return None
    if not _CLOCKS.search(src) and not _TIMED_VALUES.search(src):
        return None
    # names whose value comes from a clock reading, directly or through other such names
    values = _assigned_names(tree)
    clocked: set[str] = set()
    changed = True
    while changed:
        changed = False
        for name, value in values.items():
            if name not in clocked and (_CLOCKS.search(value) or any(
                    re.search(rf"\b{re.escape(c)}\b", value) for c in clocked)):
                clocked.add(name)
                changed = True
    # a clock start alone (t0 = monotonic()) is not a bound; what is compared with it is
    for node in ast.walk(tree):
        if not isinstance(node, ast.Assert):
            continue
        test = ast.unparse(node.test)
        if not any(isinstance(n, ast.Compare) for n in ast.walk(node.test)):
            continue
        if _CLOCKS.search(test):
            return f"asserts on a clock reading: {test[:60]}"
        used = {n.id for n in ast.walk(node.test) if isinstance(n, ast.Name)}
        hit = sorted(used & clocked)
        if hit:
            return f"asserts on {hit[0]}, a clock reading"
        m = _TIMED_VALUES.search(test)
        if m:
            return f"asserts on {m.group(0)}"
    return None


def timing_reason(item: pytest.Item) -> str | None:
    """The rule that makes ``item`` timing-sensitive, or None."""
    if item.get_closest_marker("timing") is not None:
        return "marked @pytest.mark.timing"
    try:
        rel = Path(str(item.path)).resolve().relative_to(TESTS).as_posix()
    except ValueError:
        return None
    if rel.startswith(TIMING_DIRS):
        return f"in {rel.split('/')[0]}/ (HIL)"
    if rel.endswith("_hil.py"):
        return "a HIL file"
    if rel in TIMING_FILES:
        return "listed in TIMING_FILES"
    base = f"{rel}::{item.name.split('[')[0]}"
    if base in TIMING_TESTS:
        return "listed in TIMING_TESTS"
    if base in NOT_TIMING:
        return None
    used = TIMING_FIXTURES.intersection(getattr(item, "fixturenames", ()))
    if used:
        return f"uses the {sorted(used)[0]} fixture"
    words = set(item.name.split("[")[0].lower().split("_"))
    hit = sorted(words & TIMING_WORDS)
    if hit:
        return f"its name says {hit[0]!r}"
    func = getattr(item, "function", None)
    if func is not None:
        return _body_reason(func)
    return None


@pytest.hookimpl(tryfirst=True)  # before -m deselects by the marker
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    reasons: list[tuple[str, str]] = []
    for item in items:
        why = timing_reason(item)
        if why is None:
            continue
        if item.get_closest_marker("timing") is None:
            item.add_marker(pytest.mark.timing)
        reasons.append((item.nodeid, why))
    if config.getoption("--timing-report"):
        width = max((len(n) for n, _ in reasons), default=0)
        lines = [f"{n:<{width}}  {w}" for n, w in reasons]
        print(f"\n{len(reasons)} of {len(items)} tests are timing-sensitive:\n"
              + "\n".join(lines))


# ---- xdist: one robustness tally for the run ------------------------------------------------
# tests/robustness/conftest.py counts what each suite tried (robust_tally) and, at the end of
# the session, prints the totals and merges them into build/robustness/summary.json. Under
# xdist each worker holds only its share and its terminal output is not shown, so workers
# send their counts here (workeroutput) and the controller reports the sum, once.
ROBUSTNESS_CONFTEST = TESTS / "robustness" / "conftest.py"
_FAILED: list[str] = []
_ASIDE: list[object] = []  # the robustness conftest, loaded here when the controller has not


def _is_worker(config: pytest.Config) -> bool:
    return hasattr(config, "workeroutput")


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.failed and report.nodeid not in _FAILED:
        _FAILED.append(report.nodeid)


def _robustness_module(config: pytest.Config) -> object:
    """tests/robustness/conftest.py in the controller: the controller's own (when it
    collected tests/robustness itself, its hooks run as usual), else one loaded aside,
    whose hooks are called from here."""
    for plugin in config.pluginmanager.get_plugins():
        if getattr(plugin, "__file__", None) == str(ROBUSTNESS_CONFTEST):
            return plugin
    if not _ASIDE:
        import importlib.util

        spec = importlib.util.spec_from_file_location("_robustness_session",
                                                      ROBUSTNESS_CONFTEST)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        _ASIDE.append(mod)
    return _ASIDE[0]


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node: object, error: object) -> None:
    """Controller: add a finished worker's counts to the run's."""
    shard = getattr(node, "workeroutput", {}).get("robust_tally")
    if not shard:
        return
    _robustness_module(node.config)  # type: ignore[attr-defined]
    import robust_tally  # on sys.path: the robustness conftest puts it there

    for suite, n in shard["tried"].items():
        robust_tally.TRIED[suite] += n
    for suite, unit in shard["unit"].items():
        robust_tally.UNIT.setdefault(suite, unit)
    for suite, found in shard["found"].items():
        robust_tally.FOUND[suite].extend(f for f in found if f not in robust_tally.FOUND[suite])


def pytest_terminal_summary(terminalreporter: object) -> None:
    for mod in _ASIDE:
        mod.pytest_terminal_summary(terminalreporter)  # type: ignore[attr-defined]


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    config = session.config
    if _is_worker(config):
        tally = sys.modules.get("robust_tally")
        if tally is not None and tally.TRIED:
            config.workeroutput["robust_tally"] = {  # type: ignore[attr-defined]
                "tried": dict(tally.TRIED), "unit": dict(tally.UNIT),
                "found": {k: list(v) for k, v in tally.FOUND.items()}}
        return
    for mod in _ASIDE:
        mod._FAILED[:] = list(_FAILED)  # type: ignore[attr-defined]
        mod.pytest_sessionfinish(session, exitstatus)  # type: ignore[attr-defined]
