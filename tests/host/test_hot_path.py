"""The glove-sample hot path (bytes -> Receiver -> tracker -> Pipeline.push_sample) gives
the same outputs as the reference path it shortcuts: every sample scored afresh
(``_score_frame`` on every frame, no reuse of the last score) and the quaternions taken
through the general ``unit_quaternion`` path. Same wire bytes, same skeletons, compared
field by field, exactly."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402
import synth  # noqa: E402

from ergoglove.ergonomics import quat, scoring  # noqa: E402
from ergoglove.pipeline import Pipeline, Step  # noqa: E402
from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message  # noqa: E402
from ergoglove.protocol.receiver import Receiver  # noqa: E402
from ergoglove.stream.tracker import SampleTracker  # noqa: E402


def _q14(q: np.ndarray) -> tuple[int, int, int, int]:
    v = np.clip(np.round(np.asarray(q) * 16384.0), -32768, 32767).astype(int)
    return (int(v[0]), int(v[1]), int(v[2]), int(v[3]))


def _session(seconds: float, seed: int = 7) -> Iterator[tuple[str, float, Any]]:
    """A worker whose wrist wanders across every RULA wrist band, the neutral band, the
    deviation and twist limits and past the plausible range, with the camera dropping
    out and the glove pausing now and then: ("skeleton", t, Skeleton) and
    ("raw", t, bytes) in time order, the glove at 100 Hz, the camera at 30 Hz."""
    _, glove = rec_synth.calibration()
    rng = np.random.default_rng(seed)
    n = int(seconds * 100)
    lim = np.array([100.0, 45.0, 120.0])
    w = np.zeros((n, 3))  # flexion, deviation, twist (deg): a bounded random walk
    steps = rng.normal(size=(n, 3)) * np.array([2.5, 1.5, 4.0])
    for i in range(1, n):
        w[i] = np.clip(w[i - 1] + steps[i], -lim, lim)
    # synth.Glove.sample for all samples at once: Rz(flexion) Rx(deviation) Ry(twist)
    r = np.radians(w) * np.array([1.0, glove.s, glove.s])
    a_q = quat.qmul(quat.qmul(quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), r[:, 0]),
                              quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), r[:, 1])),
                    quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), r[:, 2]))
    segments: dict[tuple[tuple[str, float], ...], np.ndarray] = {}
    skeletons: dict[tuple[tuple[str, float], ...], Any] = {}

    def pose(t: float) -> tuple[tuple[str, float], ...]:
        return tuple(sorted(rec_synth.pose_at(t)[0].items()))

    def segment(p: tuple[tuple[str, float], ...]) -> np.ndarray:
        if p not in segments:
            pts = synth.body_points(arm="right", **dict(p))
            f = pts["right_wrist"] - pts["right_elbow"]
            segments[p] = quat.qmul(glove.world, synth.forearm_segment(f, glove.s))
        return segments[p]

    j = 0
    for i in range(n):
        t = i / 100
        while j / 30 <= t:
            ts = j / 30 + 0.003
            if not 1.0 <= ts % 4.0 < 1.4:  # a camera dropout every 4 s
                p = pose(ts)
                if p not in skeletons:
                    skeletons[p] = synth.skeleton(timestamp=0.0, arm="right", **dict(p))
                sk = skeletons[p]
                yield "skeleton", ts, type(sk)(sk.positions, timestamp=ts, camera=sk.camera)
            j += 1
        if 2.0 <= t % 5.0 < 2.4:
            continue  # the glove pauses (stale glove, then a gap in seq)
        q_seg = segment(pose(t))
        qf = quat.qmul(q_seg, glove.m_f)
        qh = quat.qmul(quat.qmul(q_seg, a_q[i]), glove.m_h)
        s = Sample(i & 0xFFFF, i * 10_000, (SampleSensor(_q14(qh), 0xFF, Flag.VALID),
                                            SampleSensor(_q14(qf), 0xFF, Flag.VALID)))
        yield "raw", t + 0.002, encode_message(s)


def _run(events: list[tuple[str, float, Any]], reference: bool) -> list[Step | None]:
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal, arm=None)  # one scorer: its _score_frame calls are counted
    pipe.scorer.reuse_scores = not reference
    rx, tr = Receiver(synchronised=True), SampleTracker()
    out: list[Step | None] = []

    def decided(step: Step | None) -> None:
        out.append(step)
        if step is not None and step.decision is not None:
            pipe.robot_done(step.decision.id)  # so the assistant keeps deciding

    for kind, t, x in events:
        if kind == "skeleton":
            decided(pipe.push_skeleton(x))
            continue
        for m in rx.feed(x):
            g = tr.add(m, t)  # type: ignore[arg-type]
            if not reference:
                decided(pipe.push_sample(g)[1])
            else:  # push_sample's steps, the quaternions as lists (the general path)
                ts = pipe.glove_clock(g.t_us * 1e-6, g.host_time)
                decided(pipe.push_glove(ts, list(g.hand.quat), list(g.forearm.quat)))
    return out


def _fields(step: Step | None) -> object:
    if step is None:
        return None
    f = step.frame
    wrist = tuple(float(v) for v in (f.wrist.flexion, f.wrist.deviation, f.wrist.twist))
    d = step.decision
    return (step.kind, f.t, f.skeleton_time, f.glove_time, dict(f.angles), wrist, f.scores,
            int(f.problems), f.wrist_from_imu, f.upper_arm_length_error,
            f.lower_arm_length_error, f.forearm_quaternion, step.status,
            None if d is None else (d.id, d.t, int(d.cause), d.response))


def _same(a: object, b: object) -> bool:
    """Equal, NaN equal to NaN (repr tells them apart bit for bit otherwise)."""
    return repr(a) == repr(b)


def test_hot_path_equals_scoring_every_sample(monkeypatch: pytest.MonkeyPatch) -> None:
    events = list(_session(15.0))
    fast = _run(events, reference=False)
    calls = {"n": 0}
    score_frame = scoring._score_frame

    def counted(*a: Any) -> Any:
        calls["n"] += 1
        return score_frame(*a)

    monkeypatch.setattr(scoring, "_score_frame", counted)
    fast_again = _run(events, reference=False)
    fast_calls = calls["n"]
    calls["n"] = 0
    ref = _run(events, reference=True)  # every frame scored afresh
    assert calls["n"] == len([s for s in ref if s is not None])
    assert len(fast) == len(ref) > 1200
    for i, (a, b) in enumerate(zip(fast, ref, strict=True)):
        assert _same(_fields(a), _fields(b)), (i, _fields(a), _fields(b))
    assert all(_same(_fields(a), _fields(b)) for a, b in zip(fast_again, fast, strict=True))
    # the session crosses the bands: many distinct scores and problems, decisions made,
    # and yet most glove samples reuse the last score
    frames = [s.frame for s in fast if s is not None]
    assert len({(f.scores.wrist, f.scores.wrist_twist, f.scores.final) for f in frames}) > 8
    assert len({int(f.problems) for f in frames}) > 3
    assert sum(1 for s in fast if s is not None and s.decision is not None) > 3
    assert fast_calls < 0.6 * calls["n"], (fast_calls, calls["n"])


def test_unit_quaternion_tuple_path_equals_the_general_path() -> None:
    from ergoglove.ergonomics.scalar import unit_quaternion
    rng = np.random.default_rng(1)
    for _ in range(2000):
        q = tuple(float(v) for v in rng.normal(size=4))
        n = math.sqrt(sum(v * v for v in q))
        q = tuple(v / n * (1 + float(rng.normal()) * 0.003) for v in q)
        try:
            want: object = unit_quaternion(list(q), "q")
        except ValueError as e:
            want = str(e)
        try:
            got: object = unit_quaternion(q, "q")
        except ValueError as e:
            got = str(e)
        assert got == want
    # _unit's one norm test, then the components only to tell the errors apart: the same
    # error as the reference (quat.as_quaternions) for each way of being bad
    from ergoglove.ergonomics.quat import as_quaternions
    for bad in ((math.nan, 0.0, 0.0, 1.0), (math.inf, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0),
                (1.0, -math.inf, 0.0, 0.0), (0.0, 0.0, math.nan, math.inf),
                (2.0, 0.0, 0.0, 0.0), (1e200, 0.0, 0.0, 0.0), (0.5, 0.5, 0.5, 0.3)):
        with pytest.raises(ValueError) as ref:
            as_quaternions(np.array(bad), "q")
        kind = "NaN or infinite" if "NaN" in str(ref.value) else "not a unit quaternion"
        for q in (bad, list(bad)):
            with pytest.raises(ValueError, match=kind):
                unit_quaternion(q, "q")


def test_scalar_wrist_equals_its_quaternion_products() -> None:
    """ScalarWrist.angles writes its four quaternion products out: the same numbers as
    composing scalar.qmul, bit for bit."""
    from ergoglove.ergonomics import scalar as sc
    cal, _ = rec_synth.calibration()
    sw = sc.ScalarWrist(cal.wrist_model())
    rng = np.random.default_rng(2)

    def products(qh: sc.Quat, qf: sc.Quat) -> sc.Quat:
        rel = sc.qmul(sc.qconj(qf), qh)
        return sc.qmul(sc.qmul(sw._m_h, sc.qmul(sw._ref_conj, rel)), sw._m_h_conj)

    for _ in range(3000):
        qh, qf = (sc.unit_quaternion(tuple(float(v) for v in q / np.linalg.norm(q)), "q")
                  for q in rng.normal(size=(2, 4)))
        assert qh is not None and qf is not None
        w, x, y, z = products(qh, qf)
        r01, r11 = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z)
        r20, r22 = 2 * (x * z - w * y), 1 - 2 * (x * x + y * y)
        sb = min(max(2 * (y * z + w * x), -1.0), 1.0)
        s = sw._s
        want = (math.degrees(math.atan2(-r01, r11)), s * math.degrees(math.asin(sb)),
                s * math.degrees(math.atan2(-r20, r22)))
        assert sw.angles(qh, qf) == want
