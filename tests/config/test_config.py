"""Configuration: defaults valid and equal to the other layers' defaults; every key's wrong
type, range and misspelling reported naming the file and key; file and override
precedence; the ``ergoglove config`` command's output loads back to the same config."""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ergoglove import config as cfgmod
from ergoglove.config import (
    KEYS,
    Choice,
    Config,
    ConfigError,
    Flag,
    Matrix4,
    Num,
    Text,
    Vec,
    default_path,
    defaults,
    describe,
    load,
    to_toml,
)

ROOT = Path(__file__).resolve().parents[2]


def toml_for(key: str, value_text: str) -> str:
    table, _, name = key.rpartition(".")
    return f"[{table}]\n{name} = {value_text}\n"


def write(tmp_path: Path, text: str, name: str = "config.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def no_env(tmp_path: Path) -> dict[str, str]:
    return {"HOME": str(tmp_path / "home")}


# ----------------------------------------------------------------------------- defaults


def test_defaults_are_valid_and_match_the_layers(tmp_path: Path) -> None:
    from ergoglove.assistant import AssistantConfig
    from ergoglove.ergonomics.scoring import ScoringConfig
    from ergoglove.robot.interface import DEFAULT_T_BASE_BODY
    from ergoglove.robot.safety import SafetyConfig

    c = load(env=no_env(tmp_path))
    assert c == defaults() == Config() and c.file is None
    assert all(c.source_of(k) == "default" for k in cfgmod.all_keys())
    assert c.assistant_config() == AssistantConfig()
    assert c.scoring_config() == ScoringConfig()
    s, ref = c.safety_config(), SafetyConfig()
    for f in ("max_translation_m", "implausible_translation_m", "max_linear_speed_mps",
              "joint_speed_ratio", "max_data_age_s", "max_future_s", "workspace_min",
              "workspace_max"):
        assert getattr(s, f) == getattr(ref, f), f
    for f in ("max_rotation_rad", "implausible_rotation_rad", "max_angular_speed_radps"):
        assert getattr(s, f) == pytest.approx(getattr(ref, f), rel=1e-15), f
    np.testing.assert_allclose(c.human_to_robot(), DEFAULT_T_BASE_BODY, atol=1e-15)
    assert c.can_url() is None


def test_config_imports_only_the_standard_library() -> None:
    out = subprocess.run([sys.executable, "-c", "import sys, ergoglove.config as c; "
                          "c.load(env={'HOME': '/nonexistent'}); "
                          "print(sorted(m for m in ('numpy', 'ergoglove.robot', "
                          "'ergoglove.assistant', 'ergoglove.ergonomics') if m in sys.modules))"],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ----------------------------------------------------------------------------- bad values


def bad_values(kind: Any) -> list[tuple[str, str]]:
    """(TOML value text, expected message part) that ``kind`` must refuse."""
    if isinstance(kind, Num):
        out = [('"x"', "expected an integer" if kind.integer else "expected a number"),
               ("true", "expected an integer" if kind.integer else "expected a number")]
        if kind.integer:
            out.append(("2.5", "expected an integer"))
        else:
            out += [("nan", "finite"), ("inf", "finite"), ("-inf", "finite")]
        if math.isfinite(kind.hi):
            out.append((repr(kind.hi + 1), "must be"))
        if math.isfinite(kind.lo):
            out.append((repr(kind.lo - 1) if not kind.integer else str(int(kind.lo) - 1),
                        "must be"))
        if kind.lo_open:
            out.append((repr(float(kind.lo)), "must be >"))
        return out
    if isinstance(kind, Choice):
        return [("5", "expected a string"), ('"zzz"', "expected one of")]
    if isinstance(kind, Text):
        return [("5", "expected a string"), ("[]", "expected a string")]
    if isinstance(kind, Flag):
        return [('"yes"', "expected true or false"), ("1", "expected true or false")]
    if isinstance(kind, Vec):
        return [("[1.0, 2.0]", "expected 3 numbers, got 2"), ('"x"', "expected 3 numbers"),
                ('[0.0, "a", 0.0]', "expected a number"), ("[0.0, nan, 0.0]", "finite"),
                ("[0.0, 99.0, 0.0]", "each value must be")]
    if isinstance(kind, Matrix4):
        return [("[[1.0]]", "4 rows of 4"), ("5", "4 rows of 4"),
                ("[[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", "not orthonormal"),
                ("[[-1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", "reflection"),
                ("[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]", "last row"),
                ("[[1,0,0,nan],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", "finite")]
    raise AssertionError(kind)


CASES = [(k.key, text, msg) for k in KEYS for text, msg in bad_values(k.kind)]


@pytest.mark.parametrize("key, text, message", CASES,
                         ids=[f"{k}={t[:20]}" for k, t, _ in CASES])
def test_every_bad_value_names_file_and_key(tmp_path: Path, key: str, text: str,
                                            message: str) -> None:
    path = write(tmp_path, toml_for(key, text))
    with pytest.raises(ConfigError) as ei:
        load(path, env=no_env(tmp_path))
    assert str(ei.value).startswith(f"{path}: {key}: "), str(ei.value)
    assert message in str(ei.value)
    assert "\n" not in str(ei.value)


@pytest.mark.parametrize("key", [k.key for k in KEYS])
def test_every_misspelt_key_is_unknown_with_a_suggestion(tmp_path: Path, key: str) -> None:
    table, _, name = key.rpartition(".")
    path = write(tmp_path, toml_for(f"{table}.{name}x", "1"))
    with pytest.raises(ConfigError, match=rf"^{path}: {table}\.{name}x: unknown key "
                                          rf"\(did you mean '{name}'\?\)$"):
        load(path, env=no_env(tmp_path))


@pytest.mark.parametrize("text, message", [
    ("[persn]\nheight_m = 1.8\n", "persn: unknown section (did you mean 'person'?)"),
    ("[person]\nhandedness = \"left\"\n", "person.handedness: unknown key (did you mean 'arm'?)"),
    ("person = 5\n", "person: expected a table, got 5"),
    ("[robot]\nhuman_to_robot = [1, 2]\n", "robot.human_to_robot: expected a table"),
    ("[robot]\nworkspace_min = [1.0, 0.0, 0.0]\nworkspace_max = [0.5, 1.0, 1.0]\n",
     "robot.workspace_min: must be below robot.workspace_max on every axis (x"),
    ("[robot]\nmax_translation_m = 0.9\nimplausible_translation_m = 0.5\n",
     "robot.max_translation_m: must not exceed"),
    ("[robot]\nmax_rotation_deg = 90.0\nimplausible_rotation_deg = 60.0\n",
     "robot.max_rotation_deg: must not exceed"),
    ("[assistant.window]\nelbow_min_deg = 120.0\n", "assistant.window.elbow_min_deg: must be "
     "below"),
    ("[scoring]\nwrist_neutral_band_deg = 15.0\n", "wrist_neutral_band_deg: must stay below"),
    ("[robot.human_to_robot]\nyaw_deg = 0.0\n"
     "matrix = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n", "give either matrix or"),
    ("[person\n", "not valid TOML"),
    ("[skeleton]\nhandedness = \"swp\"\n", "(did you mean 'swap'?)"),
])
def test_structural_and_cross_key_errors(tmp_path: Path, text: str, message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as ei:
        load(path, env=no_env(tmp_path))
    assert str(ei.value).startswith(f"{path}: ") and message in str(ei.value), str(ei.value)


def test_not_utf8_and_missing_files(tmp_path: Path) -> None:
    bad = tmp_path / "b.toml"
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load(bad, env=no_env(tmp_path))
    with pytest.raises(ConfigError, match=r"no such configuration file \(from --config\)"):
        load(tmp_path / "none.toml", env=no_env(tmp_path))
    with pytest.raises(ConfigError, match="from ERGOGLOVE_CONFIG"):
        load(env={**no_env(tmp_path), "ERGOGLOVE_CONFIG": str(tmp_path / "none.toml")})


# ----------------------------------------------------------------------------- precedence


def test_file_precedence(tmp_path: Path) -> None:
    home = tmp_path / "home"
    user = home / ".config" / "ergoglove" / "config.toml"
    user.parent.mkdir(parents=True)
    user.write_text("[person]\nheight_m = 1.6\n")
    env = {"HOME": str(home)}
    assert default_path(env) == user
    assert load(env=env).person.height_m == 1.6 and load(env=env).file == user
    xdg = tmp_path / "xdg" / "ergoglove" / "config.toml"
    xdg.parent.mkdir(parents=True)
    xdg.write_text("[person]\nheight_m = 1.7\n")
    env["XDG_CONFIG_HOME"] = str(tmp_path / "xdg")
    assert load(env=env).person.height_m == 1.7
    # A relative XDG_CONFIG_HOME is not valid per the spec: back to ~/.config.
    assert load(env={**env, "XDG_CONFIG_HOME": "rel"}).person.height_m == 1.6
    env["ERGOGLOVE_CONFIG"] = str(write(tmp_path, "[person]\nheight_m = 1.8\n", "e.toml"))
    assert load(env=env).person.height_m == 1.8
    explicit = write(tmp_path, "[person]\nheight_m = 1.9\n", "x.toml")
    c = load(explicit, env=env)
    assert c.person.height_m == 1.9 and c.file == explicit
    assert c.source_of("person.height_m") == "file"


def test_env_and_cli_overrides(tmp_path: Path) -> None:
    path = write(tmp_path, '[glove]\nport = "/dev/ttyUSB0"\nbaudrate = 115200\n')
    env = {**no_env(tmp_path), "ERGOGLOVE_GLOVE_PORT": "/dev/ttyACM0",
           "ERGOGLOVE_ROBOT_WORKSPACE_MIN": "[0.2, -0.5, -0.4]",
           "ERGOGLOVE_ASSISTANT_WINDOW_ABDUCTION_DEG": "12",
           "ERGOGLOVE_SIM_SEED": "3"}  # another tool's variable: left alone
    c = load(path, env=env, overrides={"glove.baudrate": "460800", "person.arm": "left"})
    assert c.glove.port == "/dev/ttyACM0" and c.source_of("glove.port") == \
        "env ERGOGLOVE_GLOVE_PORT"
    assert c.glove.baudrate == 460800 and c.source_of("glove.baudrate") == "cli"
    assert c.robot.workspace_min == (0.2, -0.5, -0.4)
    assert c.assistant.window.abduction_deg == 12.0
    assert c.person.arm == "left" and c.source_of("person.height_m") == "default"
    text = describe(c)
    assert f"configuration file: {path}" in text and "glove.baudrate = 460800  (cli)" in text
    with pytest.raises(ConfigError, match="^ERGOGLOVE_GLOVE_RATE_HZ: glove.rate_hz: must be"):
        load(env={**no_env(tmp_path), "ERGOGLOVE_GLOVE_RATE_HZ": "500"})
    with pytest.raises(ConfigError, match="^command line: glove.prot: unknown key .*'port'"):
        load(env=no_env(tmp_path), overrides={"glove.prot": "x"})
    # A port named like a number stays a string.
    assert load(env=no_env(tmp_path), overrides={"glove.port": "1234"}).glove.port == "1234"


def test_relative_paths_are_relative_to_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, '[person]\ncalibration_file = "cal/p01.json"\n'
                           '[recording]\ndirectory = "rec"\n')
    c = load(path, env=no_env(tmp_path))
    assert c.person.calibration_file == str(tmp_path / "cal" / "p01.json")
    assert c.recording.directory == str(tmp_path / "rec")
    assert load(env=no_env(tmp_path)).recording.directory == ""


def test_matrix_transform_and_can_url(tmp_path: Path) -> None:
    m = "[[0,-1,0,1.5],[1,0,0,0.2],[0,0,1,0.4],[0,0,0,1]]"
    path = write(tmp_path, f"[robot.human_to_robot]\nmatrix = {m}\n"
                           '[can]\ninterface = "virtual"\nchannel = "bus0"\nnode = 3\n')
    c = load(path, env=no_env(tmp_path))
    np.testing.assert_array_equal(c.human_to_robot(), np.array(tomllib.loads(f"m={m}")["m"]))
    assert c.can_url() == "can://virtual/bus0?bitrate=1000000&node=3"
    again = write(tmp_path, to_toml(c), "again.toml")
    assert load(again, env=no_env(tmp_path)) == c


# ----------------------------------------------------------------------------- output


def test_to_toml_round_trips_a_changed_config(tmp_path: Path) -> None:
    path = write(tmp_path, '[person]\nheight_m = 1.62\narm = "left"\nsex = "female"\n'
                           '[glove]\nport = "C:\\\\ports\\\\\\"COM3\\""\n'
                           "[assistant]\nthreshold = 3\ntransient_s = 0.5\n"
                           "[robot.human_to_robot]\nposition_m = [1.0, 0.1, 0.45]\n")
    c = load(path, env=no_env(tmp_path))
    assert c.glove.port == 'C:\\ports\\"COM3"'
    for show in (False, True):
        text = to_toml(c, show_source=show, show_doc=show)
        back = write(tmp_path, text, f"b{show}.toml")
        assert load(back, env=no_env(tmp_path)) == c
    assert "height_m = 1.62  # file" in to_toml(c, show_source=True)


def run_config_cli(args: list[str], capsys: pytest.CaptureFixture[str],
                   monkeypatch: pytest.MonkeyPatch) -> tuple[int, str, str]:
    import ergoglove.cli as cli

    if "config" not in cli.SUBCOMMANDS:  # until the lead adds it to the list
        monkeypatch.setattr(cli, "SUBCOMMANDS", [*cli.SUBCOMMANDS, "config"])
    rc = cli.main(["config", *args])
    out, err = capsys.readouterr()
    return rc, out, err


def test_config_command_output_loads_back(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.delenv("XDG_CONFIG_HOME", raising=False)
    monkeypatch.delenv("ERGOGLOVE_CONFIG", raising=False)
    path = write(tmp_path, "[person]\nheight_m = 1.81\n[robot]\nmax_translation_m = 0.1\n")
    monkeypatch.setenv("ERGOGLOVE_GLOVE_RATE_HZ", "50")
    rc, out, err = run_config_cli(["--config", str(path), "--set", "can.node=9",
                                   "--show-source"], capsys, monkeypatch)
    assert rc == 0 and err == ""
    expected = load(path, overrides={"can.node": "9"})
    assert load(write(tmp_path, out, "out.toml"), use_env=False) == expected
    assert "rate_hz = 50  # env ERGOGLOVE_GLOVE_RATE_HZ" in out
    assert "node = 9  # cli" in out and f"# file: {path}" in out
    rc, out, _ = run_config_cli(["--default"], capsys, monkeypatch)
    assert rc == 0 and load(write(tmp_path, out, "d.toml"), use_env=False) == defaults()
    rc, out, _ = run_config_cli(["--summary", "--config", str(path)], capsys, monkeypatch)
    assert "person.height_m = 1.81  (file)" in out


@pytest.mark.parametrize("args, message", [
    (["--config", "/no/such.toml"], "/no/such.toml: no such configuration file"),
    (["--set", "glove"], "--set expects KEY=VALUE"),
    (["--set", "robot.workspace_min=[1, 2]"],
     "command line: robot.workspace_min: expected 3 numbers, got 2"),
])
def test_config_command_errors_are_one_line(args: list[str], message: str,
                                            capsys: pytest.CaptureFixture[str],
                                            monkeypatch: pytest.MonkeyPatch,
                                            tmp_path: Path) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    rc, out, err = run_config_cli(args, capsys, monkeypatch)
    assert rc == 1 and out == ""
    assert err.count("\n") == 1 and message in err and err.startswith("ergoglove: error: ")


def test_config_command_as_a_process(tmp_path: Path) -> None:
    import ergoglove.cli as cli

    if "config" not in cli.SUBCOMMANDS:
        pytest.skip("config is not yet in ergoglove.cli.SUBCOMMANDS")
    path = write(tmp_path, "[person]\nload_kg = 2.5\n")
    out = subprocess.run([sys.executable, "-m", "ergoglove.cli", "config", "--config",
                          str(path)], capture_output=True, text=True, cwd=ROOT, timeout=60,
                         env={"HOME": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert tomllib.loads(out.stdout)["person"]["load_kg"] == 2.5
