"""The calibration's logic on a fake clock: a simulated worker who follows the
instructions, one who cannot keep still or takes the wrong posture, a silent camera,
scripted BNO055 levels, and a glove whose storage fails."""

from __future__ import annotations

import contextlib
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from simperson import FakeClock, SimInputs, SimPerson, sim_levels

from ergoglove.calibrate import (
    BnoStatus,
    CalibrationError,
    CalibrationUI,
    PostureSettings,
    offsets_filename,
    run_bno_calibration,
    run_posture_calibration,
    store_offsets,
)
from ergoglove.cli.calibrate import PlainUI
from ergoglove.device import NackError, load_offsets_file
from ergoglove.ergonomics.calibration import CalibrationProcedure, PersonCalibration
from ergoglove.protocol import Identify, Nack, Offsets, Sensor
from ergoglove.protocol.messages import ErrorCode, SensorInfo
from ergoglove.stream.types import Calibration


@dataclass
class Recorder(CalibrationUI):
    """Records what would be shown; the simulated person reacts to ``posture``."""

    who: SimPerson | None = None
    clock: FakeClock | None = None
    events: list[tuple[str, object]] = field(default_factory=list)

    def bno_status(self, status: object, elapsed_s: float, timeout_s: float) -> None:
        self.events.append(("bno", (status, elapsed_s)))

    def posture(self, posture: object, index: int, total: int, attempt: int,
                attempts: int) -> None:
        self.events.append(("posture", (posture.stage, attempt)))  # type: ignore[attr-defined]
        if self.who is not None and self.clock is not None:
            self.who.adopt(self.clock.now(), posture.stage)  # type: ignore[attr-defined]

    def countdown(self, seconds_left: int) -> None:
        self.events.append(("countdown", seconds_left))

    def hold(self, s: object) -> None:
        self.events.append(("hold", s))

    def stage_result(self, result: object, attempt: int, attempts: int) -> None:
        self.events.append(("result", result))

    def of(self, kind: str) -> list[object]:
        return [v for k, v in self.events if k == kind]


def _session(who: SimPerson, *, settings: PostureSettings | None = None,
             arm: str = "right") -> tuple[CalibrationProcedure, SimInputs, FakeClock, Recorder]:
    clock = FakeClock()
    inputs = SimInputs(who, clock)
    ui = Recorder(who, clock)
    return CalibrationProcedure("p07", arm), inputs, clock, ui  # type: ignore[arg-type]


SETTINGS = PostureSettings(countdown_s=2.0, hold_s=3.0, attempts=3)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_a_worker_who_follows_the_instructions_is_calibrated(arm: str, tmp_path: Path) -> None:
    who = SimPerson(seed=11, arm=arm)
    proc, inputs, clock, ui = _session(who, arm=arm)
    cal = run_posture_calibration(proc, inputs, clock, ui, SETTINGS)
    results = ui.of("result")
    # A still worker is at times borderline on the elbow's std (camera noise on top of
    # sway): a retry is then what a person would get, too.
    assert [r.stage for r in results if r.accepted] == ["reference", "hanging"]  # type: ignore[attr-defined]
    assert all("unsteady" in r.reason for r in results if not r.accepted)  # type: ignore[attr-defined]
    assert len(results) <= 3
    assert [p[0] for p in ui.of("posture")] == [r.stage for r in results]  # type: ignore[index,attr-defined]
    assert ui.of("countdown")[:2] == [2, 1]
    # Segment lengths measured from the camera match the simulated person's.
    assert cal.upper_arm_length == pytest.approx(who.person.upper_arm_m, abs=0.02)
    assert cal.lower_arm_length == pytest.approx(who.person.forearm_m, abs=0.02)
    assert cal.arm == arm
    # Two holds and two countdowns of simulated time, no wall time.
    assert clock.now() == pytest.approx(len(results) * (2.0 + 3.0), abs=0.2)
    back = PersonCalibration.load(cal.save(tmp_path))
    assert back == cal


def test_the_steadiness_shown_while_holding_is_the_procedures_measure() -> None:
    who = SimPerson(seed=5)
    proc, inputs, clock, ui = _session(who)
    run_posture_calibration(proc, inputs, clock, ui, SETTINGS)
    holds = ui.of("hold")
    ref = [h for h in holds if h.stage == "reference"]  # type: ignore[attr-defined]
    assert ref[0].elapsed_s == 0 and not ref[0].has_data  # type: ignore[attr-defined]
    last = ref[-1]
    assert last.elapsed_s == pytest.approx(3.0)  # type: ignore[attr-defined]
    assert last.steady and last.posture_ok  # type: ignore[attr-defined]
    # ~30 camera frames and 100 glove samples a second
    assert 80 <= last.frames <= 92 and 290 <= last.samples <= 301  # type: ignore[attr-defined]
    # Updates about every update_s (0.25 s) over the 3 s hold, plus the start and the end.
    assert len(ref) == 13
    names = [c.name for c in last.posture]  # type: ignore[attr-defined]
    assert names == ["upper_arm_flexion", "upper_arm_abduction", "elbow_flexion",
                     "forearm_lateral"]


def test_an_unsteady_worker_is_rejected_with_the_reason_then_gives_up() -> None:
    who = SimPerson(seed=2, sway_scale=25.0)  # sways ~10x more than anyone asked to keep still
    proc, inputs, clock, ui = _session(who, settings=SETTINGS)
    with pytest.raises(CalibrationError) as e:
        run_posture_calibration(proc, inputs, clock, ui, SETTINGS)
    results = ui.of("result")
    assert len(results) == 3 and not any(r.accepted for r in results)  # type: ignore[attr-defined]
    assert all("unsteady" in r.reason for r in results)  # type: ignore[attr-defined]
    assert "rejected 3 times" in str(e.value) and "unsteady" in str(e.value)
    assert "\n" not in str(e.value)
    assert not ui.of("hold")[-1].steady  # type: ignore[attr-defined]


def test_an_off_posture_is_rejected_and_a_corrected_one_accepted() -> None:
    who = SimPerson(seed=4)
    off = np.zeros(7)
    off[0] = np.radians(35.0)  # upper arm raised forward instead of hanging
    who.offset = off
    proc, inputs, clock, ui = _session(who)

    class Corrects(Recorder):
        def stage_result(self, result: object, attempt: int, attempts: int) -> None:
            super().stage_result(result, attempt, attempts)
            who.offset = None  # told why: takes the right posture next time

    ui2 = Corrects(who, clock)
    run_posture_calibration(proc, inputs, clock, ui2, SETTINGS)
    results = ui2.of("result")
    assert [r.accepted for r in results] == [False, True, True]  # type: ignore[attr-defined]
    assert "posture off: upper_arm_flexion" in results[0].reason  # type: ignore[attr-defined]
    checks = {c.name: c for c in ui2.of("hold")[len(ui2.of("hold")) // 10].posture}  # type: ignore[attr-defined]
    assert not checks["upper_arm_flexion"].ok and checks["elbow_flexion"].ok


def test_a_silent_camera_is_one_clear_error() -> None:
    who = SimPerson(seed=1)
    proc, inputs, clock, ui = _session(who)
    inputs.silent_camera = True
    with pytest.raises(CalibrationError, match=r"no skeleton frames from sim-person within 5 s"):
        run_posture_calibration(proc, inputs, clock, ui, SETTINGS)
    assert clock.now() == pytest.approx(5.0, abs=0.1)


def test_a_source_that_ends_is_one_clear_error() -> None:
    who = SimPerson(seed=1)
    proc, inputs, clock, ui = _session(who)
    inputs.silent_camera = True
    inputs.skeleton_ended = True
    with pytest.raises(CalibrationError, match=r"sim-person ended.*speed=1"):
        run_posture_calibration(proc, inputs, clock, ui, SETTINGS)


def test_settings_are_validated() -> None:
    for bad in ({"hold_s": 0.0}, {"countdown_s": -1.0}, {"attempts": 0},
                {"hold_s": float("nan")}):
        with pytest.raises(ValueError):
            PostureSettings(**bad)  # type: ignore[arg-type]


# ------------------------------------------------------------------------- BNO055


def test_bno_levels_are_followed_until_all_reach_three() -> None:
    clock = FakeClock()
    ui = Recorder()
    out = run_bno_calibration(lambda: sim_levels(clock.now()), clock, ui, timeout_s=30.0)
    assert out.complete and out.elapsed_s == pytest.approx(6.0, abs=0.11)
    nexts = []
    for st, _ in ui.of("bno"):  # type: ignore[misc]
        n = st.next_subsystem()
        if not nexts or nexts[-1] != n:
            nexts.append(n)
    # The instructions move on as each subsystem completes: still, figure-eight, positions.
    assert nexts == ["gyr", "mag", "acc", None]


def test_bno_timeout_names_what_is_missing() -> None:
    clock = FakeClock()
    stuck = {"hand": Calibration(2, 3, 3, 1), "forearm": None}
    out = run_bno_calibration(lambda: stuck, clock, Recorder(), timeout_s=4.0)
    assert not out.complete and out.elapsed_s == pytest.approx(4.0)
    assert out.status.describe_missing() == "hand: sys 2, mag 1; forearm: no valid data"
    assert out.status.next_subsystem() == "mag"


def test_bno_status_with_no_data() -> None:
    st = BnoStatus({"hand": None, "forearm": None})
    assert not st.complete and st.next_subsystem() is None and len(st.missing()) == 8


class FakeDevice:
    def __init__(self, nack: bool = False) -> None:
        self.nack = nack
        self.saved: dict[Sensor, Offsets] | None = None
        self.offsets = {s: Offsets(1 + s, -2, 3, 40, 50, -60, 7, 8, 9, 1000, 480 + s)
                        for s in Sensor}

    def read_all_offsets(self) -> dict[Sensor, Offsets]:
        return dict(self.offsets)

    def save_offsets(self, sensor: None = None) -> dict[Sensor, Offsets]:
        assert sensor is None  # both sensors
        if self.nack:
            raise NackError(Nack(9, 0x88, ErrorCode.STORAGE_FAILED, 1), 0x88)
        self.saved = dict(self.offsets)
        return self.saved


IDENT = Identify((1, 2, 3), 1, 100, 0, (SensorInfo(0xA0, 0x311, 0), SensorInfo(0xA0, 0x311, 0)),
                 "glove/sim #2")


def test_offsets_are_stored_in_the_glove_and_on_the_host(tmp_path: Path) -> None:
    dev = FakeDevice()
    path = tmp_path / offsets_filename(IDENT)
    assert path.name == "offsets-glove_sim__2.json"
    saved = store_offsets(dev, path, IDENT)
    assert dev.saved == dev.offsets and saved.stored == dev.offsets
    assert load_offsets_file(path) == dev.offsets
    assert json.loads(path.read_text())["board_name"] == "glove/sim #2"


def test_a_storage_nack_keeps_the_offsets_on_the_host_and_says_so(tmp_path: Path) -> None:
    dev = FakeDevice(nack=True)
    path = tmp_path / "offsets-glove.json"
    with pytest.raises(CalibrationError, match=r"could not store.*STORAGE_FAILED.*offsets write"):
        store_offsets(dev, path, None)
    assert load_offsets_file(path) == dev.offsets


# ------------------------------------------------------------------------- plain output


def test_plain_output_of_a_whole_session() -> None:
    who = SimPerson(seed=11)
    clock = FakeClock()
    buf = io.StringIO()

    class Follows(PlainUI):
        def posture(self, posture: object, *a: int) -> None:
            super().posture(posture, *a)  # type: ignore[arg-type]
            who.adopt(clock.now(), posture.stage)  # type: ignore[attr-defined]

    ui = Follows(buf)
    run_bno_calibration(lambda: sim_levels(clock.now()), clock, ui, timeout_s=30.0)
    run_posture_calibration(CalibrationProcedure("p07", "right"), SimInputs(who, clock),
                            clock, ui, SETTINGS)
    text = buf.getvalue()
    lines = text.splitlines()
    assert "BNO055 calibration complete after 6.0 s" in lines, lines[:12]
    assert any("-> now: magnetometer" in ln for ln in lines)
    assert "  get into position: 2 1" in lines
    assert sum(ln.startswith("  hold ") and "steady" in ln for ln in lines) >= 6
    assert sum(ln.startswith("  accepted") for ln in lines) == 2
    # The BNO levels are printed when they change, not at every poll.
    assert sum(ln.startswith("  [") for ln in lines) < 15


@pytest.mark.parametrize("sway", [1.0, 3.0, 6.0])
def test_the_live_verdict_agrees_with_the_procedures(sway: float) -> None:
    """What the person sees at the end of a hold is what the procedure then decides:
    "steady" and posture ok when accepted, not steady when rejected as unsteady."""
    for seed in range(3):
        who = SimPerson(seed=100 + seed, sway_scale=sway)
        proc, inputs, clock, ui = _session(who)
        with contextlib.suppress(CalibrationError):  # rejected twice: still compared
            run_posture_calibration(proc, inputs, clock, ui,
                                    PostureSettings(countdown_s=2.0, hold_s=3.0, attempts=2))
        finals = [h for h in ui.of("hold") if h.elapsed_s == h.hold_s]  # type: ignore[attr-defined]
        results = ui.of("result")
        assert len(finals) == len(results)
        for h, r in zip(finals, results, strict=True):
            if r.accepted:  # type: ignore[attr-defined]
                assert h.steady and h.posture_ok, (h, r)  # type: ignore[attr-defined]
            elif r.reason.startswith("unsteady"):  # type: ignore[attr-defined]
                assert not h.steady, (h, r)  # type: ignore[attr-defined]
