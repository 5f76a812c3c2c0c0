"""The glove port from the configuration, and a simulated glove that never outlives the
process that started it."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from ergoglove.cli.sim_glove import SimGlove

CLI = [sys.executable, "-m", "ergoglove.cli"]


def test_identify_takes_the_port_from_the_config_file(tmp_path: Path) -> None:
    glove = SimGlove(link=tmp_path / "glove")
    try:
        cfg = tmp_path / "config.toml"
        cfg.write_text(f'[glove]\nport = "{glove.port}"\n')
        env = dict(os.environ, ERGOGLOVE_CONFIG=str(cfg))
        r = subprocess.run(CLI + ["identify"], env=env, capture_output=True, text=True,
                           timeout=30)
        assert r.returncode == 0, r.stderr
        assert "glove-sim" in r.stdout
    finally:
        glove.stop()


def test_no_port_anywhere_is_one_clear_line(tmp_path: Path) -> None:
    env = dict(os.environ, ERGOGLOVE_CONFIG=str(tmp_path / "none.toml"))
    (tmp_path / "none.toml").write_text("")
    r = subprocess.run(CLI + ["identify"], env=env, capture_output=True, text=True, timeout=30)
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0 and "--port PORT" in r.stderr


def test_glove_sim_exits_when_its_launcher_is_killed(tmp_path: Path) -> None:
    pidfile = tmp_path / "pid"
    launcher = textwrap.dedent(f"""
        import os, sys
        from ergoglove.cli.sim_glove import SimGlove
        g = SimGlove()
        open({str(pidfile)!r}, "w").write(str(g.proc.pid))
        os.kill(os.getpid(), 9)  # as if the demo were killed outright
    """)
    subprocess.run([sys.executable, "-c", launcher], timeout=30)
    pid = int(pidfile.read_text())
    deadline = time.monotonic() + 3
    alive = True
    while alive and time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
            time.sleep(0.05)
        except ProcessLookupError:
            alive = False
    if alive:
        os.kill(pid, 9)
    assert not alive, "glove-sim outlived its launcher"


def test_flash_refuses_a_negative_boot_wait_before_flashing() -> None:
    r = subprocess.run(CLI + ["flash", "--board", "stm32f405", "--port", "/dev/null",
                              "--boot-wait", "-1", "--dry-run"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "--boot-wait" in r.stderr and "Traceback" not in r.stderr
