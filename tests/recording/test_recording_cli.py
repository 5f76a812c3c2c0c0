"""``ergoglove record`` and ``ergoglove replay`` through the real command line: from the
simulated glove on a pty with a skeleton file, killed with SIGKILL, stopped with
SIGTERM, and every user mistake as one clean line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import rec_cli
import rec_synth

from ergoglove.recording import T_RAW, T_RULA, Recording

ROOT = Path(__file__).resolve().parents[2]
GLOVE_SIM = ROOT / "build" / "glove-sim"
# `make test` builds glove-sim first; only a bare pytest run on a user's machine may lack it,
# and CI must never skip
needs_sim = pytest.mark.skipif(not GLOVE_SIM.exists() and not os.environ.get("CI"),
                               reason="needs `make glove-sim`")


@pytest.fixture
def glove_pty():  # type: ignore[no-untyped-def]
    from ergoglove.cli.sim_glove import SimGlove
    with SimGlove(["--noise", "0.001"], binary=GLOVE_SIM) as sim:
        yield sim.port


@pytest.fixture(scope="module")
def skeleton_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """30 Hz frames of the synthetic worker (arm abducted after 1 s), 20 s long."""
    from ergoglove.skeleton_sources import write_frames
    frames = [x for kind, _t, x in rec_synth.events(20.0, t0=0.0) if kind == "skeleton"]
    path = tmp_path_factory.mktemp("sk") / "frames.jsonl"
    write_frames(path, frames)
    return path


@needs_sim
def test_record_from_glove_pty_with_skeleton_then_replay_exactly(
        tmp_path: Path, glove_pty: str, skeleton_file: Path) -> None:
    out = tmp_path / "run.mcap"
    p = rec_cli.run("record", "--port", glove_pty, "--skeleton", f"file:{skeleton_file}",
                    "--out", str(out), "--duration", "2.5")
    assert p.returncode == 0, p.stderr
    assert f"wrote {out}" in p.stderr and "skeleton frames" in p.stderr
    counts = Recording(out, validate=True).scan().counts
    assert counts[T_RAW] > 20 and counts["/glove/samples"] > 200
    assert 60 <= counts["/skeleton"] <= 80
    # the BNO055s boot for a moment: samples without VALID are recorded, not scored
    valid = sum(1 for m in Recording(out).messages(["/glove/samples"])
                if m.data["hand"]["valid"] and m.data["forearm"]["valid"])
    assert valid > 150
    assert counts[T_RULA] == valid + counts["/skeleton"]
    r = rec_cli.run("replay", str(out))
    assert r.returncode == 0, r.stderr
    assert "exact: every recorded output reproduced" in r.stderr
    j = rec_cli.run("replay", str(out), "--json", "-q")
    lines = [json.loads(x) for x in j.stdout.splitlines()]
    assert sum(1 for x in lines if x["topic"] == "/rula") == counts[T_RULA]


def _wait_for_data(path: Path, proc: subprocess.Popen[str], timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size > 20_000:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the recorder wrote nothing")


@needs_sim
def test_sigkill_leaves_a_file_readable_up_to_the_last_second(tmp_path: Path,
                                                              glove_pty: str) -> None:
    out = tmp_path / "killed.mcap"
    proc = rec_cli.popen("record", "--port", glove_pty, "--out", str(out), "-q")
    try:
        _wait_for_data(out, proc)
        time.sleep(1.5)
        killed_at = time.monotonic()  # CLOCK_MONOTONIC: the recorder's session clock
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(5)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    rec = Recording(out)
    s = rec.scan()
    assert not rec.complete and "without the MCAP footer" in (rec.damage or "")
    assert s.last_t is not None and s.last_t >= killed_at - 1.0, (killed_at - s.last_t)
    r = rec_cli.run("replay", str(out))
    assert r.returncode == 0, r.stderr
    assert "warning" in r.stderr and "exact" in r.stderr


@needs_sim
def test_sigterm_finishes_the_file(tmp_path: Path, glove_pty: str) -> None:
    out = tmp_path / "term.mcap"
    proc = rec_cli.popen("record", "--port", glove_pty, "--out", str(out))
    _wait_for_data(out, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 143, err  # 128 + SIGTERM, after the summary (issue 15)
    assert "stopped: SIGTERM" in err
    rec = Recording(out)
    rec.scan()
    assert rec.complete and rec.session_end is not None
    assert rec.session_end["reason"] == "SIGTERM"


def test_record_from_a_replayed_byte_file_ends_by_itself(tmp_path: Path) -> None:
    raw = b"".join(x for kind, _t, x in rec_synth.events(1.0) if kind == "raw")
    src = tmp_path / "wire.bin"
    src.write_bytes(raw)
    out = tmp_path / "r.mcap"
    p = rec_cli.run("record", "--port", f"replay:{src}", "--out", str(out))
    assert p.returncode == 0, p.stderr
    # 100 sent: one lost, one corrupted, the first lost to synchronisation (SPEC 1.3)
    assert "stopped: end of input" in p.stderr and "97 samples" in p.stderr
    assert "nominal" in p.stderr
    assert rec_cli.run("replay", str(out)).returncode == 0


def test_replay_of_another_calibration_rescores(synthetic_recording: Path,
                                                tmp_path: Path) -> None:
    cal, _ = rec_synth.calibration()
    from dataclasses import replace
    other = replace(cal, angle_offsets={"upper_arm_abduction": 15.0})
    path = other.save(tmp_path / "other.json")
    p = rec_cli.run("replay", str(synthetic_recording), "--calibration", str(path), "-q",
                    "--json")
    assert p.returncode == 0, p.stderr
    assert any('"topic": "/assistant/decisions"' in x for x in p.stdout.splitlines())


@pytest.mark.parametrize("args,code", [
    (["record", "--port", "/dev/does-not-exist", "--out", "{tmp}/x.mcap"], 1),
    (["record", "--port", "loop://", "--out", "{tmp}/nodir/x.mcap"], 1),
    (["record", "--port", "loop://", "--out", "{tmp}/x.mcap", "--duration", "-1"], 1),
    (["record", "--port", "loop://", "--out", "{tmp}/x.mcap", "--calibration",
      "{tmp}/none.json"], 1),
    (["record", "--port", "loop://", "--out", "{tmp}/x.mcap", "--skeleton", "bogus:x"], 1),
    (["record", "--port", "loop://"], 2),
    (["replay"], 2),
    (["replay", "{tmp}/none.mcap"], 1),
    (["replay", "{tmp}/garbage.mcap"], 1),
    (["replay", "{rec}", "--speed", "-2"], 1),
    (["replay", "{rec}", "--out", "{rec}"], 1),
])
def test_user_mistakes_are_one_line(tmp_path: Path, synthetic_recording: Path,
                                    args: list[str], code: int) -> None:
    (tmp_path / "garbage.mcap").write_bytes(b"\x89MCAP0\r\n" + os.urandom(300))
    argv = [a.format(tmp=tmp_path, rec=synthetic_recording) for a in args]
    p = rec_cli.run(*argv)
    rec_cli.assert_clean_error(p, code)


def test_help_everywhere() -> None:
    for sub in ("record", "replay", "plot", "report"):
        p = rec_cli.run(sub, "--help")
        assert p.returncode == 0 and "usage:" in p.stdout, p.stderr
