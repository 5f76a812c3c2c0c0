"""Camera-only scoring (issue 12, point 1): the skeleton's steps are scored whatever the
glove does, the wrist steps are unknown without fresh glove data and tables A/C become
a best..worst range; the assistant acts on causes 1-4 from the camera alone and on the
wrist causes only with fresh glove data; a glove that drops out and comes back needs no
restart."""

from __future__ import annotations

import numpy as np
import pytest
import synth

from ergoglove import rula
from ergoglove.assistant import Assistant, Cause, decide_recording
from ergoglove.ergonomics.scoring import (
    Problem,
    ReferenceStreamScorer,
    StreamScorer,
    score_recording,
)


@pytest.fixture(scope="module")
def calibrated():  # type: ignore[no-untyped-def]
    return synth.calibrate("right", seed=33)


def _skeleton_only(events):  # type: ignore[no-untyped-def]
    return [e for e in events if e[0] == "skeleton"]


def _pose(t: float):  # type: ignore[no-untyped-def]
    # Upper arm at 50 deg (step 1 = 3), elbow at 120 (step 2 = 2), head and trunk upright.
    return {"elbow": 120.0, "flexion": 50.0}, {"flexion": 30.0}


def _range(u: int, lo: int) -> tuple[int, int]:
    vals = [rula.table_a(u, lo, w, t) for w in range(1, 5) for t in (1, 2)]
    return min(vals), max(vals)


def test_skeleton_alone_scores_every_camera_step(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    ev = _skeleton_only(synth.worker_events(glove, "right", _pose, 1.0))
    for scorer in (StreamScorer(cal), ReferenceStreamScorer(cal)):
        f = synth.run_stream(scorer, ev)[-1]
        s = f.scores
        assert Problem.NO_GLOVE in f.problems
        assert Problem.WRIST_IMPLAUSIBLE not in f.problems  # unknown, not implausible
        assert f.scored and not f.valid and not f.wrist_known and not s.wrist_known
        assert (s.upper_arm, s.lower_arm) == (3, 2)
        assert s.neck >= 1 and s.trunk >= 1 and s.legs == 1 and s.posture_b >= 1
        assert s.wrist == 0 and s.wrist_twist == 0 and not s.wrist_deviated
        lo, hi = _range(3, 2)
        assert s.posture_a_range == (lo, hi) and lo < hi
        assert s.wrist_arm == lo and s.wrist_arm_max == hi
        assert s.final == rula.table_c(lo, s.neck_trunk_legs)
        assert s.final_max == rula.table_c(hi, s.neck_trunk_legs) > s.final
        assert s.action_level_max == rula.action_level(s.final_max)


def test_known_wrist_collapses_the_range(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = synth.run_stream(StreamScorer(cal), synth.worker_events(glove, "right", _pose, 1.0))[-1]
    s = f.scores
    assert f.valid and s.wrist_known and s.wrist >= 2
    assert s.posture_a == s.posture_a_max == rula.table_a(3, 2, s.wrist, s.wrist_twist)
    assert s.final == s.final_max


def test_recording_scorer_agrees_on_camera_only_frames(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    ev = synth.worker_events(glove, "right", _pose, 2.0)
    sk, tg, qh, qf = synth.recording_arrays(ev)
    # The glove stops at 1 s: later frames are GLOVE_STALE, camera-only.
    keep = tg < 1.0
    rec = score_recording(sk, tg[keep], qh[keep], qf[keep], cal, at="skeleton")
    stream = [synth.run_stream(StreamScorer(cal), [e for e in ev if e[0] == "skeleton"
                                                   or e[1] < 1.0])]
    sk_frames = [f for f in stream[0] if f.skeleton_time == f.t]
    assert len(sk_frames) == len(rec)
    late = rec.t > 1.1
    assert late.any() and np.all(rec.scored[late]) and not np.any(rec.valid[late])
    assert not np.any(rec.scores.wrist_known[late])
    for i, f in enumerate(sk_frames):
        assert f.scores == rec.scores.frame(i), i
        assert int(f.problems) == int(rec.problems[i])


def test_glove_drop_degrades_and_recovers(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    ev = synth.worker_events(glove, "right", _pose, 4.0)
    ev = [e for e in ev if not (e[0] == "glove" and 1.5 <= e[1] < 2.5)]  # glove silent 1 s
    frames = synth.run_stream(StreamScorer(cal), ev)
    hole = [f for f in frames if 1.6 < f.t < 2.5]
    after = [f for f in frames if f.t > 2.6]
    assert hole and all(f.scored and not f.wrist_known and Problem.GLOVE_STALE in f.problems
                        and f.scores.upper_arm == 3 for f in hole)
    # Visible within a second of the drop (frames of the scorer, not the monitor).
    first = next(f for f in frames if f.t >= 1.5 and not f.wrist_known)
    assert first.t - 1.5 < 1.0
    assert after and all(f.valid and f.wrist_known for f in after)


def _decisions(cal, frames):  # type: ignore[no-untyped-def]
    a = Assistant(cal)
    out = []
    for f in frames:
        ex = a.executing
        if ex is not None and f.t > ex.t + 0.5:
            a.done(ex.id)
        d = a.update(f)
        if d is not None:
            out.append(d)
    return out


def test_assistant_acts_on_camera_causes_without_glove(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated

    def pose(t: float):  # type: ignore[no-untyped-def]
        return ({"elbow": 90.0, "flexion": 40.0 if t >= 0.5 else 0.0}, {})

    ev = _skeleton_only(synth.worker_events(glove, "right", pose, 3.0))
    ds = _decisions(cal, synth.run_stream(StreamScorer(cal), ev))
    assert ds and ds[0].cause is Cause.UPPER_ARM_SAGITTAL
    assert ds[0].t == pytest.approx(1.5, abs=0.05)


def test_wrist_causes_only_with_fresh_glove(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated

    def pose(t: float):  # type: ignore[no-untyped-def]
        return {"elbow": 90.0}, {"flexion": 30.0}  # only the wrist is out of the window

    ev = synth.worker_events(glove, "right", pose, 4.0)
    # Without the glove: nothing to act on (the arm itself is in the window).
    assert _decisions(cal, synth.run_stream(StreamScorer(cal), _skeleton_only(ev))) == []
    # Glove silent from 0.5 to 2 s: the wrist cause must hold 1 s on fresh data after.
    gap = [e for e in ev if not (e[0] == "glove" and 0.5 <= e[1] < 2.0)]
    ds = _decisions(cal, synth.run_stream(StreamScorer(cal), gap))
    assert ds and ds[0].cause is Cause.WRIST_TRANSVERSAL
    assert ds[0].t >= 3.0 - 0.02
    assert ds[0].t == pytest.approx(3.0, abs=0.1)


def test_vectorised_assistant_agrees_on_camera_only(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated

    def pose(t: float):  # type: ignore[no-untyped-def]
        ph = int(t // 2.0) % 3
        return ({"elbow": 90.0, **[{"flexion": 40.0}, {"abduction": 25.0}, {}][ph]},
                {"flexion": 25.0} if ph == 2 else {})

    ev = synth.worker_events(glove, "right", pose, 9.0, noise_m=0.002,
                             rng=np.random.default_rng(4))
    ev = [e for e in ev if not (e[0] == "glove" and 3.0 <= e[1] < 5.0)]
    sk, tg, qh, qf = synth.recording_arrays(ev)
    rec = score_recording(sk, tg, qh, qf, cal, at="glove")
    vec = decide_recording(rec, cal, execution_s=0.5)
    a = Assistant(cal)
    stream = []
    for i in range(len(rec)):
        f_t = float(rec.t[i])
        ex = a.executing
        if ex is not None and f_t > ex.t + 0.5:
            a.done(ex.id)
        d = a.update(_frame_of(rec, i))
        if d is not None:
            stream.append(d)
    assert [(d.t, d.cause) for d in vec] == [(d.t, d.cause) for d in stream]
    assert vec


def _frame_of(rec, i):  # type: ignore[no-untyped-def]
    from types import MappingProxyType

    from ergoglove.ergonomics.scoring import ArmFrame
    from ergoglove.ergonomics.wrist import WristAngles

    ang = MappingProxyType({k: float(np.asarray(v)[i]) for k, v in rec.angles.as_dict().items()
                            if k != "sagittal_defined"})
    return ArmFrame(
        t=float(rec.t[i]), arm=rec.arm, skeleton_time=None, glove_time=None, angles=ang,
        wrist=WristAngles(*(np.asarray(float(np.asarray(x)[i])) for x in
                            (rec.wrist.flexion, rec.wrist.deviation, rec.wrist.twist))),
        scores=rec.scores.frame(i), problems=Problem(int(rec.problems[i])),
        wrist_from_imu=bool(rec.wrist_from_imu[i]), upper_arm_length_error=0.0,
        lower_arm_length_error=0.0)


def test_monitor_and_recording_show_the_unknown_wrist(calibrated) -> None:  # type: ignore[no-untyped-def]
    from rich.console import Console

    from ergoglove.monitor.state import MonitorState
    from ergoglove.monitor.view import card, steps_panel
    from ergoglove.recording.codec import rula_json

    cal, glove = calibrated
    ev = _skeleton_only(synth.worker_events(glove, "right", _pose, 0.5))
    f = synth.run_stream(StreamScorer(cal), ev)[-1]
    lo, hi = f.scores.posture_a_range
    con = Console(record=True, width=120)
    con.print(card(MonitorState(skeleton_source="x", frame=f)))
    con.print(steps_panel(MonitorState(skeleton_source="x", frame=f)))
    text = con.export_text()
    assert "camera only" in text and f"best {lo}, worst {hi}" in text
    assert "?" in text and f"{lo}-{hi}" in text

    class _Step:
        frame, kind, status = f, "skeleton", ""

    js = rula_json(_Step())  # type: ignore[arg-type]
    assert js["scores"]["wrist_known"] is False
    assert (js["scores"]["posture_a"], js["scores"]["posture_a_max"]) == (lo, hi)


def test_recording_and_report_flag_camera_only_steps(calibrated, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from ergoglove.pipeline import Pipeline, PipelineConfig
    from ergoglove.recording import RecordingWriter, Session, SessionInfo
    from ergoglove.report import load_recording
    from ergoglove.report.html import key_numbers

    cal, glove = calibrated
    path = tmp_path / "camera_only.mcap"
    info = SessionInfo(cal, PipelineConfig(), calibration_source="synthetic",
                       glove_port="none", skeleton_source="synthetic",
                       clock_mono=0.0, clock_wall=1.7e9)
    w = RecordingWriter(path, info)
    session = Session(Pipeline.from_config(cal, info.config), w)
    for e in _skeleton_only(synth.worker_events(glove, "right", _pose, 2.0)):
        session.skeleton(e[2])
    w.close()
    d = load_recording(path)
    assert d.t.size == 60 and not d.valid.any() and d.camera_only.all()
    lo, hi = _range(3, 2)
    c = d.camera_only_stats()
    assert c["fraction"] == 1.0 and (c["best_mean"], c["worst_mean"]) == (lo, hi)
    assert "table A best" in key_numbers(d)["camera-only steps (wrist unknown)"]
