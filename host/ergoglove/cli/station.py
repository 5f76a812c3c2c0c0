"""``ergoglove station --name NAME [--site SITE] --port PORT [--skeleton SPEC]``: a live
session, as ``monitor`` takes it, published over Zenoh under
``ergoglove/<site>/<name>/...`` for a fleet service (docs/fleet.md)."""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

from ._common import CliError, add_port_args, interrupted_exit, settings

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def add_security_args(p: argparse.ArgumentParser, fleet: bool = False) -> None:
    p.add_argument("--via-router", action="store_true",
                   help="--connect names a Zenoh router (the site's storage, `ergoglove "
                        "fleet --storage`): join it as a client, which it routes for")
    g = p.add_argument_group("security (docs/fleet.md)")
    g.add_argument("--user", default="", help="Zenoh user/password authentication: the "
                   "user name" + ("" if fleet else " (by convention the station's name)"))
    g.add_argument("--password-file", metavar="FILE", default="",
                   help="a file holding the password (not on the command line)")
    if fleet:
        g.add_argument("--users", metavar="FILE", default="",
                       help="user:password lines of the stations allowed to connect; with "
                            "it, a station user may publish only under its own station's "
                            "keys (Zenoh access control)")
        g.add_argument("--acl", metavar="FILE", default="",
                       help="JSON {user: station} when user names differ from station "
                            "names (default: each user publishes as the station it names)")
    g.add_argument("--tls-ca", metavar="PEM", default="", help="CA certificate (tls/ "
                   "endpoints)")
    g.add_argument("--tls-cert", metavar="PEM", default="", help="this side's certificate")
    g.add_argument("--tls-key", metavar="PEM", default="", help="this side's private key")


def security_from_args(a: argparse.Namespace, site: str = "") -> Any:
    from ..fleet.zconfig import Security, read_dictionary
    pw = ""
    if a.password_file:
        try:
            pw = Path(a.password_file).read_text().strip()
        except OSError as e:
            raise CliError(f"--password-file: {e}") from None
    if a.user and not pw:
        raise CliError("--user needs --password-file")
    for name in ("tls_ca", "tls_cert", "tls_key"):
        f = getattr(a, name)
        if f and not Path(f).is_file():
            raise CliError(f"--{name.replace('_', '-')} {f}: no such file")
    if bool(a.tls_cert) != bool(a.tls_key):
        raise CliError("--tls-cert and --tls-key go together")
    acl: dict[str, str] = {}
    users = getattr(a, "users", "")
    if users:
        try:
            names = read_dictionary(users)
        except (OSError, ValueError) as e:
            raise CliError(f"--users: {e}") from None
        acl = {u: u for u in names if u != a.user}
        if getattr(a, "acl", ""):
            try:
                given = json.loads(Path(a.acl).read_text())
                if not isinstance(given, dict):
                    raise ValueError("expected an object {user: station}")
                acl = {str(k): str(v) for k, v in given.items()}
            except (OSError, ValueError) as e:
                raise CliError(f"--acl: {e}") from None
    return Security(user=a.user, password=pw, dictionary_file=users,
                    tls_ca=a.tls_ca, tls_cert=a.tls_cert, tls_key=a.tls_key,
                    acl_stations=acl)


def open_zenoh(*, listen: list[str], connect: list[str], security: Any, site: str,
               mode: str = "peer") -> Any:
    try:
        import zenoh  # noqa: F401
    except ImportError as e:
        raise CliError(f"Zenoh is not installed ({e}): pip install eclipse-zenoh") from None
    from ..fleet.zconfig import make_config
    try:
        import zenoh
        return zenoh.open(make_config(listen=listen, connect=connect, security=security,
                                      site=site, mode=mode))
    except ValueError as e:
        raise CliError(str(e)) from None
    except Exception as e:  # zenoh.ZError: a bad endpoint, a port in use, a bad key file
        raise CliError(f"Zenoh: {e}") from None


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "station", help="a live session published over Zenoh for a fleet service",
        description="Read the glove (a real one, --port glove-sim for the simulated one, "
        "or a recording with --port mcap:FILE) and, if given, a skeleton source, score "
        "them as monitor does, and publish the decoded samples, skeleton frames, scored "
        "frames, decisions, robot events, faults and a status under "
        "ergoglove/SITE/NAME/... (docs/fleet.md); answer queries for identity, settings, "
        "calibration, history and the station's own exposure ledger. Ctrl-C to stop.")
    p.add_argument("--name", required=True, help="this station's name (one key chunk)")
    p.add_argument("--site", default="plant", help="the site (default plant)")
    p.add_argument("--worker", default="", help="who works here (default: the "
                   "calibration's person, else none)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"the fleet service or a Zenoh router (default {DEFAULT_ENDPOINT};"
                        " repeatable); tls/HOST:PORT with --tls-*")
    add_port_args(p)
    p.add_argument("--skeleton", metavar="SPEC", help="skeleton source: sim, "
                   "file:frames.jsonl, udp://HOST:PORT, rosbag:...")
    p.add_argument("--calibration", metavar="FILE", help="the person's calibration file")
    p.add_argument("--arm", choices=("right", "left"), default=None)
    p.add_argument("--robot-done-after", type=float, default=2.0, metavar="S",
                   help="with no robot attached, count a decision carried out S s after "
                        "it (as monitor does; default 2)")
    p.add_argument("--robot", metavar="SPEC",
                   help="attach a robot, as monitor does: baxter-sim, or "
                        "rosbridge://HOST:9090 for a real Baxter; its commands and answers "
                        "are published on robot (default: none)")
    p.add_argument("--history", type=float, default=300.0, metavar="S",
                   help="seconds of messages kept for the history query (default 300)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S s (default: until Ctrl-C or the end of the input)")
    p.add_argument("--quiet", "-q", action="store_true", help="no status line")
    add_security_args(p)
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    from ..ergonomics.calibration import CalibrationFileError, PersonCalibration
    from ..fleet.protocol import check_name, station_prefix
    from ..fleet.station import StationPublisher
    from ..pipeline import Pipeline, config_to_json
    from ..recording import Session
    from ..recording.recorder import LiveRecorder
    from ..transport import create_transport
    from .record import _open_skeleton_source, nominal_calibration
    from .sim_glove import SimGlove

    try:
        check_name("station", a.name)
        check_name("site", a.site)
        if a.worker:
            check_name("worker", a.worker)
    except ValueError as e:
        raise CliError(str(e)) from None
    if a.duration is not None and not a.duration > 0:
        raise CliError("--duration must be > 0")
    if not a.history >= 0:
        raise CliError("--history must be >= 0")
    if not a.robot_done_after >= 0:
        raise CliError("--robot-done-after must be >= 0")
    security = security_from_args(a)
    conf = settings(a)  # the one configuration every command loads (docs/config.md)
    cal_file = a.calibration or (conf.person.calibration_file if conf is not None else "")
    arm = a.arm or (conf.person.arm if conf is not None else "right")
    if cal_file:
        try:
            cal = PersonCalibration.load(cal_file)
        except CalibrationFileError as e:
            raise CliError(str(e)) from None
    else:
        cal = nominal_calibration(arm)
    worker = a.worker
    if not worker and cal_file:
        try:
            worker = check_name("worker", cal.person)
        except ValueError:
            worker = ""
    skeleton = a.skeleton
    if skeleton is None and conf is not None and conf.source_of("skeleton.source") != "default":
        skeleton = conf.skeleton.source
    kwargs: dict[str, Any] = {}
    if conf is not None:
        kwargs = {"scoring": conf.scoring_config(), "assistant": conf.assistant_config()}
    from .monitor import _close_robot, _make_robot
    robot = _make_robot(a.robot) if a.robot is not None else None  # a bad spec: one line
    try:
        z = open_zenoh(listen=[], connect=a.connect or [DEFAULT_ENDPOINT],
                       security=security, mode="client" if a.via_router else "peer",
                       site=a.site)
    except BaseException:
        if robot is not None:
            _close_robot(robot)
        raise
    sim = None
    port = a.port
    transport = skeletons = station = link = None
    link_open = False
    try:
        if port == "glove-sim":
            sim = SimGlove()
            port = sim.port
        transport = create_transport(port, baudrate=a.baudrate)
        transport.open()
        skeletons = _open_skeleton_source(skeleton) if skeleton else None
        pipeline = Pipeline(cal, **kwargs)
        holder: dict[str, Any] = {}
        station = StationPublisher(
            z, a.site, a.name, worker=worker, history_s=a.history,
            identity={"glove_port": a.port, "skeleton_source": skeleton or "",
                      "calibration_source": str(cal_file) or "nominal",
                      "robot": a.robot or ""},
            settings={"pipeline": pipeline.config.to_json(),
                      "robot_done_after_s": a.robot_done_after if robot is None
                      else None},
            calibration=config_to_json(cal),
            counters=lambda: holder["session"].decoder.counters if "session" in holder
            else {},
            skeleton_error=lambda: holder["rec"].stats.skeleton_error if "rec" in holder
            else "")
        session = Session(pipeline, station,
                          robot_done_after=a.robot_done_after if robot is None else None)
        holder["session"] = session
        if robot is not None:
            from ..robot.live import RobotLink

            # the robot's commands and answers reach the station through the session
            link = RobotLink(robot, session, threshold=pipeline.config.assistant.threshold)
            session.on_step = link.on_step
            link.start()
            link_open = True
        rec = LiveRecorder(session, transport, skeletons=skeletons, duration=a.duration)
        holder["rec"] = rec
        failure: list[BaseException] = []

        def work() -> None:
            try:
                rec.run()
            except Exception as e:
                failure.append(e)

        th = threading.Thread(target=work, name="station-session", daemon=True)
        th.start()
        print(f"station {a.name}: publishing under {station_prefix(a.site, a.name)}/ "
              f"(boot {station.boot}) to {', '.join(a.connect or [DEFAULT_ENDPOINT])}",
              flush=True)
        interrupted = False
        try:
            while th.is_alive():
                th.join(1.0)
                if not a.quiet and th.is_alive():
                    s = station.status()
                    print(f"  samples {s['samples']}  skeleton {s['skeletons']}  "
                          f"level {s['action_level']}  decisions {s['decisions']}  "
                          f"faults {','.join(s['faults']) or '-'}", file=sys.stderr,
                          flush=True)
        except KeyboardInterrupt:
            interrupted = True  # Ctrl-C or SIGTERM: close the session, then 130/143
        rec.stop("station closed")
        th.join(timeout=2.0)
        reason = rec.stats.reason or "stopped"
        if failure:
            reason = f"error: {failure[0]}"
        if link is not None:
            link_open = False
            link.close()  # stops the robot's motion before the station says it ended
            print(f"station {a.name}: {link.summary()}", file=sys.stderr)
        station.close(reason)
        if link is not None and link.error is not None:
            raise CliError(f"robot {a.robot} failed: {link.error}")
        if failure:
            raise CliError(f"reading {a.port} failed: {failure[0]}")
        time.sleep(0.1)  # let the last status leave before the session closes
    finally:
        if link is not None:
            if link_open:
                link.close()
        elif robot is not None:
            _close_robot(robot)
        if station is not None:
            station.close("stopped")
        if transport is not None:
            transport.close()
        if skeletons is not None:
            skeletons.close()
        if sim is not None:
            sim.stop()
        z.close()
    return interrupted_exit() if interrupted else 0
