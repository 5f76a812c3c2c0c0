"""The conformance kit (``ergoglove conformance``) against glove-sim, the ESP32 host build
(glove-sim-esp32) and the QEMU image (conftest.py's three launchers): every check of
protocol/SPEC.md passes, except those listed in KNOWN_FAILING."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hil_helpers import StartGlove

from ergoglove.cli import main

#: Failures the kit finds in today's firmware, owned by another issue (none now).
KNOWN_FAILING: set[str] = set()


def test_conformance_kit_passes(start_glove: StartGlove, tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    store = tmp_path / "store"
    store.mkdir()
    glove = start_glove(store=store)
    rc = main(["conformance", "--port", glove.port])
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("§")]
    failed = {re.split(r"\s{2,}", ln)[1] for ln in rows if "  FAIL  " in ln}
    assert len(rows) >= 60, out  # every command and edge case, not a handful
    assert all(re.match(r"§[0-9]", ln) for ln in rows), out  # each cites its section
    assert failed <= KNOWN_FAILING, out
    assert rc == (1 if failed else 0), out
    assert re.search(r"^\d+ passed, \d+ failed, 0 skipped$", out, re.M), out
    took = re.search(r"^run took (\d+\.\d) s$", out, re.M)  # docs/conformance.md says so
    assert took and 0 < float(took.group(1)) < 300, out
