"""Faults end to end: the real firmware (build/glove-sim) over a pty, its bytes through
the recording Session (decoder, pipeline: scorer + assistant), with a camera skeleton.

Every sensor fault of every kind on either sensor (``--fault S:KIND:AT:DUR``), and a
link that disappears and comes back (``--link-drop``), each in its own glove-sim, all at
once (about 6 s of wall time for the lot). The bytes are captured live with their
receive times and then fed to the Session, so what is asserted does not depend on how
loaded the machine was:
- the other sensor streams on: valid in every sample, no sequence gap;
- the fault shows (invalid samples of the faulty sensor), and it recovers: the last
  second is valid on both sensors, and valid scored frames and decisions come back;
- no decision comes from invalid data: each has a valid glove sample within the scorer's
  max glove age before it, and none falls while the faulty sensor is invalid;
- link loss: one gap of about the drop's length, the skeleton frames during it are
  scored invalid (GLOVE_STALE: the staleness reaches the assistant), the stream resumes.

Elsewhere (not repeated here): a recording whose writer is SIGKILLed mid-write
(tests/recording/test_recording_cli.py::test_sigkill_leaves_a_file_readable_up_to_the_last_second)
and configuration files with every kind of wrong value (tests/config/test_config.py).
"""

from __future__ import annotations

import contextlib
import os
import select
import subprocess
import sys
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from robust_tally import tally

from ergoglove.assistant import Cause
from ergoglove.ergonomics.scoring import Problem, ScoringConfig
from ergoglove.pipeline import Pipeline, Step
from ergoglove.recording import Session
from ergoglove.stream.types import GloveSample

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402
import synth  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
GLOVE_SIM = ROOT / "build" / "glove-sim"
AT, DUR, RUN_S = 1.0, 1.0, 6.0
DROP_AT, DROP_FOR = 1.5, 1.0
KINDS = ["nack", "stuck", "zeros", "reset", "unplug", "syserr"]
CASES = [f"{s}:{k}" for s in ("hand", "forearm") for k in KINDS]
MAX_GLOVE_AGE = ScoringConfig().max_glove_age_s


@dataclass
class Capture:
    args: list[str]
    chunks: list[tuple[float, bytes, str]] = field(default_factory=list)  # (t, data, event)
    error: str | None = None
    t0: float = 0.0


def _open_pty(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    return fd


POSE = {"abduction": 35.0, "elbow": 90.0}  # out of the window: the assistant acts


def _motion_files(workdir: Path) -> list[str]:
    """The glove's two orientations for the skeleton's pose, as glove-sim motion files,
    so that the firmware's quaternions and the camera agree (a plausible wrist)."""
    _, glove = rec_synth.calibration()
    qh, qf = glove.for_pose(synth.body_points(arm="right", **POSE), "right")
    args = []
    for name, q in (("hand", qh), ("forearm", qf)):
        f = workdir / f"{name}.motion"
        line = " ".join(f"{float(v):.9f}" for v in q)
        f.write_text(f"0 {line}\n{RUN_S + 5:g} {line}\n")
        args += [f"--motion-{name}", str(f)]
    return args


def _capture(cap: Capture, workdir: Path) -> None:
    """Run one glove-sim and record every byte it sends, with the receive time."""
    link = workdir / "glove.pty"
    cmd = [str(GLOVE_SIM), "--pty", "--link", str(link), "--duration", str(RUN_S),
           *_motion_files(workdir), *cap.args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        cap.t0 = time.monotonic()
        if "serving" not in first:
            cap.error = f"glove-sim said {first!r}"
            return
        fd = -1
        deadline = cap.t0 + RUN_S + 2.0
        while time.monotonic() < deadline and proc.poll() is None:
            if fd < 0:
                try:
                    fd = _open_pty(str(link))
                except OSError:
                    time.sleep(0.01)  # the link is down: the symlink is gone
                    continue
                cap.chunks.append((time.monotonic(), b"", "connect"))
                os.write(fd, b"\x00")
            r, _, _ = select.select([fd], [], [], 0.05)
            if not r:
                continue
            try:
                data = os.read(fd, 4096)
            except BlockingIOError:
                continue
            except OSError:  # EIO: the pty went away (link drop)
                data = b""
            if not data:  # hang-up: the link dropped; wait for the symlink's new pty
                os.close(fd)
                fd = -1
                time.sleep(0.01)
                continue
            cap.chunks.append((time.monotonic(), data, "data"))
        if fd >= 0:
            os.close(fd)
    finally:
        with contextlib.suppress(ProcessLookupError):
            proc.terminate()
        proc.wait(timeout=5)


@pytest.fixture(scope="module")
def captures(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Capture]:
    if not GLOVE_SIM.exists():
        pytest.fail(f"{GLOVE_SIM} missing: make glove-sim")
    caps = {c: Capture(["--fault", f"{c}:{AT}:{DUR}"]) for c in CASES}
    caps["link-drop"] = Capture(["--link-drop", f"{DROP_AT}:{DROP_FOR}"])
    threads = [threading.Thread(target=_capture, args=(cap, tmp_path_factory.mktemp("g")))
               for cap in caps.values()]
    for t in threads:
        t.start()
    for t in threads:
        t.join(RUN_S + 10)
    for name, cap in caps.items():
        assert cap.error is None, (name, cap.error)
    return caps


@dataclass
class Run:
    samples: list[tuple[float, GloveSample]]  # (session time, sample)
    steps: list[Step]
    session: Session
    pipeline: Pipeline


def session_of(cap: Capture) -> Run:
    """The capture through a Session, with a skeleton at 30 Hz whose abducted arm keeps
    the arm score above the threshold (so the assistant decides whenever data allow)."""
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal)
    steps: list[Step] = []
    session = Session(pipe, None, on_step=steps.append, robot_done_after=0.3)
    samples: list[tuple[float, GloveSample]] = []
    push = pipe.push_sample

    def spy(s: GloveSample, *chunk: object):  # type: ignore[no-untyped-def]
        t, step = push(s, *chunk)  # a read's chunk path passes (prepared, index)
        samples.append((t, s))
        return t, step

    pipe.push_sample = spy  # type: ignore[method-assign]
    t_sk = cap.t0
    for t, data, event in cap.chunks:
        while t_sk < t:
            session.skeleton(synth.skeleton(timestamp=t_sk, arm="right", **POSE))
            t_sk += 1 / 30
        if event == "connect":
            session.connect(t)
        else:
            session.raw(t, data)
    return Run(samples, steps, session, pipe)


def _gaps(samples: list[tuple[float, GloveSample]]) -> list[int]:
    return [(b.seq - a.seq) % 65536 - 1 for (_, a), (_, b) in zip(samples, samples[1:],
                                                                  strict=False)
            if (b.seq - a.seq) % 65536 != 1]


@pytest.mark.parametrize("case", CASES)
def test_sensor_fault_through_the_pipeline(captures: dict[str, Capture], case: str) -> None:
    run = session_of(captures[case])
    sensor, kind = case.split(":")
    bad_k, good_k = (0, 1) if sensor == "hand" else (1, 0)
    n_invalid = sum(not (x.hand.valid and x.forearm.valid) for _, x in run.samples)
    assert run.pipeline.counters.invalid_glove == n_invalid  # none scored
    # from the first sample with both sensors up (they take 650 ms to power on)
    first = next(i for i, (_, x) in enumerate(run.samples) if x.hand.valid and x.forearm.valid)
    run.samples[:] = run.samples[first:]
    s = [x for _, x in run.samples]
    t = [tt for tt, _ in run.samples]
    tally("faults: glove-sim sensor faults through the pipeline", len(s), "samples")
    assert len(s) > 100 * (RUN_S - 1.5), len(s)
    # the other sensor never missed a beat
    assert _gaps(run.samples) == []
    assert all(x.sensors[good_k].valid for x in s)
    # the fault shows, then recovers
    bad = [i for i, x in enumerate(s) if not x.sensors[bad_k].valid]
    assert bad, f"{case}: no invalid sample"
    assert s[bad[0]].t_us >= AT * 1e6 - 20_000  # not before the fault (device clock)
    last_s = [x for tt, x in run.samples if tt > t[-1] - 1.0]
    assert len(last_s) > 80 and all(x.hand.valid and x.forearm.valid for x in last_s), \
        f"{case}: not recovered by the end"
    # no wrist decision from invalid glove data (issue 12: the camera's causes 1-4 need
    # no glove, so they go on through a glove fault)
    valid_t = [tt for tt, x in run.samples if x.hand.valid and x.forearm.valid]
    t_bad0, t_bad1 = t[bad[0]], t[bad[-1]]
    decisions = [st.decision for st in run.steps if st.decision is not None]
    for d in decisions:
        if d.cause not in (Cause.WRIST_TRANSVERSAL, Cause.WRIST_SAGITTAL):
            continue
        behind = [v for v in valid_t if v <= d.t]
        assert behind and d.t - behind[-1] <= MAX_GLOVE_AGE + 1e-6, (case, d.t)
        assert not (t_bad0 + MAX_GLOVE_AGE < d.t <= t_bad1), (case, d.t, t_bad0, t_bad1)
    # frames during the fault are not valid; after recovery they are, and decisions resume
    during = [st for st in run.steps if t_bad0 + MAX_GLOVE_AGE < st.t <= t_bad1]
    assert not any(st.frame.valid for st in during)
    assert all(st.frame.scored and not st.frame.wrist_known for st in during)  # camera-only
    if kind == "syserr":
        # SYS_STATUS comes with every sample (d92f682; it used to be read with the 1 Hz
        # STATUS, so a chip in system error streamed VALID samples for up to 1 s): the
        # error invalidates the next sample and the chip is re-initialised
        assert s[bad[0]].t_us - AT * 1e6 <= 30_000, s[bad[0]].t_us
    else:
        assert during, "a fault of a second is seen as one"
    after = [st for st in run.steps if st.t > t_bad1 + 0.5]
    assert any(st.frame.valid for st in after)
    assert any(d.t > t_bad1 for d in decisions), f"{case}: no decision after recovery"
    if kind == "reset":
        assert sum(x.sensors[bad_k].reset_seen for x in s) >= 1


def test_link_drop_and_return(captures: dict[str, Capture]) -> None:
    cap = captures["link-drop"]
    assert sum(ev == "connect" for _, _, ev in cap.chunks) == 2, "one reconnection"
    run = session_of(cap)
    tally("faults: link drop and return", len(run.samples), "samples")
    gaps = _gaps(run.samples)
    assert len(gaps) == 1 and 70 <= gaps[0] <= 140, gaps  # ~1 s at 100 Hz
    t = [tt for tt, _ in run.samples]
    i = next(k for k in range(1, len(t)) if t[k] - t[k - 1] > 0.5)
    t_lost, t_back = t[i - 1], t[i]
    # staleness reaches the pipeline: frames during the hole are GLOVE_STALE, invalid
    hole = [st for st in run.steps if t_lost + MAX_GLOVE_AGE < st.t < t_back]
    assert len(hole) > 15
    assert all(not st.frame.valid and st.frame.problems & Problem.GLOVE_STALE for st in hole)
    assert all(st.frame.scored and not st.frame.wrist_known for st in hole)  # camera-only
    assert not any(st.decision and st.decision.cause in (Cause.WRIST_TRANSVERSAL,
                                                         Cause.WRIST_SAGITTAL) for st in hole)
    # and the stream resumes: samples, valid frames and decisions after the return
    assert sum(tt > t_back for tt in t) > 100 * (RUN_S - DROP_AT - DROP_FOR - 1.0)
    assert any(st.frame.valid for st in run.steps if st.t > t_back + 0.2)
    assert any(st.decision for st in run.steps if st.t > t_back)
