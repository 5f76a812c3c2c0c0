from __future__ import annotations

import json
import sys
import threading
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))

from fleet_helpers import (  # noqa: E402 (the path above first)
    endpoint,
    free_port,
    replay_into,
    run_cli,
    session_calls,
    station_session,
)


@pytest.fixture(scope="session")
def fleet_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    """A real fleet run (the CLI, Zenoh on loopback) recording two stations with two
    workers; the second publishes a shorter stretch, so their totals differ. Returns
    the totals it printed (--json) and its recording."""
    from ergoglove.fleet.station import StationPublisher

    calls = session_calls()
    port = free_port()
    out = tmp_path_factory.mktemp("fleet") / "fleet.mcap"
    result: list[tuple[int, str, str]] = []
    th = threading.Thread(target=lambda: result.append(run_cli(
        ["fleet", "--site", "plant", "--listen", endpoint(port), "--duration", "4",
         "--interval", "1", "--record", str(out), "--json"])))
    th.start()
    z = station_session(port)
    try:
        a = StationPublisher(z, "plant", "bench-4", worker="w-fay")
        b = StationPublisher(z, "plant", "bench-5", worker="w-gus")
        replay_into(a, calls[:2400])  # ~7.5 s of session (computed before the clock runs)
        replay_into(b, calls[:900])  # live, or recovered from the station's ledger
        th.join(15)
        a.close()
        b.close()
    finally:
        z.close()
    rc, stdout, _ = result[0]
    assert rc == 0
    return json.loads(stdout[stdout.rindex("\n{") :]), out
