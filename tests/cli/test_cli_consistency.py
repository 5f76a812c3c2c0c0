"""A CLI that behaves like its neighbours: one name per concept (old spellings kept as
deprecated aliases), --json is machine-readable stdout, the README's examples run."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

from ergoglove.cli.sim_glove import find_sim_binary

CLI = [sys.executable, "-m", "ergoglove.cli"]


def _start_sim(args: list[str]) -> tuple[subprocess.Popen[str], str]:
    p = subprocess.Popen(CLI + ["sim-glove", "--pty", *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    assert p.stdout is not None
    port = p.stdout.readline().strip()
    assert port, p.stderr.read() if p.stderr else ""
    return p, port


def _stop(p: subprocess.Popen[str]) -> str:
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=20)
    return err


def test_sim_glove_slcan_as_the_readme_shows_with_the_node_spelled_as_stream_does() -> None:
    p, port = _start_sim(["--slcan", "--node", "3"])
    try:
        r = subprocess.run(CLI + ["stream", "--can", f"slcan:{port}", "--node", "3", "-n",
                                  "5", "-q"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert "received 5 samples" in r.stderr
    finally:
        _stop(p)


def test_old_spellings_work_and_say_the_new_one() -> None:
    p, port = _start_sim(["--binary", str(find_sim_binary()), "--node-id", "2"])
    err = _stop(p)
    assert port.startswith("/dev/")
    assert "--binary is deprecated, use --glove-sim" in err
    assert "--node-id is deprecated, use --node" in err


def test_experiment_json_is_stdout_alone_and_figure_9_is_plots(tmp_path: Path) -> None:
    js = tmp_path / "summary.json"
    r = subprocess.run(CLI + ["experiment", "--participants", "1", "--trials", "1",
                              "--hold", "1", "--jobs", "1", "--quiet", "--json",
                              "--summary-out", str(js), "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)  # nothing else on stdout
    assert "human_only" in summary and "robot_assisted" in summary
    assert "plot:" in r.stderr
    # one Figure 9: `plot` of the same summary draws the very same image
    r = subprocess.run(CLI + ["plot", str(js), "-o", str(tmp_path / "p"), "-q"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "p" / "targets.png").read_bytes() == \
        (tmp_path / "figure9.png").read_bytes()


def test_offsets_help_keeps_its_table_and_outputs_are_not_overwritten(tmp_path: Path
                                                                      ) -> None:
    r = subprocess.run(CLI + ["offsets", "--help"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0
    lines = r.stdout.splitlines()
    assert any(ln.startswith("read  --port P") for ln in lines)
    assert any(ln.startswith("save  --port P") for ln in lines)
    keep = tmp_path / "offsets.json"
    keep.write_text("{}")
    r = subprocess.run(CLI + ["offsets", "read", "--port", "loop://", "--out", str(keep)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "--force" in r.stderr and keep.read_text() == "{}"
