"""``ergoglove monitor --port PORT | --can IFACE:CH [--node N] [--skeleton SPEC]
[--calibration FILE] [--config FILE] [--set KEY=VALUE] [--robot baxter-sim|rosbridge://HOST:9090]``:
the live terminal view of a glove session, optionally driving a robot (``robot.live``)."""

from __future__ import annotations

import argparse
import sys
import threading
import time
from typing import Any

from ._common import (
    CliError,
    add_arm_arg,
    add_force_arg,
    add_port_args,
    glove_arm,
    interrupted_exit,
    no_data,
    pipeline_kwargs,
    refuse_overwrite,
    settings,
    settings_line,
)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "monitor", help="live terminal view: glove, angles, RULA, assistant",
        description="Read the glove (a real one, glove-sim's pty, or a recording with "
        "--port mcap:FILE / replay:FILE) and, if given, a skeleton source; score every "
        "sample and frame through the same pipeline as record/replay, and show per-sensor "
        "rate, gaps and CRC errors, the BNO055 calibration status, both quaternions, the "
        "wrist and arm angles, every RULA step, the arm/wrist score by action level, and "
        "the assistant's cause and response. Ctrl-C to stop. Not a terminal (or "
        "--frames N): print N frames as text and exit.")
    add_port_args(p)
    p.add_argument("--skeleton", metavar="SPEC",
                   help="skeleton source: sim, file:frames.jsonl, udp://HOST:PORT, "
                        "rosbag:... (default: none - glove data and wrist angles only)")
    p.add_argument("--calibration", metavar="FILE",
                   help="the person's calibration file (default: nominal values, said "
                        "on screen)")
    add_arm_arg(p)
    p.add_argument("--frames", type=int, default=None, metavar="N",
                   help="print N frames as plain text, one per --interval, then exit "
                        "(default when stdout is not a terminal: 1)")
    p.add_argument("--once", action="store_true", help="= --frames 1")
    p.add_argument("--interval", type=float, default=1.0, metavar="S",
                   help="seconds between --frames (default 1; the first after it)")
    p.add_argument("--width", type=int, default=None, help="columns for --frames "
                   "(default: the terminal's, else 120)")
    p.add_argument("--foxglove", type=int, nargs="?", const=8765, default=None,
                   metavar="PORT", help="also serve the session live to Foxglove on "
                   "ws://localhost:PORT (default 8765; loopback only)")
    p.add_argument("--svg", metavar="FILE.svg",
                   help="with --frames: also save the last frame as an SVG screen capture "
                        "(rich's export; the README's capture is made so)")
    add_force_arg(p)
    p.add_argument("--height", type=int, default=None, help="rows for --frames (below "
                   "40, or below 88 columns: the compact layout; default: no limit)")
    p.add_argument("--robot-done-after", type=float, default=2.0, metavar="S",
                   help="with no robot attached, count a decision carried out S s after "
                        "it (as record does; default 2)")
    p.add_argument("--robot", metavar="SPEC",
                   help="attach a robot: baxter-sim, or rosbridge://HOST:9090 for a real "
                        "Baxter; decisions go to it as in the demo (default: none)")
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    from ..ergonomics.calibration import CalibrationFileError, PersonCalibration
    from ..monitor import MonitorState
    from ..pipeline import Pipeline
    from ..recording import Session
    from ..recording.recorder import LiveRecorder
    from ..transport import create_transport
    from .record import _open_skeleton_source, no_frame_reason, nominal_calibration

    once = 1 if a.once else a.frames
    if once is None and not sys.stdout.isatty():
        once = 1
    if once is not None and once < 1:
        raise CliError("--frames must be >= 1")
    if not a.interval > 0:
        raise CliError("--interval must be > 0")
    if a.svg is not None:
        if once is None:
            raise CliError("--svg needs --frames N (a capture of the last frame)")
        refuse_overwrite(a.svg, a.force, "--svg")
    if not a.robot_done_after >= 0:
        raise CliError("--robot-done-after must be >= 0")
    conf = settings(a)
    cal_file = a.calibration or conf.person.calibration_file
    arm = glove_arm(a.arm, conf)
    if cal_file:
        try:
            cal = PersonCalibration.load(cal_file)
        except CalibrationFileError as e:
            raise CliError(str(e)) from None
        cal_text: str | None = str(cal_file)
    else:
        cal, cal_text = nominal_calibration(arm), None
    skeleton = a.skeleton
    if skeleton is None and conf.source_of("skeleton.source") != "default":
        skeleton = conf.skeleton.source
    pipeline = Pipeline(cal, **pipeline_kwargs(conf), arm=a.arm or "auto")  # type: ignore[arg-type]
    robot = _make_robot(a.robot) if a.robot is not None else None
    try:
        transport = create_transport(a.port, baudrate=a.baudrate)
    except BaseException:
        _close_robot(robot)
        raise
    try:
        transport.open()
        skeletons = _open_skeleton_source(skeleton) if skeleton else None
    except BaseException:
        transport.close()
        _close_robot(robot)
        raise
    state = MonitorState(source=a.port, calibration=cal_text, skeleton_source=skeleton,
                         settings=settings_line(pipeline.config, cal.arm),
                         threshold=pipeline.config.assistant.threshold)
    fox = None
    if a.foxglove is not None:
        from ..recording.foxglove_live import FoxgloveLive, TeeSink
        try:
            fox = FoxgloveLive(cal, port=a.foxglove)
        except (OSError, ValueError) as e:
            transport.close()
            if skeletons is not None:
                skeletons.close()
            _close_robot(robot)
            raise CliError(str(e)) from None
        print(f"ergoglove monitor: Foxglove live view on {fox.url}", file=sys.stderr)
    sink: Any = state if fox is None else TeeSink(state, fox)
    session = Session(pipeline, sink,
                      robot_done_after=a.robot_done_after if robot is None else None)
    link = None
    if robot is not None:
        from ..robot.live import RobotLink

        def status(text: str) -> None:
            state.robot_status = text

        link = RobotLink(robot, session, threshold=pipeline.config.assistant.threshold,
                         on_status=status)
        session.on_step = link.on_step
        link.start()
    state.decoder_counters = lambda: session.decoder.counters
    rec = LiveRecorder(session, transport, skeletons=skeletons)
    failure: list[BaseException] = []

    def work() -> None:
        try:
            rec.run()
        except Exception as e:  # shown as one line by the main thread
            failure.append(e)
        finally:
            state.ended = rec.stats.reason or "error"

    th = threading.Thread(target=work, name="monitor-session", daemon=True)
    th.start()
    interrupted = False
    try:
        if once is not None:
            _print_frames(state, once, a.interval, a.width, th, a.height, a.svg)
        else:
            interrupted = _live(state, th)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        rec.stop("monitor closed")
        th.join(timeout=2.0)
        transport.close()
        if skeletons is not None:
            skeletons.close()
        if fox is not None:
            fox.close()
        if link is not None:
            link.close()
    if link is not None:
        print(f"ergoglove monitor: {link.summary()}", file=sys.stderr)
        if link.error is not None:
            raise CliError(f"robot {a.robot} failed: {link.error}")
    if failure:
        raise CliError(f"reading {a.port} failed: {failure[0]}")
    if not cal_text:
        print("ergoglove monitor: scored with nominal calibration values (no --calibration)",
              file=sys.stderr)
    s = state.snapshot()
    print(f"ergoglove monitor: {s.samples} samples, gaps {s.gaps}, CRC errors "
          f"{s.crc_errors}, dropped bytes {s.decoder.get('dropped_bytes', 0)}, "
          f"{s.steps} scores, {s.decisions} decisions", file=sys.stderr)
    no_frame = skeletons is not None and session.counters.skeletons == 0
    if no_frame:  # a wrong topic or body: say so (issue 12, point 5), as record does
        print(f"ergoglove monitor: error: the skeleton source {skeleton} gave no frame "
              f"({no_frame_reason(skeletons)})", file=sys.stderr)
    if interrupted:
        return interrupted_exit()
    if no_frame:
        return 1
    if state.samples == 0:
        raise no_data(a.port)
    return 0


def _make_robot(spec: str) -> Any:
    """The robot of ``--robot SPEC``; a bad spec or an unreachable robot is one line."""
    from ..robot.factory import make_robot
    try:
        return make_robot(spec)
    except (ValueError, ConnectionError, OSError, TimeoutError) as e:
        raise CliError(str(e).splitlines()[0] if str(e) else repr(e)) from None


def _close_robot(robot: Any) -> None:
    close = getattr(robot, "close", None)
    if close is not None:
        close()


def _print_frames(state: Any, n: int, interval: float, width: int | None,
                  worker: threading.Thread, height: int | None = None,
                  svg: str | None = None) -> None:
    from rich.console import Console

    from ..monitor.view import render
    console = Console(width=width or (None if sys.stdout.isatty() else 120),
                      record=svg is not None)
    for i in range(n):
        if svg is not None:
            console.export_text(clear=True)  # the capture holds the last frame alone
        deadline = time.monotonic() + interval
        while time.monotonic() < deadline and worker.is_alive():
            time.sleep(0.02)
        if i:
            console.rule(style="dim")
        console.print(render(state.snapshot(), console.width, height))
        if not worker.is_alive():
            break
    if svg is not None:
        console.save_svg(svg, title="ergoglove monitor")


def _live(state: Any, worker: threading.Thread) -> bool:
    """Until the input ends; True if Ctrl-C ended it."""
    from ..monitor.live import Keys, LiveDisplay
    try:
        with LiveDisplay(state.snapshot) as display, Keys(state, display) as keys:
            while worker.is_alive() and not keys.quit.is_set():
                time.sleep(0.1)
            if not keys.quit.is_set():
                time.sleep(1.0)  # the last screen (e.g. the end of a replayed input) stays
    except KeyboardInterrupt:
        return True
    return False


