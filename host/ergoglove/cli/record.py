"""``ergoglove record --port PORT --out FILE.mcap [--skeleton SOURCE] [--calibration FILE]
[--duration S]``: record a session (raw glove bytes, samples, skeleton frames, angles,
RULA scores, decisions) to an MCAP file."""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import time
from pathlib import Path
from types import FrameType
from typing import Any

from ._common import (
    CliError,
    add_arm_arg,
    add_force_arg,
    add_port_args,
    glove_arm,
    interrupted_exit,
    no_data,
    note_stop_signal,
    pipeline_kwargs,
    refuse_overwrite,
    settings,
    settings_record,
)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "record", help="record a session to an MCAP file",
        description="Read the glove (and a skeleton source, if given), score every sample "
        "and frame, run the assistant, and write it all to an MCAP file that Foxglove "
        "opens and `ergoglove replay` reproduces. Ends after --duration, at the end of a "
        "replayed input, or on Ctrl-C / SIGTERM (the file is finished either way; after a "
        "crash it is readable up to the last second).")
    add_port_args(p)
    p.add_argument("--out", "-o", required=True, metavar="FILE.mcap", help="file to write")
    add_force_arg(p)
    p.add_argument("--skeleton", metavar="SOURCE",
                   help="skeleton source: file:frames.jsonl, udp://HOST:PORT, rosbag:..., "
                        "sim (default: none; scores need one)")
    p.add_argument("--calibration", metavar="FILE",
                   help="the person's calibration file (default: person.calibration_file "
                        "of the settings, else nominal values, not a calibration)")
    add_arm_arg(p)
    p.add_argument("--duration", "-d", type=float, help="seconds to record (default: "
                   "until Ctrl-C or the end of the input)")
    p.add_argument("--robot-done-after", type=float, default=2.0, metavar="S",
                   help="with no robot attached, count each decision as carried out S s "
                        "after it (recorded as a simulated robot event; default 2)")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.add_argument("--quiet", "-q", action="store_true", help="print only the summary")
    p.set_defaults(run=run)


def nominal_calibration(arm: str):  # type: ignore[no-untyped-def]
    """Adult averages and identity IMU references: lets a recording without a
    calibration be scored (and re-scored later with ``replay --calibration``)."""
    from ..ergonomics.calibration import PersonCalibration
    return PersonCalibration(person="uncalibrated", arm=arm,  # type: ignore[arg-type]
                             upper_arm_length=0.30, lower_arm_length=0.26, angle_offsets={},
                             wrist_reference=(1.0, 0.0, 0.0, 0.0),
                             forearm_mounting=(1.0, 0.0, 0.0, 0.0), source="nominal")


def no_frame_reason(source: object) -> str:
    """Why a skeleton source gave no frame, from its counters (one phrase)."""
    st = getattr(source, "stats", None)
    if st is None:
        return "nothing read"
    parts = [f"{k.replace('_', ' ')} {v}" for k, v in st.as_dict().items()
             if isinstance(v, int) and v and k != "frames"]
    why = ", ".join(parts) or "no message of a person on its input"
    return why + (f"; last error: {st.last_error}" if st.last_error else "")


def _open_skeleton_source(spec: str):  # type: ignore[no-untyped-def]
    try:
        from ..skeleton_sources import SkeletonSourceError, open_source
    except ImportError as e:
        raise CliError(f"skeleton sources are not available ({e})") from None
    try:
        return open_source(spec).open()
    except (SkeletonSourceError, OSError, ValueError) as e:
        raise CliError(str(e)) from None


def _ask_identity(transport: Any) -> None:
    """Ask the glove who it is: its IDENTIFY answer lands in the recorded bytes, so the
    file names the board and firmware that made it (``ergoglove info``). A playback or a
    link that cannot send is recorded without it."""
    from ..protocol.commands import Command
    from ..transport import TransportError
    with contextlib.suppress(TransportError, OSError):
        transport.write(Command.identify(1).wire())


def run(a: argparse.Namespace) -> int:
    from ..ergonomics.calibration import CalibrationFileError, PersonCalibration
    from ..pipeline import Pipeline
    from ..recording import RecordingWriter, Session, SessionInfo
    from ..recording.recorder import LiveRecorder
    from ..transport import create_transport

    if a.duration is not None and not a.duration > 0:
        raise CliError("--duration must be > 0")
    if not a.robot_done_after >= 0:
        raise CliError("--robot-done-after must be >= 0")
    out = Path(a.out)
    if out.is_dir():
        raise CliError(f"--out {out} is a directory; give a file name")
    if not out.parent.is_dir():
        raise CliError(f"--out: directory {out.parent} does not exist")
    refuse_overwrite(out, a.force)
    cfg = settings(a)
    cal_file = a.calibration or cfg.person.calibration_file
    if cal_file:
        try:
            cal = PersonCalibration.load(cal_file)
        except CalibrationFileError as e:
            raise CliError(str(e)) from None
        cal_source = str(cal_file)
    else:
        cal = nominal_calibration(glove_arm(a.arm, cfg))
        cal_source = "nominal (no --calibration)"
    skeleton = a.skeleton
    if skeleton is None and cfg.source_of("skeleton.source") != "default":
        skeleton = cfg.skeleton.source
    # Open the inputs before creating the file: a wrong port leaves no empty recording.
    transport = create_transport(a.port, baudrate=a.baudrate)
    transport.open()
    _ask_identity(transport)
    try:
        skeletons = _open_skeleton_source(skeleton) if skeleton else None
    except CliError:
        transport.close()
        raise
    if not cal_file and not a.quiet:
        print("ergoglove record: no --calibration: scoring with nominal values",
              file=sys.stderr)
    pipeline = Pipeline(cal, **pipeline_kwargs(cfg), arm=a.arm or "auto")  # type: ignore[arg-type]
    info = SessionInfo(cal, pipeline.config, calibration_source=cal_source,
                       glove_port=a.port, skeleton_source=skeleton,
                       notes={"robot_done_after": a.robot_done_after,
                              "settings": settings_record(cfg)})
    writer = RecordingWriter(out, info, compression=a.compression)
    session = Session(pipeline, writer, robot_done_after=a.robot_done_after)
    rec = LiveRecorder(session, transport, skeletons=skeletons, duration=a.duration)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        # Stop the loop rather than unwind it: the file is finished by the same path as
        # the end of --duration.
        note_stop_signal(signum)
        rec.stop(signal.Signals(signum).name)

    old = signal.signal(signal.SIGTERM, on_signal)
    if not a.quiet:
        print(f"recording {a.port} -> {out} (Ctrl-C to stop)", file=sys.stderr)
    t0 = time.monotonic()
    try:
        stats = rec.run()
    except KeyboardInterrupt:
        rec.stop("SIGINT")
        stats = rec.stats
        stats.duration_s = time.monotonic() - t0
    finally:
        signal.signal(signal.SIGTERM, old)
        transport.close()
        if skeletons is not None:
            skeletons.close()
        c = session.counters
        writer.close({"reason": rec.stats.reason or "error", "decoder": session.decoder.counters,
                      "pipeline": vars(pipeline.counters), "bytes": rec.stats.bytes})
    counts = ", ".join(f"{k} {v}" for k, v in writer.counts.items() if v)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): {stats.duration_s:.1f} s, "
          f"{c.samples} samples, {c.skeletons} skeleton frames, {c.steps} scores, "
          f"{c.decisions} decisions; channels: {counts}; stopped: {stats.reason}",
          file=sys.stderr)
    d = session.decoder.counters
    print(f"link: gaps {c.gaps}, CRC errors {d.get('crc_errors', 0)}, dropped bytes "
          f"{d.get('dropped_bytes', 0)}", file=sys.stderr)
    if stats.skeleton_error:
        print(f"ergoglove record: warning: skeleton source failed: {stats.skeleton_error}",
              file=sys.stderr)
    if stats.reason in ("SIGINT", "SIGTERM"):
        return interrupted_exit()  # after the summary, as a shell expects (130, 143)
    if skeletons is not None and c.skeletons == 0:
        # A wrong topic or body gives a recording without any skeleton: say so, fail.
        print(f"ergoglove record: error: the skeleton source {a.skeleton} gave no frame "
              f"({no_frame_reason(skeletons)}); {out} has no skeleton", file=sys.stderr)
        return 1
    if c.samples == 0:
        if skeletons is None:
            raise no_data(a.port, f"(the file {out} holds no glove data)")
        # camera only: the skeleton steps are scored, the wrist is unknown (issue 12)
        print(f"ergoglove record: warning: no glove samples from {a.port}; scored from "
              "the camera alone", file=sys.stderr)
    return 0
