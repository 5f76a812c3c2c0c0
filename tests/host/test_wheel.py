"""The package as a user installs it: the wheel carries a built glove-sim, and the CLI
installed from it (no source tree beside it) finds and runs it.

The wheel test builds against the installed build dependencies (--no-build-isolation,
offline), compiles only glove-sim (``build.targets``) on both cores, installs with
--no-deps into a throwaway directory and runs it from there: about 4 s of CPU, 7-8 s
on the 2-core CI machine. It runs under CI=true (``make test``) and under
``make test-package`` (ERGOGLOVE_PACKAGE_TEST=1); elsewhere it skips, saying so."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FULL = bool(os.environ.get("ERGOGLOVE_PACKAGE_TEST")) or os.environ.get("CI") == "true"


def test_the_build_puts_glove_sim_in_the_package_and_gives_ranges() -> None:
    import tomllib
    pp = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert pp["build-system"]["build-backend"] == "scikit_build_core.build"
    skb = pp["tool"]["scikit-build"]
    assert skb["cmake"]["source-dir"] == "host" and skb["wheel"]["packages"] == ["host/ergoglove"]
    cmake = (ROOT / "host" / "CMakeLists.txt").read_text()
    assert "install(TARGETS glove-sim RUNTIME DESTINATION ergoglove/_bin)" in cmake
    from ergoglove.sim.glove_sim import PACKAGED
    assert PACKAGED.parts[-3:] == ("ergoglove", "_bin", "glove-sim")
    deps = pp["project"]["dependencies"] + pp["project"]["optional-dependencies"]["dev"]
    assert deps and not any("==" in d for d in deps), deps
    def norm(name: str) -> str:  # PEP 503: pip freeze may write scikit_build_core
        return re.sub(r"[-_.]+", "-", name).lower()
    pinned = {norm(ln.split("==")[0]) for ln in
              (ROOT / "host" / "constraints.txt").read_text().splitlines()
              if "==" in ln and not ln.startswith("#")}
    names = {norm(d.split(">")[0].split("<")[0].split("=")[0].split("[")[0].strip())
             for d in deps}
    assert names <= pinned, names - pinned  # CI's exact version of every dependency


@pytest.mark.skipif(not FULL, reason="builds the wheel (~8 s): runs under CI=true or "
                    "make test-package (the configuration is checked above)")
def test_wheel_carries_glove_sim_and_the_installed_cli_runs_it(tmp_path: Path) -> None:
    # --no-build-isolation: scikit-build-core comes from the dev extras, so this builds
    # offline; cmake is the system's.
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                        "--no-build-isolation", "-q", "-w", str(tmp_path / "dist"), str(ROOT)],
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "CMAKE_BUILD_PARALLEL_LEVEL": "2"})
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = (tmp_path / "dist").glob("ergoglove-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        assert "ergoglove/_bin/glove-sim" in names
        assert "ergoglove/cli/__init__.py" in names
        meta = z.read(next(n for n in names if n.endswith("METADATA"))).decode()
    # compatible ranges, not pins, for the user's environment
    requires = [ln for ln in meta.splitlines() if ln.startswith("Requires-Dist:")]
    assert requires and not any("==" in ln.split(";")[0] for ln in requires), requires
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q",
                        "--target", str(site), str(wheel)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    # From another directory, the installed copy alone, no ERGOGLOVE_GLOVE_SIM. -S: the
    # venv's editable install (a meta-path finder its .pth adds) would import the source
    # tree instead; the venv's site-packages stay on the path for the dependencies.
    import site as site_mod
    env = {k: v for k, v in os.environ.items() if not k.startswith("ERGOGLOVE_")}
    env["PYTHONPATH"] = os.pathsep.join([str(site), *site_mod.getsitepackages()])
    code = ("import ergoglove, ergoglove.cli.sim_glove as s; g = s.SimGlove(); "
            "print(ergoglove.__file__); print(s.find_sim_binary()); print(g.port); g.stop()")
    r = subprocess.run([sys.executable, "-S", "-c", code], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    package, binary, port = r.stdout.split()
    assert package == str(site / "ergoglove" / "__init__.py")
    assert binary == str(site / "ergoglove" / "_bin" / "glove-sim")
    assert port.startswith("/dev/")


def test_flash_finds_images_in_the_documented_places(tmp_path: Path) -> None:
    from ergoglove.cli.flash import image_candidates
    env = {"ERGOGLOVE_FIRMWARE_DIR": str(tmp_path / "fw"),
           "XDG_DATA_HOME": str(tmp_path / "data")}
    c = image_candidates("stm32f405", env)
    assert c[:2] == [tmp_path / "fw" / "stm32f405" / "ergoglove.bin",
                     tmp_path / "data" / "ergoglove" / "firmware" / "stm32f405" /
                     "ergoglove.bin"]
    img = tmp_path / "data" / "ergoglove" / "firmware" / "stm32f405" / "ergoglove.bin"
    img.parent.mkdir(parents=True)
    img.write_bytes(b"\0" * 16)
    r = subprocess.run([sys.executable, "-m", "ergoglove.cli", "flash", "--board",
                        "stm32f405", "--port", "/dev/null", "--dry-run"],
                       env={**os.environ, "XDG_DATA_HOME": str(tmp_path / "data")},
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert str(img) in r.stdout
