"""The session report in a real headless Chromium (its DevTools protocol): every section
is on the page and every figure loaded; and the grand score of a recording whose score
is known from the RULA worksheet by hand."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_cli  # noqa: E402
import rec_synth  # noqa: E402

from ergoglove.ergonomics.scoring import ScoringConfig  # noqa: E402
from ergoglove.pipeline import Pipeline, PipelineConfig  # noqa: E402
from ergoglove.recording import Recording, RecordingWriter, Session, SessionInfo  # noqa: E402
from ergoglove.report import load_recording  # noqa: E402
from ergoglove.report.browser import FLAGS, find_chromium  # noqa: E402
from ergoglove.report.html import SECTIONS, write_report  # noqa: E402

CHROMIUM = find_chromium()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and os.environ.get("CI") != "true",
    reason="no Chromium here (apt package 'chromium'); CI runs this")

# The worksheet by hand (McAtamney & Corlett 1993) for the posture below: upper arm
# hanging (1), elbow at 90 deg (lower arm 1), wrist flexed 25 deg (> 15: wrist 3), no
# twist (1) -> table A = 2; static muscle use +1 -> C = 3. Neck, trunk 1, legs supported
# (1) -> table B = 1; +1 muscle -> D = 2. Table C[3][2] = 3: grand score 3, action level 2.
KNOWN_STEPS = {"upper_arm": 1, "lower_arm": 1, "wrist": 3, "wrist_twist": 1, "posture_a": 2,
               "muscle_use": 1, "force_load": 0, "neck": 1, "trunk": 1, "legs": 1}
KNOWN_GRAND, KNOWN_LEVEL = 3, 2


@pytest.fixture(scope="module")
def known_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("known") / "known.mcap"
    cal, _ = rec_synth.calibration()
    cfg = PipelineConfig(scoring=ScoringConfig(muscle_static_or_repeated=True))
    info = SessionInfo(cal, cfg, calibration_source="synthetic", glove_port="synthetic",
                       skeleton_source="synthetic", clock_mono=1000.0, clock_wall=1.7e9)
    w = RecordingWriter(path, info)
    session = Session(Pipeline.from_config(cal, cfg), w, robot_done_after=0.7)
    saved = rec_synth.pose_at
    rec_synth.pose_at = lambda t: ({"elbow": 90.0}, {"flexion": 25.0})
    try:
        session.connect(999.9)
        for kind, t, x in rec_synth.events(5.0):
            if kind == "raw":
                session.raw(t, x)
            else:
                session.skeleton(x)
    finally:
        rec_synth.pose_at = saved
        w.close()
    return path


def test_report_holds_the_grand_score_known_by_hand(known_recording: Path,
                                                    tmp_path: Path) -> None:
    steps = [m.data["scores"] for m in Recording(known_recording).messages(["/rula"])
             if m.data["valid"]]
    assert len(steps) > 500
    # the recording is the posture the worksheet above was worked for (after the first
    # second, which the One Euro filter and the glove's settling take)
    settled = steps[len(steps) // 4:]
    for k, v in KNOWN_STEPS.items():
        assert np.mean([s[k] == v for s in settled]) > 0.98, k
    d = load_recording(known_recording)
    g = d.grand_stats()
    assert g["mode"] == KNOWN_GRAND
    out = write_report(d, tmp_path / "known.html")
    page = out.read_text()
    assert ("<th>RULA grand score, most of the time</th><td class=n>"
            f"{KNOWN_GRAND}</td>") in page
    level = re.search(rf"<th>level {KNOWN_LEVEL} investigate</th><td class=n>"
                      r"[\d.]+ s \((\d+) %\)</td>", page)
    assert level is not None and int(level.group(1)) >= 70
    # the arm/wrist score is reported on its own scale, not as the grand score
    assert f"<th>max arm/wrist score</th><td class=n>{KNOWN_STEPS['posture_a']}</td>" in page


class DevTools:
    """Headless Chromium on an ephemeral DevTools port, one page, Runtime.evaluate."""

    def __init__(self, url: str, profile: str) -> None:
        assert CHROMIUM is not None
        self.proc = subprocess.Popen(
            [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0",
             "--remote-debugging-address=127.0.0.1", "--window-size=1450,2000", url],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        port = None
        deadline = time.monotonic() + 60
        assert self.proc.stderr is not None
        while port is None and time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            if not line and self.proc.poll() is not None:
                raise RuntimeError("chromium exited")
            m = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
            if m:
                port = int(m.group(1))
        assert port is not None, "chromium did not open its DevTools port"
        pages: list[dict[str, Any]] = []
        while not pages and time.monotonic() < deadline:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
                pages = [p for p in json.load(r) if p.get("type") == "page"]
        from websockets.sync.client import connect
        self.ws = connect(pages[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=30,
                          legacy=True)
        self._id = 0

    def evaluate(self, expr: str) -> Any:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": "Runtime.evaluate",
                                 "params": {"expression": expr, "returnByValue": True,
                                            "awaitPromise": True}}))
        while True:
            msg = json.loads(self.ws.recv(timeout=30))
            if msg.get("id") == self._id:
                res = msg.get("result") or {}
                if "exceptionDetails" in res or "error" in msg:
                    raise AssertionError(f"{expr[:60]!r}: {res or msg}")
                return res["result"].get("value")

    def close(self) -> None:
        self.ws.close()
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def browser_page(known_recording: Path, tmp_path: Path) -> Iterator[DevTools]:
    out = write_report(load_recording(known_recording), tmp_path / "page.html",
                       targets=[("1", 1000.0, 1002.5), ("2", 1002.5, 1005.0)])
    with tempfile.TemporaryDirectory(prefix="ergoglove-test-chromium-") as prof:
        b = DevTools(out.as_uri(), prof)
        try:
            yield b
        finally:
            b.close()


@needs_chromium
def test_report_renders_in_chromium_with_every_section_and_image(
        browser_page: DevTools) -> None:
    b = browser_page
    deadline = time.monotonic() + 30
    # the page itself (not the about:blank before it), fully loaded
    while b.evaluate("location.protocol + document.readyState") != "file:complete":
        assert time.monotonic() < deadline, "the page did not finish loading"
        time.sleep(0.1)
    got = b.evaluate("""JSON.stringify({
        sections: Array.from(document.querySelectorAll('section')).map(s => s.id),
        headings: Array.from(document.querySelectorAll('section h2')).map(h => h.innerText),
        images: Array.from(document.images).map(i => ({id: i.closest('figure').id,
            complete: i.complete, w: i.naturalWidth, h: i.naturalHeight,
            attr_w: +i.getAttribute('width'), attr_h: +i.getAttribute('height')})),
        decisions: document.querySelectorAll('#decisions tr').length,
        targets: document.querySelectorAll('#targets tr').length,
        text: document.body.innerText})""")
    d = json.loads(got)
    # decode() rejects an image the browser cannot fully decode (a broken or cut PNG
    # still reports its size from the header)
    decoded = b.evaluate("Promise.all(Array.from(document.images).map("
                         "i => i.decode().then(() => true, () => false)))")
    assert decoded == [True] * len(d["images"])
    # ... and a cut PNG decodes to a partly transparent picture: every figure is opaque
    # down to its last row (matplotlib's white background)
    alpha = b.evaluate("""Array.from(document.images).map(i => {
        const c = document.createElement('canvas'); c.width = i.naturalWidth;
        c.height = i.naturalHeight; const g = c.getContext('2d'); g.drawImage(i, 0, 0);
        const px = g.getImageData(0, c.height - 2, c.width, 1).data;
        let min = 255; for (let k = 3; k < px.length; k += 4) min = Math.min(min, px[k]);
        return min; })""")
    assert alpha == [255] * len(d["images"])
    assert d["sections"] == list(SECTIONS)
    assert len(d["headings"]) == len(SECTIONS) and all(d["headings"])
    assert {i["id"] for i in d["images"]} == {"grand_score", "rula_timeline", "action_levels"}
    for img in d["images"]:  # decoded by the browser at the size the page states
        assert img["complete"] and (img["w"], img["h"]) == (img["attr_w"], img["attr_h"]), img
    assert d["targets"] == 3  # header + two target slots
    assert d["decisions"] >= 2  # header + at least one decision (the wrist is flexed)
    assert "RULA grand score, most of the time\t3" in d["text"]


@needs_chromium
def test_report_cli_prints_a_pdf(known_recording: Path, tmp_path: Path) -> None:
    pdf = tmp_path / "r.pdf"
    p = rec_cli.run("report", str(known_recording), "--out", str(tmp_path / "r.html"),
                    "--pdf", str(pdf))
    assert p.returncode == 0, p.stderr
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF-") and len(data) > 20_000
    assert f"{pdf}" in p.stdout


def test_both_arms_are_reported_each_with_its_grand_score(tmp_path: Path) -> None:
    """/rula steps of two arms (as a two-arm scorer writes them, with "arm"): the report
    gives each arm its own grand score and time per action level."""
    path = tmp_path / "two.mcap"
    # one /rula message per arm: no working arm (arm=None), each arm its own steps
    info = dataclasses.replace(rec_synth.session_info(), config=PipelineConfig(arm=None))
    w = RecordingWriter(path, info, foxglove=False)
    for i in range(400):  # 4 s at 100 Hz per arm: right at grand 5 (level 3), left at 2
        t = 1000.0 + i * 0.01
        for arm, grand, level, a in (("right", 5, 3, 4), ("left", 2, 1, 2)):
            w.write("/rula", t, {"t": t, "kind": "glove", "arm": arm, "valid": True,
                                 "arm_score": a, "problems": 0, "problem_names": [],
                                 "scores": {"final": grand, "action_level": level,
                                            "posture_a": a}, "status": "ok"})
    w.close()
    d = load_recording(path)
    assert d.scored_arms() == ["left", "right"]
    page = write_report(d, tmp_path / "two.html").read_text()
    arms = page[page.index('<section id="arms">'):page.index('<section id="targets">')]
    assert "2 arms scored: left, right." in arms
    right = re.search(r"<tr><td>right</td><td>(\d)</td><td>[\d.]+</td><td>(\d)</td>"
                      r"<td>([\d.]+) s</td><td>([\d.]+) s</td><td>([\d.]+) s</td>", arms)
    left = re.search(r"<tr><td>left</td><td>(\d)</td><td>[\d.]+</td><td>(\d)</td>"
                     r"<td>([\d.]+) s</td>", arms)
    assert right and left
    assert right.group(1) == right.group(2) == "5" and float(right.group(5)) > 3.5
    assert left.group(1) == left.group(2) == "2" and float(left.group(3)) > 3.5


def test_decision_row_has_the_robots_answer_and_latency(tmp_path: Path) -> None:
    """A decision, the robot's result (a clamp, then a refusal of the next) as
    MoveResult's JSON gives them: the rows say what the robot did and when."""
    path = tmp_path / "dec.mcap"
    w = RecordingWriter(path, rec_synth.session_info(), foxglove=False)
    for i, (ok, code, msg) in enumerate(((True, "translation_clamped", "|t| scaled"),
                                         (False, "stale", "frame 0.4 s old"))):
        t = 1001.0 + i
        w.write("/assistant/decisions", t, {
            "t": t, "id": i + 1, "arm": "right", "cause": "UPPER_ARM_CORONAL", "cause_id": 2,
            "response": {"translation_m": [-0.1, 0.0, -0.02], "rotation_axis": None,
                         "rotation_deg": None},
            "why": {"angles": {"alpha_c": 30.0}, "scores": {}, "arm_score": 3,
                    "threshold": 2, "persisted_s": 1.0, "active_causes": [], "text": ""}})
        w.write("/robot/commands", t + 0.012, {
            "t": t + 0.012, "kind": "result", "decision_id": i + 1, "simulated": False,
            "command": None, "result": {"accepted": ok, "issues": [
                {"code": code, "message": msg}]}})
    w.close()
    d = load_recording(path)
    page = write_report(d, tmp_path / "dec.html").read_text()
    dec = page[page.index('<section id="decisions">'):page.index('<section id="faults">')]
    assert "<td>accepted, |t| scaled</td><td>12 ms</td>" in dec
    assert "<td>refused, frame 0.4 s old</td><td>12 ms</td>" in dec
    assert "<td>move box -100 +0 -20 mm</td>" in dec and "alpha c 30.0" in dec
    faults = page[page.index('<section id="faults">'):page.index('<section id="settings">')]
    assert "robot refused decision 2: frame 0.4 s old" in faults
