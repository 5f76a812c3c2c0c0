"""A demo-like recording - the glove announced itself before the session began (so the
recorded bytes hold no IDENTIFY) and the session had target slots - reported by
``ergoglove report FILE`` with no other input: the page names the glove's firmware and
board from the session info, and has the per-target table from the recorded slots."""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402

from ergoglove.cli import main  # noqa: E402
from ergoglove.demo import DemoResult, TargetSummary, target_slots  # noqa: E402
from ergoglove.pipeline import Pipeline  # noqa: E402
from ergoglove.protocol import Ack, Cmd, Identify, SensorInfo, encode_message  # noqa: E402
from ergoglove.recording import Recording, RecordingWriter, Session  # noqa: E402
from ergoglove.recording.codec import identify_json  # noqa: E402
from ergoglove.report import load_recording  # noqa: E402

IDENT = Identify((3, 14, 15), 1, 100, 9,
                 (SensorInfo(0xA0, 0x0311, 0), SensorInfo(0xA0, 0x0311, 1)),
                 "ergoglove-f405-rev-c")
T0 = 1000.0


def _demo_like(path: Path, *, identify: bool = True, slots: bool = True,
               in_bytes: bool = False, duration: float = 6.0) -> Path:
    info = dataclasses.replace(rec_synth.session_info(T0),
                               identify=identify_json(IDENT) if identify else None)
    w = RecordingWriter(path, info, foxglove=False)
    session = Session(Pipeline.from_config(info.calibration, info.config), w,
                      robot_done_after=0.7)
    session.connect(T0 - 0.1)
    if in_bytes:  # as `ergoglove record` has it: the glove answers its IDENTIFY command
        # (after a delimiter: a receiver opened mid-stream drops bytes up to the first)
        session.raw(T0 - 0.05, b"\x00" + encode_message(Ack(1, Cmd.IDENTIFY, IDENT.body())))
    for kind, t, x in rec_synth.events(duration, t0=T0):
        if kind == "raw":
            session.raw(t, x)
        else:
            session.skeleton(x)
    res = DemoResult(targets=[TargetSummary("pocket", T0, T0 + 3.0),
                              TargetSummary("side", T0 + 3.0, T0 + 6.0),
                              TargetSummary("overhead", T0 + 6.0)])  # interrupted: no end
    w.close({"reason": "demo finished", "targets": target_slots(res) if slots else []})
    return path


@pytest.fixture(scope="module")
def demo_like(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _demo_like(tmp_path_factory.mktemp("demo-like") / "ergoglove-demo.mcap")


def test_demo_like_recording_has_no_identify_in_its_bytes(demo_like: Path) -> None:
    """The premise: the raw bytes alone would not name the glove."""
    from ergoglove.protocol import Receiver
    from ergoglove.recording.codec import raw_bytes

    rx = Receiver()
    msgs = [m for r in Recording(demo_like).messages(["/glove/raw"])
            for m in rx.feed(raw_bytes(r.data))]
    assert msgs and not any(isinstance(m, Identify) for m in msgs)


def test_report_cli_shows_firmware_and_per_target_table(demo_like: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    out = tmp_path / "r.html"
    assert main(["report", "--quiet", str(demo_like), "--out", str(out)]) == 0
    page = out.read_text()
    glove = page[page.index('id="glove"'):page.index('id="software"')]
    assert "<th>firmware</th><td class=n>3.14.15</td>" in glove, glove
    assert "<th>board</th><td class=n>ergoglove-f405-rev-c</td>" in glove
    targets = page[page.index('id="targets"'):page.index('id="decisions"')]
    rows = re.findall(r"<tr><td>(\w+)</td><td>([\d.]+)-([\d.]+) s</td>", targets)
    # the two slots that ended, on the session clock relative to the first data
    d = load_recording(demo_like)
    assert [r[0] for r in rows] == ["pocket", "side"], targets
    assert float(rows[0][2]) == pytest.approx(T0 + 3.0 - d.t0, abs=0.05)
    assert float(rows[1][1]) == pytest.approx(T0 + 3.0 - d.t0, abs=0.05)


def test_identify_falls_back_to_the_bytes_and_slots_are_optional(tmp_path: Path) -> None:
    """Without the session's IDENTIFY and slots (a plain ``record`` whose glove answered
    in the bytes, or none), the report says what it has and does not invent slots."""
    d = load_recording(_demo_like(tmp_path / "bytes.mcap", identify=False, slots=False,
                                  in_bytes=True, duration=2.0))
    assert d.identify == identify_json(IDENT) and d.targets == []
    d = load_recording(_demo_like(tmp_path / "none.mcap", identify=False, slots=False,
                                  duration=2.0))
    assert d.identify is None


@pytest.mark.parametrize("bad", [None, "x", [1], [{"name": "a", "start": 1.0}],
                                 [{"name": "a", "start": 2.0, "end": 1.0}],
                                 [{"name": 3, "start": 1.0, "end": 2.0}],
                                 [{"name": "a", "start": True, "end": 2.0}]])
def test_malformed_target_slots_are_left_out(bad: object) -> None:
    from ergoglove.report.data import _target_slots

    assert _target_slots({"targets": bad}) == []
    assert _target_slots({"targets": [{"name": "ok", "start": 1, "end": 2}]}) == \
        [("ok", 1.0, 2.0)]
