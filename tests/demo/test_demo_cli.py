"""`ergoglove demo` through the real command line: a short headless run with glove-sim,
its files (MCAP read back with the mcap library, PNG sizes, the HTML's figures), exact
replay of its recording, and one-line errors."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from ergoglove.demo import DEFAULT_TARGETS

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "build" / "glove-sim"
pytestmark = pytest.mark.skipif(not SIM.exists() and os.environ.get("CI") != "true",
                                reason="build/glove-sim missing: run `make glove-sim`")


def cli(*args: str, timeout: float = 120.0, env: dict[str, str] | None = None
        ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ergoglove.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, env=env)


TARGETS = DEFAULT_TARGETS[:3]  # what --duration 18 fits (6 s each)

# Settings the demo must load as every command does (tests/cli/test_settings_everywhere.py
# has the rest): the paper's threshold given as a variable, and a robot timeout far above
# any response, so the demo behaves as with the defaults while the recording shows both.
SETTINGS = {"ERGOGLOVE_ASSISTANT_THRESHOLD": "2", "ERGOGLOVE_ASSISTANT_EXECUTION_TIMEOUT_S": "120"}


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess[str],
                                                                 Path]:
    out = tmp_path_factory.mktemp("demo")
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOGLOVE_")}
    env["XDG_CONFIG_HOME"] = str(out / "xdg")  # no per-user file of the machine's
    env.update(SETTINGS)
    # The default targets' first three, 6 s each, after the ~9 s calibration: ~30 s of
    # wall time (the demo is paced to the wall clock: glove-sim streams in real time).
    return cli("demo", "--headless", "--duration", "18", "--out", str(out), env=env), out


def test_demo_uses_writes_and_reports_the_settings(
        demo_run: tuple[subprocess.CompletedProcess[str], Path]) -> None:
    from ergoglove.recording.reader import Recording

    _, out = demo_run
    s = Recording(out / "ergoglove-demo.mcap").session
    assert s is not None
    # what the pipeline ran with
    assert s["config"]["assistant"]["threshold"] == 2
    assert s["config"]["assistant"]["execution_timeout_s"] == 120
    rec = s["notes"]["settings"]
    assert rec["values"] == {"assistant.threshold": 2, "assistant.execution_timeout_s": 120}
    assert rec["sources"] == {k: f"env {v}" for k, v in (
        ("assistant.threshold", "ERGOGLOVE_ASSISTANT_THRESHOLD"),
        ("assistant.execution_timeout_s", "ERGOGLOVE_ASSISTANT_EXECUTION_TIMEOUT_S"))}
    # the report's settings section shows what the recording holds
    html = (out / "ergoglove-demo-report.html").read_text()
    section = html[html.index('<section id="settings">'):]
    section = section[:section.index("</section>")]
    assert "2 (env ERGOGLOVE_ASSISTANT_THRESHOLD)" in section
    assert "120.0 (env ERGOGLOVE_ASSISTANT_EXECUTION_TIMEOUT_S)" in section
    assert "<th>assistant.execution_timeout_s</th><td class=n>120.0</td>" in section


def test_demo_runs_and_says_so(demo_run: tuple[subprocess.CompletedProcess[str], Path]) -> None:
    p, out = demo_run
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    assert "=== ergoglove demo: summary ===" in p.stdout
    assert "OK: samples flowed" in p.stdout
    assert "calibration reference: accepted" in p.stdout
    assert "decision 1: cause" in p.stdout  # the assistant acted, said as it happened
    s = json.loads((out / "ergoglove-demo-summary.json").read_text())
    assert s["ok"] and s["samples"] > 1000 and s["decoder_errors"] == 0 and s["gaps"] == 0
    assert [t["target"] for t in s["targets"]] == list(TARGETS)
    assert sum(s["decisions_by_cause"].values()) >= 1
    for name in ("recording", "rula_timeline", "action_levels", "report", "summary"):
        assert Path(s["files"][name]).is_file()
        assert s["files"][name] in p.stdout  # every path printed
    # both arms scored (the default): the glove's right arm the working one throughout,
    # the left (hanging, camera only) scored beside it
    assert set(s["both_arms"]) == {"left", "right"} and "both arms (mean" in p.stdout
    assert s["working_arm_s"]["right"] > 5 * s["working_arm_s"]["left"]
    assert all(b["a_mean"] is not None for b in s["both_arms"].values())


def test_demo_answers_four_different_causes(
        demo_run: tuple[subprocess.CompletedProcess[str], Path]) -> None:
    """The default targets provoke causes the paper's face never does (the wrist's, the
    side's): the robot carries out responses to four different causes at least."""
    p, out = demo_run
    s = json.loads((out / "ergoglove-demo-summary.json").read_text())
    answered = {d["cause"] for t in s["targets"] for d in t["decisions"]
                if d["accepted"] and d["outcome"] == "done"}
    assert len(answered) >= 4, s["targets"]
    assert s["causes_answered"] == sorted(answered)
    assert f"({len(answered)} of 6)" in p.stdout


def test_demo_recording_reads_back_with_mcap(
        demo_run: tuple[subprocess.CompletedProcess[str], Path]) -> None:
    from mcap.reader import make_reader

    _, out = demo_run
    with open(out / "ergoglove-demo.mcap", "rb") as f:
        r = make_reader(f)
        topics: dict[str, int] = {}
        for _schema, channel, _msg in r.iter_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    for t in ("/glove/raw", "/glove/samples", "/skeleton", "/rula", "/assistant/decisions",
              "/robot/commands"):
        assert topics.get(t, 0) > 0, topics


def test_demo_recording_replays_exactly(
        demo_run: tuple[subprocess.CompletedProcess[str], Path]) -> None:
    _, out = demo_run
    p = cli("replay", "--quiet", str(out / "ergoglove-demo.mcap"), "--json", timeout=60)
    assert p.returncode == 0, p.stderr[-2000:]
    assert '"/assistant/decisions"' in p.stdout


def test_demo_figures_and_report(demo_run: tuple[subprocess.CompletedProcess[str], Path]
                                 ) -> None:
    from ergoglove.report import SIZES

    _, out = demo_run
    for name in ("rula_timeline", "action_levels"):
        head = (out / f"{name}.png").read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n"
        assert struct.unpack(">II", head[16:24]) == SIZES[name]
    html = (out / "ergoglove-demo-report.html").read_text()
    assert 'id="rula_timeline"' in html and 'id="action_levels"' in html


def test_demo_recording_names_its_glove_and_targets(
        demo_run: tuple[subprocess.CompletedProcess[str], Path], tmp_path: Path) -> None:
    """The glove identified itself during calibration, before the recording: the session
    info carries it; the target slots are recorded, so a plain `ergoglove report` of the
    file has the glove's firmware and the per-target table."""
    from ergoglove.recording import Recording

    _, out = demo_run
    rec = Recording(out / "ergoglove-demo.mcap")
    ident = (rec.session or {}).get("identify")
    assert ident and ident["firmware"] and ident["board"], rec.session
    page = tmp_path / "r.html"
    p = cli("report", "--quiet", str(out / "ergoglove-demo.mcap"), "--out", str(page))
    assert p.returncode == 0, p.stderr[-2000:]
    html = page.read_text()
    assert f"<th>firmware</th><td class=n>{ident['firmware']}</td>" in html
    targets = html[html.index('id="targets"'):html.index('id="decisions"')]
    for name in TARGETS:
        assert f"<tr><td>{name}</td>" in targets, targets


@pytest.mark.parametrize(("args", "needle"), [
    (["--duration", "2"], "--duration must be at least"),
    (["--targets", "1,9"], "--targets: 9"),
    (["--glove-sim", "/nonexistent/glove-sim"], "not found"),
    (["--seed", "-1"], "--seed must be >= 0"),
])
def test_demo_errors_are_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    p = cli("demo", "--headless", "--out", str(tmp_path), *args, timeout=30)
    assert p.returncode == 1
    assert needle in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "Traceback" not in p.stderr


def test_demo_out_must_be_a_directory(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    p = cli("demo", "--headless", "--out", str(f), timeout=30)
    assert p.returncode == 1 and "is not a directory" in p.stderr


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_demo_interrupted_cleans_up(tmp_path: Path, sig: str) -> None:
    """Ctrl-C / SIGTERM mid-session (here: during the calibration, before the recording
    starts): exit 128 + the signal (130, 143, as a shell expects), glove-sim gone, the
    summary written."""
    import selectors
    import signal
    import time

    p = subprocess.Popen([sys.executable, "-m", "ergoglove.cli", "demo", "--headless",
                          "--out", str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    # the signal comes once the headless progress says the calibration runs (its first
    # line a second after glove-sim is up), not after a guessed time
    seen: list[str] = []
    with selectors.DefaultSelector() as sel:
        assert p.stdout is not None
        sel.register(p.stdout, selectors.EVENT_READ)
        give_up = time.monotonic() + 60
        while not any("] calibration: " in ln for ln in seen) and p.poll() is None:
            if not sel.select(timeout=max(0.0, give_up - time.monotonic())):
                break
            seen.append(p.stdout.readline())
    assert any("] calibration: " in ln for ln in seen), "".join(seen)
    children = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True,
                              text=True).stdout.split()
    assert children, "glove-sim should be running under the demo"
    p.send_signal(getattr(signal, sig))
    out, err = p.communicate(timeout=20)
    out = "".join(seen) + out
    assert p.returncode == 128 + int(getattr(signal, sig)), (out[-2000:], err[-2000:])
    assert "interrupted" in out
    for pid in children:
        assert not Path(f"/proc/{pid}").exists() or \
            "zombie" in Path(f"/proc/{pid}/status").read_text().lower()
    assert (tmp_path / "ergoglove-demo-summary.json").is_file()
