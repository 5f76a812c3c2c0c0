"""Bone-length plausibility from the person's own lengths, learnt robustly online when
there is no calibration (issue 12, point 2), the same in the stream scorers and
``score_recording``."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import synth

from ergoglove.ergonomics.filters import SegmentLengthLearner
from ergoglove.ergonomics.scoring import (
    Problem,
    ReferenceStreamScorer,
    ScoringConfig,
    StreamScorer,
    score_recording,
)
from ergoglove.ergonomics.skeleton import JOINT_INDEX, Skeleton


@pytest.fixture(scope="module")
def nominal():  # type: ignore[no-untyped-def]
    cal, glove = synth.calibrate("right", seed=5)
    # What `record` uses without --calibration: adult averages.
    return replace(cal, source="nominal", upper_arm_length=0.30, lower_arm_length=0.26), glove


def _events(glove, n_jumps: int = 0):  # type: ignore[no-untyped-def]
    """A long-armed person (a = 0.37, b = 0.32 m: 23 % over the averages); every 10th
    frame from 2 s on, ``n_jumps`` frames with the wrist thrown 15 cm (a tracker glitch)."""
    ev = synth.worker_events(glove, "right", lambda t: ({"elbow": 90.0, "a": 0.37,
                                                         "b": 0.32}, {}), 4.0)
    out, k = [], 0
    iw = JOINT_INDEX["right_wrist"]
    for e in ev:
        if e[0] != "skeleton":
            continue
        sk = e[2]
        k += 1
        if n_jumps and float(sk.timestamp) > 2.0 and k % 10 == 0:
            n_jumps -= 1
            p = sk.positions.copy()
            p[iw] += (0.0, 0.15, 0.0)  # along the forearm: b reads 0.47 m
            sk = Skeleton(p, timestamp=sk.timestamp, up=sk.up, camera=sk.camera)
        out.append(("skeleton", float(sk.timestamp), sk))
    return out


def test_learner_is_a_running_median() -> None:
    ln = SegmentLengthLearner(0.3, 0.26, window=5)
    for v in (0.35, 0.36, float("nan"), 0.9, 0.34, 0.35):
        a, b = ln.update(v, 0.28)
    assert a == pytest.approx(0.35) and b == pytest.approx(0.28)  # 0.9 outvoted, NaN skipped
    with pytest.raises(ValueError):
        SegmentLengthLearner(0.3, 0.26, window=0)


def test_own_lengths_are_learnt_without_calibration(nominal) -> None:  # type: ignore[no-untyped-def]
    cal, glove = nominal
    ev = _events(glove)
    fixed = synth.run_stream(StreamScorer(cal, ScoringConfig(learn_segment_lengths="never")), ev)
    assert all(Problem.BONE_LENGTH in f.problems for f in fixed)  # averages refuse them all
    learnt = synth.run_stream(StreamScorer(cal), ev)
    assert not any(Problem.BONE_LENGTH in f.problems for f in learnt)
    assert all(f.scored for f in learnt)
    # A real calibration keeps its own lengths (auto learns only over nominal ones).
    cal_real = replace(cal, source="openni")
    assert all(Problem.BONE_LENGTH in f.problems
               for f in synth.run_stream(StreamScorer(cal_real), ev))


def test_glitches_are_still_refused_and_all_scorers_agree(nominal) -> None:  # type: ignore[no-untyped-def]
    cal, glove = nominal
    ev = _events(glove, n_jumps=5)
    # No smoothing: each glitch is one frame (the filter would spread it).
    stream = synth.run_stream(StreamScorer(cal, smoothing=None), ev)
    ref = synth.run_stream(ReferenceStreamScorer(cal, smoothing=None), ev)
    bad = [f.t for f in stream if Problem.BONE_LENGTH in f.problems]
    assert len(bad) == 5 and min(bad) > 2.0  # exactly the glitches
    frames = [e[2] for e in ev]
    batch = Skeleton(np.stack([s.positions for s in frames]),
                     timestamp=np.array([float(s.timestamp) for s in frames]),
                     up=frames[0].up, camera=frames[0].camera)
    rec = score_recording(batch, np.zeros(0), np.zeros((0, 4)), np.zeros((0, 4)), cal,
                          at="skeleton", smoothing=None)
    for i, (f, g) in enumerate(zip(stream, ref, strict=True)):
        assert int(f.problems) == int(g.problems) == int(rec.problems[i]), i
        assert f.scores == g.scores == rec.scores.frame(i), i
        assert f.upper_arm_length_error == pytest.approx(g.upper_arm_length_error, abs=1e-9)
