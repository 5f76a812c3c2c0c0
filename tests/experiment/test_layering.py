"""The house reads one way: the lower floors (the simulated world, ergonomics, the robot,
recording) never import the sessions built on them (experiment, demo, loop) or the CLI."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "host" / "ergoglove"
LOWER = ("sim", "ergonomics", "robot", "recording")
UPPER = ("experiment", "demo", "loop", "cli")


def _imports(path: Path) -> list[str]:
    """Every module ``path`` imports, as a dotted name inside ``ergoglove`` (or outside)."""
    rel = path.relative_to(PKG).with_suffix("").parts
    package = list(rel[:-1]) if rel[-1] != "__init__" else list(rel[:-1])
    out: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [a.name.removeprefix("ergoglove.") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                mod = ".".join([*base, *(node.module.split(".") if node.module else [])])
                names = [mod] if node.module else [f"{'.'.join(base)}.{a.name}".lstrip(".")
                                                     for a in node.names]
                out += names
            elif node.module:
                out.append(node.module.removeprefix("ergoglove."))
    return out


def _upper(name: str) -> bool:
    return name.split(".")[0] in UPPER


@pytest.mark.parametrize("floor", LOWER)
def test_lower_floors_do_not_import_the_sessions_or_the_cli(floor: str) -> None:
    bad = [f"{p.relative_to(PKG)} imports {m}" for p in sorted((PKG / floor).rglob("*.py"))
           for m in _imports(p) if _upper(m)]
    assert not bad, "\n".join(bad)


def test_the_checker_sees_relative_and_absolute_imports(tmp_path: Path) -> None:
    probe = PKG / "sim" / "study.py"
    names = _imports(probe)
    assert "robot.baxter_robot" in names and "sim.worker" in names
    assert _upper("cli.sim_glove") and _upper("experiment") and not _upper("sim.glove_sim")
