"""``ergoglove plot`` and ``ergoglove report`` through the real command line: PNGs of the
stated size, an HTML page naming its figures and key numbers, clean errors."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest
from matplotlib import image

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_cli  # noqa: E402

from ergoglove.report import load_recording  # noqa: E402
from ergoglove.report.figures import SIZES  # noqa: E402

EXPERIMENT = {
    "human_only": {"1": 2.8, "2": 1.1, "3": 3.0, "4": 1.2, "5": 2.6, "6": 1.05},
    "robot_assisted": {"1": {"mean": 1.1, "std": 0.1}, "2": 1.0, "3": 1.2, "4": 1.05,
                       "5": 1.15, "6": 1.0},
    "participants": 5, "trials": 3,
}


def _size(path: Path) -> tuple[int, int]:
    img = image.imread(path)
    return img.shape[1], img.shape[0]


def test_plot_recording_writes_pngs_of_the_stated_size(synthetic_recording: Path,
                                                       tmp_path: Path) -> None:
    out = tmp_path / "figs"
    p = rec_cli.run("plot", str(synthetic_recording), "--out", str(out))
    assert p.returncode == 0, p.stderr
    for name in ("grand_score", "rula_timeline", "action_levels"):
        f = out / f"{name}.png"
        assert _size(f) == SIZES[name]
        w, h = SIZES[name]
        assert f"{f} ({w}x{h} px)" in p.stdout


def test_plot_experiment_draws_the_per_target_bars(tmp_path: Path) -> None:
    src = tmp_path / "exp.json"
    src.write_text(json.dumps(EXPERIMENT))
    p = rec_cli.run("plot", str(src), "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert _size(tmp_path / "targets.png") == SIZES["targets"]


def test_report_names_figures_and_key_numbers(synthetic_recording: Path,
                                              tmp_path: Path) -> None:
    out = tmp_path / "r.html"
    p = rec_cli.run("report", str(synthetic_recording), "--out", str(out))
    assert p.returncode == 0, p.stderr
    page = out.read_text()
    d = load_recording(synthetic_recording)
    for name in ("grand_score", "rula_timeline", "action_levels"):
        assert f'id="{name}"' in page and f"{name}.png" in page
    assert len(re.findall(r'src="data:image/png;base64,', page)) == 3
    assert f"{d.duration_s:.1f} s" in page
    assert f"<th>glove samples</th><td class=n>{d.samples}</td>" in page
    assert f"<th>gaps (missing samples)</th><td class=n>{d.gaps}</td>" in page
    assert d.gaps == 2
    assert f"<th>decisions</th><td class=n>{len(d.decisions.t)}</td>" in page
    assert f"{d.score_stats()['mean']:.2f}" in page
    for cause, n in d.decisions_per_cause().items():
        label = cause.lower().replace("_", " ")
        assert f"<th>{label}</th><td class=n>{n}</td>" in page
    for level in ("level 1 acceptable", "level 2 investigate", "not scored"):
        assert level in page
    # the action-level times add up to the session
    assert sum(d.time_per_level().values()) == pytest.approx(d.duration_s, abs=0.3)
    assert sum(d.time_per_grand_level().values()) == pytest.approx(d.duration_s, abs=0.3)


def test_report_of_an_experiment(tmp_path: Path) -> None:
    src = tmp_path / "exp.json"
    src.write_text(json.dumps(EXPERIMENT))
    out = tmp_path / "e.html"
    assert rec_cli.run("report", str(src), "--out", str(out)).returncode == 0
    page = out.read_text()
    assert 'id="targets"' in page and "targets.png" in page
    assert "<th>target 3</th><td class=n>3.00</td><td class=n>1.20</td>" in page
    assert "participants" in page


def test_report_of_an_interrupted_recording_says_so(short_recording: Path,
                                                     tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = short_recording.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    out = tmp_path / "cut.html"
    p = rec_cli.run("report", str(cut), "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "The recording is incomplete" in out.read_text()


@pytest.mark.parametrize("content,args", [
    (None, ["plot", "{tmp}/missing.mcap", "--out", "{tmp}/o"]),
    (b"garbage", ["plot", "{tmp}/in", "--out", "{tmp}/o"]),
    (b'{"human_only": {}}', ["report", "{tmp}/in", "--out", "{tmp}/r.html"]),
    (b'{"human_only": {"1": "x"}, "robot_assisted": {"1": 1}}',
     ["plot", "{tmp}/in", "--out", "{tmp}/o"]),
    (b"\x89MCAP0\r\n\x01\x02", ["report", "{tmp}/in", "--out", "{tmp}/r.html"]),
    (b"{}", ["report", "{tmp}/in", "--out", "{tmp}/no/such/dir/r.html"]),
])
def test_bad_inputs_are_one_line(tmp_path: Path, content: bytes | None,
                                 args: list[str]) -> None:
    if content is not None:
        (tmp_path / "in").write_bytes(content)
    p = rec_cli.run(*[a.format(tmp=tmp_path) for a in args])
    rec_cli.assert_clean_error(p, 1)
