"""A synthetic session for the recording tests and the replay bench: a worker whose arm
leaves the ergonomic window in several ways, seen by a camera at 30 Hz and by the glove
at 100 Hz, the glove's samples encoded as the wire bytes the firmware sends and read in
uneven chunks (some split mid-frame, one corrupted, one sample lost)."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ergonomics"))
import synth  # noqa: E402

from ergoglove.ergonomics.calibration import PersonCalibration  # noqa: E402
from ergoglove.pipeline import Pipeline, PipelineConfig  # noqa: E402
from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message  # noqa: E402
from ergoglove.recording import RecordingWriter, Session, SessionInfo  # noqa: E402

_CAL: tuple[PersonCalibration, Any] | None = None


def calibration() -> tuple[PersonCalibration, Any]:
    """The synthetic person's calibration and glove (cached: it takes ~0.3 s)."""
    global _CAL
    if _CAL is None:
        cal, glove = synth.calibrate("right", seed=3)
        _CAL = (cal, glove)  # type: ignore[assignment]
    return _CAL  # type: ignore[return-value]


def pose_at(t: float) -> tuple[dict[str, float], dict[str, float]]:
    """A 12 s cycle: in the window, abducted, wrist flexed, elbow too straight."""
    c = t % 12.0
    if c < 2.0:
        return {"elbow": 90.0}, {}
    if c < 5.0:
        return {"abduction": 30.0, "elbow": 90.0}, {}
    if c < 8.0:
        return {"elbow": 90.0}, {"flexion": 25.0}
    if c < 10.0:
        return {"elbow": 140.0, "flexion": 10.0}, {}
    return {"elbow": 85.0, "flexion": 30.0}, {"deviation": -15.0}


def _q16(q: np.ndarray) -> tuple[int, int, int, int]:
    v = np.clip(np.round(np.asarray(q) * 16384.0), -32768, 32767).astype(int)
    return (int(v[0]), int(v[1]), int(v[2]), int(v[3]))


def events(duration: float, *, t0: float = 1000.0, seed: int = 5
           ) -> Iterator[tuple[str, float, Any]]:
    """Time-ordered ("raw", t, bytes) and ("skeleton", t, Skeleton) inputs."""
    _, glove = calibration()
    rng = np.random.default_rng(seed)
    n_glove = int(duration * 100)
    n_skel = int(duration * 30)
    offset = 0.0123  # device clock vs session clock
    lost = {n_glove // 3}
    corrupt = {n_glove // 2}
    i = j = 0
    pending = b""
    while i < n_glove or j < n_skel:
        tg = (i / 100.0) + offset + t0 if i < n_glove else np.inf
        ts = (j / 30.0) + t0 + 0.004 if j < n_skel else np.inf
        if ts <= tg:
            pose, _ = pose_at(ts - t0)
            yield "skeleton", ts, synth.skeleton(timestamp=ts, arm="right", **pose)
            j += 1
            continue
        pose, wrist = pose_at(tg - t0)
        pts = synth.body_points(arm="right", **pose)
        qh, qf = glove.for_pose(pts, "right", **wrist)
        s = Sample(i & 0xFFFF, int(round(i * 10_000)) & 0xFFFFFFFF,
                   (SampleSensor(_q16(qh), 0xFF, Flag.VALID),
                    SampleSensor(_q16(qf), 0xFF, Flag.VALID)))
        wire = encode_message(s)
        if i in corrupt:
            wire = wire[:5] + bytes([wire[5] ^ 0x40]) + wire[6:]
        if i not in lost:
            pending += wire
        i += 1
        # The host reads every ~2 samples, in chunks that need not end on a frame.
        if i % 2 == 0 or i == n_glove:
            cut = len(pending) if rng.random() < 0.7 else int(rng.integers(1, len(pending)))
            chunk, pending = pending[:cut], pending[cut:]
            yield "raw", tg + 0.002 + float(rng.random()) * 0.003, chunk
    if pending:
        yield "raw", t0 + duration + 0.01, pending


def session_info(clock_mono: float = 1000.0) -> SessionInfo:
    cal, _ = calibration()
    return SessionInfo(cal, PipelineConfig(), calibration_source="synthetic",
                       glove_port="synthetic", skeleton_source="synthetic",
                       clock_mono=clock_mono, clock_wall=1.7e9)


def record(path: Path, duration: float = 14.0, *, robot_done_after: float = 0.7,
           **writer_kw: Any) -> Session:
    """Write a synthetic session to ``path`` through the real Session and writer."""
    info = session_info()
    w = RecordingWriter(path, info, **writer_kw)
    session = Session(Pipeline.from_config(info.calibration, info.config), w,
                      robot_done_after=robot_done_after)
    session.connect(999.9)
    for kind, t, x in events(duration):
        if kind == "raw":
            session.raw(t, x)
        else:
            session.skeleton(x)
    w.close()
    return session
