"""``ergoglove report`` on a fleet recording made by a real fleet run: per station and
per worker, the shift's action-level time, causes and responses, the same seconds as the
fleet's own totals; a torn file and forged messages are reported, not fatal."""

from __future__ import annotations

import collections
import json
import re
from pathlib import Path

import pytest
from fleet_helpers import run_cli

from ergoglove.fleet import protocol as p
from ergoglove.fleet.ledger import Shifts
from ergoglove.fleet.recording import FleetRecorder
from ergoglove.fleet.report import FleetData, is_fleet_recording
from ergoglove.recording.schema import _SCORE_FIELDS
from ergoglove.report import load_input

_BOOLS = {"shoulder_raised", "abducted", "lower_arm_out_of_plane", "wrist_deviated",
          "wrist_twist_near_end", "wrist_known", "shoulder_raise_known"}


def test_report_of_a_fleet_run_matches_the_fleets_totals(fleet_run: tuple[dict, Path],
                                                        tmp_path: Path) -> None:
    snap, rec = fleet_run
    assert is_fleet_recording(rec)
    d = load_input(rec)
    assert isinstance(d, FleetData) and d.complete and not d.refused
    assert d.stations() == ["bench-4", "bench-5"] and d.workers() == ["w-fay", "w-gus"]
    by = {r["name"]: r for r in snap["stations"]}
    for name in d.stations():
        # the file holds every message the fleet counted, recovered ones included
        assert d.level_s(name) == pytest.approx(by[name]["level_s"], abs=1e-6), name
        assert len(d.decisions_of(name)) == by[name]["decisions"]
    assert sum(d.level_s("bench-4")) > sum(d.level_s("bench-5")) + 3.0  # never mixed
    assert d.level_s("w-gus", station=False) == d.level_s("bench-5")
    (shift,) = d.shift_labels()
    assert shift == snap["shift"]
    assert d.level_s("bench-4", shift) == pytest.approx(by["bench-4"]["shift_s"], abs=1e-6)
    assert len(d.decisions) > 0  # the session leaves the window: causes to report

    out = tmp_path / "fleet.html"
    rc, stdout, err = run_cli(["report", str(rec), "--out", str(out), "-q"])
    assert rc == 0, err
    page = out.read_text()
    assert "Fleet report: fleet.mcap" in page and 'id="fleet_levels"' in page
    for row in ("bench-4 (w-fay)", "bench-5 (w-gus)", "w-fay (bench-4)", "w-gus (bench-5)"):
        assert f"<td>{row}</td><td>{shift}</td>" in page, row
    scored4 = sum(by["bench-4"]["level_s"][1:]) / 60
    assert f"<td>bench-4 (w-fay)</td><td>{shift}</td><td>{scored4:.1f} min</td>" in page
    causes = collections.Counter(x.record.cause for x in d.decisions_of("bench-4"))
    cause_row = re.search(r"<td>station</td><td>bench-4</td><td>[^<]*</td>((?:<td>\d+</td>){6})",
                          page)
    assert cause_row is not None
    from ergoglove.report.data import CAUSE_LABELS
    assert re.findall(r"\d+", cause_row.group(1)) == [str(causes.get(c.name, 0))
                                                      for c in CAUSE_LABELS]
    assert "Responses and the robots&#x27; answers" in page or "robots' answers" in page
    answered = [x for x in d.decisions if x.record.end is not None]
    assert answered  # the simulated robot completes them (robot_done_after)
    rc, _, err = run_cli(["report", str(rec), "--out", str(out), "-q"])
    assert rc == 1 and "exists" in err  # never overwritten without --force


def _recording(path: Path, envs: list[p.Envelope], extra: list[tuple[str, bytes]] = ()
               ) -> None:
    r = FleetRecorder(path, "plant", shifts=Shifts((7, 19), 1.0))
    for e in envs:
        r.message(e)
    for topic, data in extra:
        r._write(topic, r._schemas["rula"], 1.0e9, data)
    r.totals({"wall": 1.0e9, "stations": [], "workers": []})
    r.close()


def _rula(station: str, seq: int, t: float, level: int) -> p.Envelope:
    scores = {k: False if k in _BOOLS else 1 for k in _SCORE_FIELDS}
    scores.update(action_level=level, final=2 * level)
    msg = {"t": t, "kind": "glove", "valid": True, "arm_score": 3, "problems": 0,
           "problem_names": [], "scores": scores, "status": ""}
    return p.Envelope("plant", station, "w-x", "b00t", "rula", seq, 1.0e9 + t, msg)


def test_forged_and_torn_fleet_files_are_reported_not_fatal(tmp_path: Path) -> None:
    envs = [_rula("s1", i, 0.01 * i, 2 if i < 50 else 3) for i in range(100)]
    forged = _rula("s2", 0, 0.0, 4)
    bad = [("/fleet/s1/rula", b"{not json"),
           ("/fleet/s1/rula", forged.encode()),  # s2's message on s1's channel
           ("/fleet/s1/rula", envs[3].encode())]  # a duplicate: counted once
    f = tmp_path / "f.mcap"
    _recording(f, envs, bad)
    d = load_input(f)
    assert isinstance(d, FleetData) and d.shifts == Shifts((7, 19), 1.0)
    assert d.stations() == ["s1"]  # the forged s2 message is not s2's exposure
    assert sum(d.refused.values()) == 2 and d.messages == 101
    assert d.level_s("s1")[2] == pytest.approx(0.50) and d.level_s("s1")[3] == pytest.approx(
        0.49)
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(f.read_bytes()[: f.stat().st_size - 200])  # a killed service
    d2 = load_input(torn)
    assert isinstance(d2, FleetData) and not d2.complete and d2.stations() == ["s1"]
    out = tmp_path / "torn.html"
    rc, _, err = run_cli(["report", str(torn), "--out", str(out), "-q"])
    assert rc == 0, err
    assert "The recording is incomplete" in out.read_text()
    # a session recording is still a session report
    assert not is_fleet_recording(tmp_path / "none.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + json.dumps({"x": 1}).encode())
    rc, _, err = run_cli(["report", str(junk), "--out", str(tmp_path / "j.html"), "-q"])
    assert rc == 1 and err.count("\n") == 1
