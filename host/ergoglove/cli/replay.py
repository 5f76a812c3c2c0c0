"""``ergoglove replay FILE.mcap [--speed S] [--json] [--no-check] [--out FILE]``: run a
recording through the pipeline again and check that it gives the same scores and
decisions. Also registers the ``mcap:FILE`` port scheme for every command."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ._common import CliError, add_force_arg, interrupted_exit, refuse_overwrite


def _register_mcap_transport() -> None:
    # Cheap: the factory imports the recording package only when an mcap: port is used.
    from ..transport import register_backend

    def factory(url: str, **kwargs: object) -> object:
        from ..recording.transport import McapTransport
        return McapTransport.from_url(url)

    register_backend("mcap", factory)  # type: ignore[arg-type]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    _register_mcap_transport()
    p = sub.add_parser(
        "replay", help="run a recording through the pipeline again",
        description="Re-decode a recording's raw glove bytes and feed its skeleton frames "
        "and robot events, in recorded order, through the same pipeline, and compare every "
        "sample, angle, RULA score and decision with the recorded ones. Exit status 0 when "
        "they all match, 1 when any differs. A recording cut short by a crash replays up "
        "to where it ends.")
    p.add_argument("recording", metavar="FILE.mcap", help="the recording")
    p.add_argument("--speed", type=float, default=None,
                   help="0: as fast as possible (the default when checking); 1: real time "
                        "(the default with --to); 2: twice as fast")
    p.add_argument("--to", metavar="PORT|udp://HOST:PORT", action="append", default=[],
                   help="play the recording back to a live consumer instead of checking "
                        "it, at recorded speed: a port or URL (a pty, socket://...) gets "
                        "the glove's recorded bytes, udp://HOST:PORT the skeleton frames "
                        "as the UDP feed (docs/skeleton-format.md); repeatable")
    p.add_argument("--json", action="store_true",
                   help="print every RULA step and decision as JSON lines on stdout")
    p.add_argument("--no-check", dest="check", action="store_false",
                   help="do not compare with the recorded outputs")
    p.add_argument("--calibration", metavar="FILE",
                   help="score with this calibration instead of the recorded one "
                        "(implies --no-check: the numbers change)")
    p.add_argument("--arm", choices=("right", "left", "auto", "both"), default=None,
                   help="re-score with this arm choice (see `record --arm`) instead of "
                        "the recorded one (implies --no-check)")
    p.add_argument("--out", metavar="FILE.mcap", help="write the replayed session here")
    add_force_arg(p)
    p.add_argument("--quiet", "-q", action="store_true", help="no progress, only errors")
    p.set_defaults(run=run)


def _with_arm(rec: object, arm: str) -> object:
    """The recording's pipeline settings with another ``--arm``."""
    import dataclasses

    from ..pipeline import PipelineConfig
    from ..recording import RecordingError
    s = rec.require_session()  # type: ignore[attr-defined]
    try:
        cfg = PipelineConfig.from_json(s.get("config", {}))
    except (ValueError, TypeError) as e:
        raise RecordingError(f"{rec.path}: /session config unusable: {e}") from None  # type: ignore[attr-defined]
    # re-scored the way new recordings are: both arms side by side
    return dataclasses.replace(cfg, arm=arm, side_by_side=True)


def run(a: argparse.Namespace) -> int:
    from ..ergonomics.calibration import CalibrationFileError, PersonCalibration
    from ..recording import RecordingError, replay
    from ..recording.reader import Recording
    from ..recording.replay import replay_json_lines
    from ..report.progress import Progress

    if a.speed is None:
        a.speed = 1.0 if a.to else 0.0
    if not a.speed >= 0:
        raise CliError("--speed must be >= 0")
    if a.to:
        return play_to(a.recording, a.to, a.speed, a.quiet)
    if a.out and Path(a.out).resolve() == Path(a.recording).resolve():
        raise CliError("--out must not be the recording being replayed")
    if a.out:
        refuse_overwrite(a.out, a.force)
    cal = None
    if a.calibration:
        try:
            cal = PersonCalibration.load(a.calibration)
        except CalibrationFileError as e:
            raise CliError(str(e)) from None
        a.check = False
    try:
        rec = Recording(a.recording)
        rec.require_session()
        config = None
        if a.arm is not None:
            config = _with_arm(rec, a.arm)
            a.check = False
        on_step = None
        if a.json:
            def on_step(step):  # type: ignore[no-untyped-def]
                for d in replay_json_lines(step):
                    sys.stdout.write(json.dumps(d) + "\n")
        with Progress(f"replay {Path(a.recording).name}", rec.size,
                      enabled=not a.quiet) as bar:
            # A re-scoring decides differently: the recorded robot events do not fit
            # its decisions, so each counts as done as the recording's robot did.
            done_after = None
            if cal is not None or config is not None:
                notes = (rec.session or {}).get("notes") or {}
                done_after = float(notes.get("robot_done_after", 2.0))
            res = replay(rec, calibration=cal, config=config, speed=a.speed, check=a.check,
                         on_step=on_step, out=a.out, progress=bar.update,
                         robot_done_after=done_after)
    except RecordingError as e:
        raise CliError(str(e)) from None
    sys.stdout.flush()
    err = sys.stderr
    if res.damage:
        print(f"ergoglove replay: warning: {a.recording}: {res.damage}", file=err)
    if a.quiet and res.mismatches == 0:
        return 0
    inputs = ", ".join(f"{k} {v}" for k, v in res.inputs.items()) or "none"
    print(f"replayed {res.duration_s:.2f} s of session time: inputs {inputs}; "
          f"{res.steps} steps, {res.decisions} decisions", file=err)
    if not a.check:
        if a.out:
            print(f"wrote {a.out}", file=err)
        return 0
    compared = ", ".join(f"{k} {v}" for k, v in res.compared.items()) or "nothing"
    if res.mismatches:
        print(f"MISMATCH: {res.mismatches} of the recorded outputs differ "
              f"(compared {compared}); first:", file=err)
        for line in res.first_mismatches:
            print(f"  {line}", file=err)
        return 1
    tail = (f"; {res.unverified_tail} outputs of the last input were not in the file"
            if res.unverified_tail else "")
    if res.compared_total == 0:
        print("nothing to compare: the recording holds no scores", file=err)
    else:
        print(f"exact: every recorded output reproduced ({compared}){tail}", file=err)
    if a.out:
        print(f"wrote {a.out}", file=err)
    return 0


def play_to(path: str, targets: list[str], speed: float, quiet: bool) -> int:
    """Send a recording's glove bytes (to ports) and skeleton frames (to udp://) at the
    recorded pace: a consumer sees what it would have seen live."""
    import socket
    import time
    from urllib.parse import urlsplit

    from ..recording import RecordingError, codec
    from ..recording.reader import Recording
    from ..recording.schema import T_RAW, T_SKELETON
    from ..skeleton_sources.frames import encode_json_frame
    from ..transport import create_transport

    ports: list = []  # type: ignore[type-arg]
    udps: list[tuple[socket.socket, tuple[str, int]]] = []
    try:
        for target in targets:
            if target.startswith("udp://"):
                u = urlsplit(target)
                if not u.hostname or not u.port:
                    raise CliError(f"--to {target}: expected udp://HOST:PORT")
                udps.append((socket.socket(socket.AF_INET, socket.SOCK_DGRAM),
                             (u.hostname, u.port)))
            else:
                t = create_transport(target)
                t.open()
                ports.append(t)
        rec = Recording(path)
        rec.require_session()
        sent = {"glove bytes": 0, "skeleton frames": 0}
        t_first: float | None = None
        start = time.monotonic()
        try:
            for m in rec.messages([T_RAW, T_SKELETON]):
                t = m.t
                if t_first is None:
                    t_first = t
                if speed > 0:
                    delay = start + (t - t_first) / speed - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                if m.topic == T_RAW and ports and m.data.get("event", "data") == "data":
                    data = codec.raw_bytes(m.data)
                    for p in ports:
                        p.write(data)
                    sent["glove bytes"] += len(data)
                elif m.topic == T_SKELETON and udps:
                    text = encode_json_frame(codec.skeleton_from_json(m.data)).encode()
                    for sock, addr in udps:
                        sock.sendto(text, addr)
                    sent["skeleton frames"] += 1
            interrupted = False
        except KeyboardInterrupt:
            interrupted = True
    except RecordingError as e:
        raise CliError(str(e)) from None
    finally:
        for p in ports:
            p.close()
        for sock, _ in udps:
            sock.close()
    wall = time.monotonic() - start
    if rec.damage:
        print(f"ergoglove replay: warning: {path}: {rec.damage}", file=sys.stderr)
    if not quiet or interrupted:
        what = ", ".join(f"{k} {v}" for k, v in sent.items())
        print(f"played {path} to {', '.join(targets)} in {wall:.2f} s (speed {speed:g}): "
              f"{what}" + ("; interrupted" if interrupted else ""), file=sys.stderr)
    return interrupted_exit() if interrupted else 0
