"""One configuration, loaded the same way by every command: a setting given as an
ERGOGLOVE_* variable (or in $ERGOGLOVE_CONFIG, or with --set) is the one the command uses,
and it is written into the recording and shown by the monitor. The real CLI against
glove-sim. (The demo's case rides on tests/demo/test_demo_cli.py's one demo run.)"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from ergoglove.cli.sim_glove import SimGlove
from ergoglove.recording.reader import Recording

CLI = [sys.executable, "-m", "ergoglove.cli"]


@pytest.fixture(scope="module")
def glove(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SimGlove]:
    g = SimGlove(link=tmp_path_factory.mktemp("glove") / "glove")
    yield g
    g.stop()


def _env(tmp_path: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOGLOVE_")}
    env["XDG_CONFIG_HOME"] = str(tmp_path / "xdg")  # no per-user file of the machine's
    env.update(extra)
    return env


def _run(args: list[str], env: dict[str, str], timeout: float = 60
         ) -> subprocess.CompletedProcess[str]:
    return subprocess.run(CLI + args, env=env, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def test_config_summary_shows_the_variable(tmp_path: Path) -> None:
    r = _run(["config", "--summary"], _env(tmp_path, ERGOGLOVE_ASSISTANT_THRESHOLD="7"))
    assert r.returncode == 0, r.stderr
    assert "threshold = 7" in r.stdout and "ERGOGLOVE_ASSISTANT_THRESHOLD" in r.stdout


def test_record_uses_and_writes_the_variable(glove: SimGlove, tmp_path: Path) -> None:
    out = tmp_path / "r.mcap"
    r = _run(["record", "-p", glove.port, "-o", str(out), "-d", "1", "-q"],
             _env(tmp_path, ERGOGLOVE_ASSISTANT_THRESHOLD="7",
                  ERGOGLOVE_ASSISTANT_HYSTERESIS_DEG="1.5"))
    assert r.returncode == 0, r.stderr
    s = Recording(out).session
    assert s is not None
    assert s["config"]["assistant"]["threshold"] == 7
    assert s["config"]["assistant"]["hysteresis_deg"] == 1.5
    rec = s["notes"]["settings"]
    assert rec["values"]["assistant.threshold"] == 7
    assert rec["sources"]["assistant.threshold"] == "env ERGOGLOVE_ASSISTANT_THRESHOLD"
    # ergoglove info: the settings, the glove's identity, the channels
    r = _run(["info", str(out), "--json"], _env(tmp_path))
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["assistant"]["threshold"] == 7
    assert info["settings"]["sources"]["assistant.threshold"].startswith("env ")
    assert info["glove"]["board"] == "glove-sim" and info["glove"]["protocol"] == 1
    counts = Recording(out).scan().counts
    assert info["channels"] == counts and info["link"]["samples"] == counts["/glove/samples"]
    assert 0.8 < info["duration_s"] < 1.3 and info["skipped"] == []
    r = _run(["info", str(out)], _env(tmp_path))
    assert "threshold 7" in r.stdout and "glove-sim firmware" in r.stdout


def test_record_takes_port_and_arm_from_the_per_user_file(glove: SimGlove,
                                                          tmp_path: Path) -> None:
    user = tmp_path / "xdg" / "ergoglove"
    user.mkdir(parents=True)
    (user / "config.toml").write_text(f'[glove]\nport = "{glove.port}"\n'
                                      '[person]\narm = "left"\n[assistant]\nthreshold = 4\n')
    out = tmp_path / "r.mcap"
    # --set beats the variable, which beats the file
    r = _run(["record", "-o", str(out), "-d", "1", "-q", "--set", "assistant.threshold=5"],
             _env(tmp_path, ERGOGLOVE_ASSISTANT_THRESHOLD="6"))
    assert r.returncode == 0, r.stderr
    s = Recording(out).session
    assert s is not None
    assert s["config"]["assistant"]["threshold"] == 5
    assert s["calibration"]["arm"] == "left"
    assert s["notes"]["settings"]["file"] == str(user / "config.toml")
    assert s["notes"]["settings"]["sources"]["assistant.threshold"] == "cli"


def test_monitor_uses_and_shows_the_variable(glove: SimGlove, tmp_path: Path) -> None:
    cfg = tmp_path / "lab.toml"
    cfg.write_text('[person]\narm = "left"\n')
    r = _run(["monitor", "-p", glove.port, "--frames", "1", "--interval", "0.5",
              "--width", "100"],
             _env(tmp_path, ERGOGLOVE_ASSISTANT_THRESHOLD="7", ERGOGLOVE_CONFIG=str(cfg)))
    assert r.returncode == 0, r.stderr
    assert "threshold 7," in r.stdout and "arm left" in r.stdout


def test_stream_and_identify_take_the_port_from_the_variable(glove: SimGlove,
                                                             tmp_path: Path) -> None:
    env = _env(tmp_path, ERGOGLOVE_GLOVE_PORT=glove.port)
    r = _run(["stream", "-n", "20", "-q"], env)
    assert r.returncode == 0, r.stderr
    assert "received 20 samples" in r.stderr
    r = _run(["identify"], env)
    assert r.returncode == 0, r.stderr
    assert "glove-sim" in r.stdout


def _one_target(tmp_path: Path) -> Path:
    """A task file of the paper's first target alone (answered from the default
    threshold 2): the shortest study."""
    from ergoglove.sim.study import paper_tasks

    paper = paper_tasks()
    t = paper.task("1")
    task = tmp_path / "one.json"
    task.write_text(json.dumps({"name": "one", "box_size": list(paper.box_size), "tasks": [
        {"name": t.name, "point": list(t.point), "normal": list(t.normal), "tool": t.tool}]}))
    return task


def test_a_bad_variable_is_one_line_for_every_command(glove: SimGlove, tmp_path: Path) -> None:
    env = _env(tmp_path, ERGOGLOVE_ASSISTANT_THRESHOLD="99")
    commands = (["config"], ["stream", "-p", glove.port, "-n", "1"],
                ["monitor", "-p", glove.port, "--frames", "1"],
                ["record", "-p", glove.port, "-o", str(tmp_path / "x.mcap"), "-d", "1"],
                ["calibrate", "-p", glove.port, "--person", "p", "--skeleton", "sim"],
                ["demo", "--headless", "--duration", "6", "--out", str(tmp_path / "d")],
                ["experiment", "--participants", "1", "--trials", "1", "--hold", "0.5",
                 "--task", str(_one_target(tmp_path)), "--out", str(tmp_path / "e")])
    # Side by side (each is mostly interpreter start-up): none may get as far as the port.
    procs = [subprocess.Popen(CLI + args, env=env, stdin=subprocess.DEVNULL,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for args in commands]
    for args, p in zip(commands, procs, strict=True):
        _, err = p.communicate(timeout=60)
        assert p.returncode == 1, (args, err)
        assert "ERGOGLOVE_ASSISTANT_THRESHOLD" in err, (args, err)
        assert err.strip().count("\n") == 0, (args, err)
    assert not (tmp_path / "x.mcap").exists()
    assert not (tmp_path / "d").exists() and not (tmp_path / "e").exists()


def test_experiment_uses_the_variable(tmp_path: Path) -> None:
    r = _run(["experiment", "--participants", "1", "--trials", "1", "--hold", "0.5",
              "--task", str(_one_target(tmp_path)), "--out", str(tmp_path / "x"),
              "--jobs", "1", "--quiet", "--json"],
             _env(tmp_path, ERGOGLOVE_ASSISTANT_THRESHOLD="7"), timeout=120)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["assistant"] == {"threshold": 7, "hysteresis_deg": 3.0}
    assert summary["config"]["settings"] == [["assistant.threshold", 7]]
    # what was used: from 7 nothing at target 1 is answered
    assert summary["responses"]["robot_assisted"]["total"] == 0
    assert summary["robot_assisted"]["1"] is not None
