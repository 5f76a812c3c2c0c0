"""``ergoglove calibrate`` end to end: the real command line against glove-sim, with a
simulated person who follows the printed instructions (skeleton over the live UDP feed,
orientations into glove-sim's --motion-udp), and every failure as one line."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from cli_session import cli, env, run_with_person, start_glove
from simperson import FakeClock, SimInputs, SimPerson, free_udp_port

from ergoglove.cli.sim_glove import SimGlove
from ergoglove.device import Device, load_offsets_file
from ergoglove.ergonomics.calibration import PersonCalibration
from ergoglove.protocol import Offsets, Sensor
from ergoglove.skeleton_sources import SkeletonWriter

pytestmark = pytest.mark.usefixtures("glove_sim_binary")

DISTINCT = {Sensor.HAND: Offsets(11, -12, 13, 140, -150, 160, 1, -2, 3, 1000, 512),
            Sensor.FOREARM: Offsets(-21, 22, -23, -240, 250, -260, -4, 5, -6, 1000, 640)}


def one_line_error(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("ergoglove: error: "), lines[0]
    return lines[0]


def wait_running(dev: Device, timeout: float = 3.0) -> tuple[object, object]:
    """The first sample with both sensors valid: (hand calib, forearm calib)."""
    for s in dev.stream.samples(timeout=timeout):
        if s.hand.valid and s.forearm.valid:
            return s.hand.calib, s.forearm.calib
    raise AssertionError("no valid sample from glove-sim")


def write_offsets(port: str, offsets: dict[Sensor, Offsets]) -> None:
    """As if the sensors had calibrated themselves to these (CALIB_STAT becomes 0xFF)."""
    with Device.open(port) as dev:
        wait_running(dev)
        dev.write_all_offsets(offsets)


def read_after_restart(store: Path) -> tuple[dict[Sensor, Offsets], tuple[object, object]]:
    sim = SimGlove(["--store", str(store)])
    try:
        with Device.open(sim.port) as dev:
            calib = wait_running(dev)
            return dev.read_all_offsets(), calib
    finally:
        sim.stop()


def test_a_whole_session_saves_the_person_and_the_glove(tmp_path: Path) -> None:
    store = tmp_path / "store"
    store.mkdir()
    sim, motion = start_glove(store)
    try:
        r = run_with_person(tmp_path, sim.port, motion, "--out", str(tmp_path / "out"),
                            "--person", "p01", "--countdown", "0", "--hold", "2.5",
                            "--attempts", "3")
    finally:
        sim.stop()
    assert r.returncode == 0, r.stderr + r.stdout
    assert r.stderr == ""
    out = r.stdout.splitlines()
    # The BNO055 levels rise from 0 (a fresh glove) and the instructions move on. The
    # first line printed may already show gyr/acc levels when the command starts late on a
    # loaded machine (the model's levels rise with time); sys is the last to rise (it
    # needs the magnetometer, which the person calibrates last).
    assert any("hand    sys 0 " in ln for ln in out), out[:12]
    assert any("-> now: magnetometer" in ln for ln in out)
    assert any(ln.startswith("BNO055 calibration complete after") for ln in out)
    offsets_path = tmp_path / "out" / "offsets-glove-sim.json"
    assert f"offsets stored in the glove (both sensors) and in {offsets_path}" in out
    # Both postures, in order, each accepted at last; the person reacted to the text.
    assert r.stages_seen[0] == "reference" and r.stages_seen[-1] == "hanging"
    assert sum(ln.startswith("  accepted") for ln in out) == 2
    assert any(" steady;" in ln for ln in out)
    cal_path = tmp_path / "out" / "p01-right.json"
    assert out[-1] == f"saved the calibration of p01 (right arm): {cal_path}"
    cal = PersonCalibration.load(cal_path)
    assert cal.person == "p01" and cal.arm == "right" and cal.source == "ergoglove"
    who = SimPerson(seed=3)
    assert cal.upper_arm_length == pytest.approx(who.person.upper_arm_m, abs=0.02)
    saved = load_offsets_file(offsets_path)
    assert set(saved) == {Sensor.HAND, Sensor.FOREARM}
    assert json.loads(offsets_path.read_text())["board_name"] == "glove-sim"
    # The glove kept them: restarted on the same store it reads them back, and its
    # sensors start fully calibrated (a glove without stored offsets starts at 0).
    back, (hand, forearm) = read_after_restart(store)
    assert back == saved
    assert (hand.sys, hand.gyr, hand.acc, hand.mag) == (3, 3, 3, 3)  # type: ignore[attr-defined]
    assert (forearm.sys, forearm.mag) == (3, 3)  # type: ignore[attr-defined]
    assert r.elapsed_s < 25


def test_offsets_reach_the_glove_store_even_when_the_camera_then_fails(tmp_path: Path
                                                                       ) -> None:
    """The sensors hold distinct offsets; the camera sends nothing: the offsets are stored
    (glove and host) before the posture phase fails with one line."""
    store = tmp_path / "store"
    store.mkdir()
    sim, motion = start_glove(store)
    try:
        write_offsets(sim.port, DISTINCT)
        r = run_with_person(tmp_path, sim.port, motion, "--out", str(tmp_path), "--person",
                            "p02", "--countdown", "0", "--hold", "2.5", "--skeleton-timeout",
                            "1", send_skeleton=False)
    finally:
        sim.stop()
    assert r.returncode == 1
    msg = one_line_error(r.stderr)
    assert "no skeleton frames from udp://127.0.0.1:" in msg and "within 1 s" in msg
    assert load_offsets_file(tmp_path / "offsets-glove-sim.json") == DISTINCT
    assert not (tmp_path / "p02-right.json").exists()
    back, _ = read_after_restart(store)
    assert back == DISTINCT


def test_a_storage_nack_is_one_line_and_the_offsets_stay_on_the_host(tmp_path: Path) -> None:
    sim, motion = start_glove(tmp_path / "no-such-dir")  # the glove's flash "fails"
    try:
        write_offsets(sim.port, DISTINCT)
        r = run_with_person(tmp_path, sim.port, motion, "--out", str(tmp_path), "--person",
                            "p03")
    finally:
        sim.stop()
    assert r.returncode == 1
    msg = one_line_error(r.stderr)
    assert "could not store the offsets" in msg and "STORAGE_FAILED" in msg
    assert "offsets write" in msg
    assert load_offsets_file(tmp_path / "offsets-glove-sim.json") == DISTINCT


def test_bno_timeout_is_one_line_naming_what_is_missing(tmp_path: Path) -> None:
    sim, motion = start_glove(None)
    try:
        r = run_with_person(tmp_path, sim.port, motion, "--out", str(tmp_path), "--person",
                            "p04", "--bno-timeout", "1")
    finally:
        sim.stop()
    assert r.returncode == 1
    msg = one_line_error(r.stderr)
    assert "BNO055 calibration incomplete after 1 s" in msg and "offsets not saved" in msg
    assert "hand: sys 0" in msg and "forearm: sys 0" in msg
    assert "BNO055 calibration incomplete" in r.stdout  # shown in the session too
    assert not list(tmp_path.glob("offsets-*.json"))


def test_a_posture_rejected_every_time_is_one_line(tmp_path: Path) -> None:
    who = SimPerson(seed=8)
    off = np.zeros(7)
    off[0] = np.radians(35.0)  # the upper arm raised forward, whatever they are told
    who.offset = off
    sim, motion = start_glove(None)
    try:
        r = run_with_person(tmp_path, sim.port, motion, "--out", str(tmp_path), "--person",
                            "p05", "--no-bno", "--countdown", "2", "--hold", "2.5",
                            "--attempts", "1", who=who)
    finally:
        sim.stop()
    assert r.returncode == 1
    msg = one_line_error(r.stderr)
    assert "the reference posture (reference) rejected 1 time; last: posture off: " \
           "upper_arm_flexion = 3" in msg
    assert r.stdout.count("  rejected: ") == 1
    assert "upper_arm_flexion 35 (0 +- 20 OFF)" in r.stdout  # shown while holding
    assert "get into position: 2 1" in r.stdout
    assert "BNO055 calibration skipped (--no-bno)" in r.stdout
    assert not (tmp_path / "p05-right.json").exists()


def test_a_recorded_file_read_at_once_is_one_line(tmp_path: Path) -> None:
    who = SimPerson(seed=1)
    clock = FakeClock()
    inputs = SimInputs(who, clock)
    clock.sleep(0.5)
    frames, _ = inputs.poll()
    path = tmp_path / "frames.jsonl"
    with SkeletonWriter(path) as w:
        w.write_all(frames)
    sim = SimGlove([])
    try:
        p = subprocess.run(cli("calibrate", "--port", sim.port, "--skeleton", f"file:{path}",
                               "--person", "p06", "--no-bno", "--countdown", "0", "--hold",
                               "2.5", "--out", str(tmp_path), "--headless"),
                           capture_output=True, text=True, env=env(tmp_path), timeout=30)
    finally:
        sim.stop()
    assert p.returncode == 1
    msg = one_line_error(p.stderr)
    assert f"file:{path} ended" in msg and "speed=1" in msg


@pytest.mark.parametrize(("args", "expect"), [
    (["--port", "/nonexistent/tty"], "cannot open /nonexistent/tty"),
    (["--port", "loop://", "--timeout", "0.3"],
     "no glove answers on loop:// (no answer to IDENTIFY within 0.3 s)"),
    (["--port", "loop://", "--hold", "1"], "--hold must be at least 2.25 s"),
    (["--port", "loop://", "--countdown", "-1"], "--countdown must be >= 0"),
    (["--port", "loop://", "--attempts", "0"], "--attempts must be >= 1"),
    (["--port", "loop://", "--bno-timeout", "nan"], "--bno-timeout must be > 0"),
    (["--port", "loop://", "--person", "a b"], "--person: person id 'a b' must match"),
    (["--port", "loop://", "--skeleton", "file:/nonexistent.jsonl"],
     "--skeleton file:/nonexistent.jsonl: cannot read /nonexistent.jsonl"),
    (["--port", "loop://", "--skeleton", "bogus:x"], "--skeleton bogus:x: "),
    (["--port", "loop://", "--config", "/nonexistent.toml"], "no such configuration file"),
    (["--port", "loop://", "--out", "/proc/no/such"], "--out /proc/no/such: cannot create"),
    ([], "a glove port is needed"),
    (["--port", "loop://", "--skeleton"], "give --skeleton SPEC"),
])
def test_mistakes_are_one_line_before_anything_happens(tmp_path: Path, args: list[str],
                                                       expect: str) -> None:
    base = ["calibrate", "--person", "p09", "--skeleton", f"udp://127.0.0.1:{free_udp_port()}",
            "--out", str(tmp_path)]
    if "--person" in args:
        base[1:3] = []
    if "--skeleton" in args:
        i = base.index("--skeleton")
        base[i:i + 2] = []
        if args[-1] == "--skeleton":  # none given: the configuration's default applies
            args = args[:-1]
    if "--out" in args:
        i = base.index("--out")
        base[i:i + 2] = []
    t0 = time.monotonic()
    p = subprocess.run(cli(*base, *args), capture_output=True, text=True, env=env(tmp_path),
                       timeout=30)
    assert p.returncode == 1, p
    assert expect in one_line_error(p.stderr)
    assert p.stdout == ""
    assert time.monotonic() - t0 < 10
    assert not list(tmp_path.glob("*.json"))


def test_skeleton_sim_is_a_simulated_person_who_follows_the_instructions(tmp_path: Path
                                                                         ) -> None:
    """`calibrate --skeleton sim`: no glove, no camera, no person needed - a glove-sim
    driven by a simulated person who takes each announced posture."""
    r = subprocess.run(cli("calibrate", "--skeleton", "sim", "--person", "newuser",
                           "--headless", "--no-bno", "--countdown", "2", "--hold", "2.5"),
                       capture_output=True, text=True, env=env(tmp_path), cwd=tmp_path,
                       timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    assert "played by a simulated person" in r.stdout
    saved = tmp_path / "newuser-right.json"
    assert saved.is_file() and "accepted" in r.stdout
    assert not list(tmp_path.glob("offsets-*.bin"))  # the simulator's flash stays its own
    r = subprocess.run(cli("calibrate", "--skeleton", "sim", "--port", "/dev/null",
                           "--person", "x"), capture_output=True, text=True,
                       env=env(tmp_path), cwd=tmp_path, timeout=60)
    assert r.returncode == 1 and "leave out --port" in r.stderr
