"""``ergoglove station`` / ``ergoglove fleet``: one-line errors, and a fleet run that
prints its totals and writes a readable fleet recording."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

from fleet_helpers import endpoint, free_port

from ergoglove.cli import main


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_station_refuses_bad_names_and_half_credentials() -> None:
    rc, _, err = _run(["station", "--name", "a/*", "--port", "loop://"])
    assert rc == 1 and "station name 'a/*'" in err and err.count("\n") == 1
    rc, _, err = _run(["station", "--name", "s1", "--port", "loop://", "--user", "s1"])
    assert rc == 1 and "--user needs --password-file" in err


def test_fleet_never_overwrites_a_recording(tmp_path: Path) -> None:
    f = tmp_path / "fleet.mcap"
    f.write_bytes(b"keep")
    rc, _, err = _run(["fleet", "--record", str(f), "--listen",
                       endpoint(free_port()), "--frames", "1"])
    assert rc == 1 and "exists" in err
    assert f.read_bytes() == b"keep"


def test_fleet_run_prints_totals_and_records(fleet_run: tuple[dict, Path]) -> None:
    from mcap.reader import make_reader

    snap, out = fleet_run
    row, row5 = snap["stations"]
    assert row["name"] == "bench-4" and row["worker"] == "w-fay"
    assert sum(row["level_s"]) > 6.5, (snap["bad_reasons"], [e[1] for e in snap["events"]])
    with out.open("rb") as f:
        topics = {ch.topic for _, ch, _ in make_reader(f).iter_messages()}
    assert {"/fleet/totals", "/fleet/bench-4/levels", "/fleet/bench-4/status"} <= topics
    assert "/fleet/bench-4/samples" not in topics  # not subscribed by default
    rc, md, _ = _run(["fleet", "--summarize", str(out)])
    assert rc == 0 and "| bench-4 (w-fay) |" in md and "| w-fay |" in md
    rc, _, err = _run(["fleet", "--summarize", str(out.parent / "none.mcap")])
    assert rc == 1 and "cannot open" in err


def test_fleet_counts_levels_unless_every_frame() -> None:
    for flags, counts in (([], "levels"), (["--every-frame"], "rula")):
        rc, out, _ = _run(["fleet", "--listen", endpoint(free_port()), "--duration", "0.2",
                           "--interval", "0.1", "--json", *flags])
        assert rc == 0 and json.loads(out[out.rindex("\n{"):])["counts"] == counts, flags


def test_fleet_storage_runs_and_refuses_what_it_cannot_do(tmp_path: Path) -> None:
    rc, _, err = _run(["fleet", "--storage", "--keep", "0"])
    assert rc == 1 and "--keep must be > 0" in err
    rc, _, err = _run(["fleet", "--storage", "--listen", endpoint(free_port()),
                       "--duration", "0.3", "--interval", "0.1"])
    assert rc == 0 and "0 station boots" in err
    rc, _, err = _run(["fleet", "--via-router"])
    assert rc == 1 and "--via-router joins the router given by --connect" in err
