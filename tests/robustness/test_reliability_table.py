"""The reliability table says "nothing" only when a run finished and found nothing."""

from __future__ import annotations

from pathlib import Path

import reliability_table as rt

SUITE = "fuzz: serial decoder (damaged streams)"


def _entry(passed: bool, found: list[str] | None = None) -> dict:
    return {"tried": 150, "unit": "streams", "found": found or [], "passed": passed,
            "date": "2026-12-16"}


def _row(text: str, start: str) -> str:
    return next(line for line in text.splitlines() if line.startswith(f"| {start}"))


def test_a_failed_run_is_a_finding_with_the_test_named(tmp_path: Path) -> None:
    summary = {SUITE: {"short": _entry(False)},
               "_failed": {"short": ["tests/robustness/test_fuzz_decoders.py::test_serial_x"]}}
    row = _row(rt.table(summary, {}, {}, tmp_path), SUITE)
    assert "short run failed: test_serial_x" in row and "| nothing |" not in row
    ok = _row(rt.table({SUITE: {"short": _entry(True)}}, {}, {}, tmp_path), SUITE)
    assert "| nothing |" in ok and "not run" in ok  # no soak entry: its cell says so


def test_fuzz_cells_come_from_the_log(tmp_path: Path) -> None:
    log = tmp_path / "fuzz.log"
    log.write_text("fuzz: fuzz_frame_rx for 10 s\nstat::number_of_executed_units: 1234\n"
                   "fuzz: fuzz_glove_commands for 10 s\n"
                   "==42==ERROR: AddressSanitizer: heap-buffer-overflow on address 0x1\n"
                   "SUMMARY: AddressSanitizer: heap-buffer-overflow eg_proto.c:12\n")
    runs = rt.fuzz_runs(log)
    t = rt.table({}, runs, {}, tmp_path)
    ok, bad = _row(t, "libFuzzer: fuzz_frame_rx"), _row(t, "libFuzzer: fuzz_glove_commands")
    assert "1,234 inputs in 10 s / not run" in ok and "| nothing |" in ok
    assert "ERROR: AddressSanitizer: heap-buffer-overflow" in bad and "stopped within" in bad
    log.write_text("fuzz: fuzz_frame_rx for 60 s\n")  # killed: no final statistics
    row = _row(rt.table({}, {}, rt.fuzz_runs(log), tmp_path), "libFuzzer: fuzz_frame_rx")
    assert "without final statistics" in row and "| nothing |" not in row


def test_suites_covered_elsewhere_come_from_their_junit_files(tmp_path: Path) -> None:
    t = rt.table({}, {}, {}, tmp_path)
    assert "| not run |" in _row(t, "recording killed")
    (tmp_path / "config.xml").write_text(
        '<testsuites><testsuite><testcase name="test_a"/><testcase name="test_b">'
        '<failure message="x"/></testcase><testcase name="test_c"><skipped/></testcase>'
        "</testsuite></testsuites>")
    row = _row(rt.table({}, {}, {}, tmp_path), "configuration")
    assert "(2 tests)" in row and "test_b failed" in row and "nothing" not in row
