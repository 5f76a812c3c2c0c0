"""``ergoglove calibrate``: the guided calibration (docs/calibrate.md).

First the BNO055s' own calibration (live levels per sensor and subsystem until all are 3;
the offsets are then stored in the glove and on the host), then the person's postures
(reference, then the arm hanging), saved as the person's calibration file.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import IO, Any

from ..calibrate import (
    INSTRUCTIONS,
    ORDER,
    SENSORS,
    SUBSYSTEM_NAMES,
    SUBSYSTEMS,
    BnoOutcome,
    BnoStatus,
    CalibrationError,
    CalibrationUI,
    Posture,
    PostureSettings,
    SavedOffsets,
    Steadiness,
)
from ._common import CliError, add_port_args
from ._common import settings as load_settings

# The procedure needs this much data in a window; a shorter hold can never be accepted.
_MIN_HOLD_MARGIN_S = 0.25


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "calibrate", help="guided calibration: the BNO055s, then the person's postures",
        description="Guided calibration. 1) The BNO055s' own calibration: live levels of "
        "every subsystem of both sensors with what to do, until all reach 3; the offsets "
        "are then stored in the glove (SAVE_OFFSETS) and in offsets-<board>.json. 2) The "
        "person's calibration: the reference posture, then the arm hanging, each with a "
        "countdown and a hold checked for steadiness; saved as <person>-<arm>.json.")
    add_port_args(p)
    p.add_argument("--skeleton", metavar="SPEC",
                   help="skeleton source: udp://HOST:PORT, file:frames.jsonl?speed=1, "
                        "rosbag:... (default: skeleton.source if the configuration sets "
                        "it); sim: try the procedure with a simulated person who follows "
                        "the instructions, on a glove-sim started for it (no --port)")
    p.add_argument("--seed", type=int, default=3,
                   help="with --skeleton sim: draws the simulated person (default 3)")
    p.add_argument("--person", required=True, metavar="NAME",
                   help="the person's id (letters, digits, _ . -); names the file")
    p.add_argument("--arm", choices=("right", "left"),
                   help="the working arm (default: the configuration's person.arm)")
    p.add_argument("--out", "-o", metavar="DIR",
                   help="directory for the calibration and offsets files (created if "
                        "missing; default: the configuration's person.calibration_file, "
                        "else the current directory)")
    p.add_argument("--countdown", type=float, default=3.0, metavar="S",
                   help="seconds to get into each posture (default 3)")
    p.add_argument("--hold", type=float, default=3.0, metavar="S",
                   help="seconds to hold each posture (default 3; at least 2.25)")
    p.add_argument("--attempts", type=int, default=3, metavar="N",
                   help="tries per posture before giving up (default 3)")
    p.add_argument("--no-bno", action="store_true",
                   help="skip the BNO055 calibration (offsets already stored)")
    p.add_argument("--bno-timeout", type=float, default=120.0, metavar="S",
                   help="give up the BNO055 calibration after S seconds (default 120)")
    p.add_argument("--skeleton-timeout", type=float, default=5.0, metavar="S",
                   help="wait this long for the first skeleton frame (default 5)")
    p.add_argument("--headless", action="store_true",
                   help="plain text lines (also when stdout is not a terminal)")
    p.set_defaults(run=run, port_optional=lambda a: a.skeleton == "sim")


# --------------------------------------------------------------------------- plain UI


def _lv(v: int | None) -> str:
    return "-" if v is None else str(v)


def _num(v: float, fmt: str) -> str:
    return "  -" if not math.isfinite(v) else format(v, fmt)


class PlainUI(CalibrationUI):
    """One line per event, for logs and CI: the BNO levels when they change (and every
    ``bno_every_s``), the steadiness about once a second."""

    def __init__(self, out: IO[str] | None = None, *, bno_every_s: float = 5.0,
                 hold_every_s: float = 1.0) -> None:
        self.out = out or sys.stdout
        self.bno_every_s = bno_every_s
        self.hold_every_s = hold_every_s
        self._bno_last: tuple[Any, ...] | None = None
        self._bno_last_t = -math.inf
        self._bno_next: str | None = None
        self._hold_last = -math.inf
        self._counting = False

    def _p(self, text: str = "") -> None:
        if self._counting:  # finish the countdown line first
            print(file=self.out)
            self._counting = False
        print(text, file=self.out, flush=True)

    def message(self, text: str) -> None:
        self._p(text)

    def bno_start(self, timeout_s: float) -> None:
        self._p(f"BNO055 calibration: every subsystem of both sensors to 3 "
                f"(timeout {timeout_s:g} s)")
        for k in ORDER:
            self._p(f"  {SUBSYSTEM_NAMES[k]:<13} {INSTRUCTIONS[k]}")

    def bno_status(self, status: BnoStatus, elapsed_s: float, timeout_s: float) -> None:
        key = tuple(status.level(s, k) for s in SENSORS for k in SUBSYSTEMS)
        nxt = status.next_subsystem()
        if key == self._bno_last and elapsed_s - self._bno_last_t < self.bno_every_s:
            return
        self._bno_last, self._bno_last_t = key, elapsed_s
        cells = "  ".join(
            f"{s:<7} " + " ".join(f"{k} {_lv(status.level(s, k))}" for k in SUBSYSTEMS)
            for s in SENSORS)
        line = f"  [{elapsed_s:5.1f} s] {cells}"
        if nxt is not None and nxt != self._bno_next:
            line += f"  -> now: {SUBSYSTEM_NAMES[nxt]}"
        self._bno_next = nxt
        self._p(line)

    def bno_end(self, outcome: BnoOutcome) -> None:
        if outcome.complete:
            self._p(f"BNO055 calibration complete after {outcome.elapsed_s:.1f} s")
        else:
            self._p(f"BNO055 calibration incomplete after {outcome.elapsed_s:.1f} s: "
                    f"{outcome.status.describe_missing()}")

    def offsets_saved(self, saved: SavedOffsets) -> None:
        for s, o in sorted(saved.stored.items()):
            d = o.as_dict()
            self._p(f"  {s.name.lower():<8} " + " ".join(f"{k}={v}" for k, v in d.items()))
        self._p(f"offsets stored in the glove (both sensors) and in {saved.path}")

    def posture(self, posture: Posture, index: int, total: int, attempt: int,
                attempts: int) -> None:
        self._p()
        self._p(f"Posture {index}/{total}: {posture.title} ({posture.stage}), "
                f"attempt {attempt} of {attempts}")
        for line in posture.instructions:
            self._p(f"  - {line}")

    def countdown(self, seconds_left: int) -> None:
        if not self._counting:
            print("  get into position:", end="", file=self.out)
            self._counting = True
        print(f" {seconds_left}", end="", file=self.out, flush=True)

    def hold(self, s: Steadiness) -> None:
        final = s.elapsed_s >= s.hold_s - 1e-9
        if s.elapsed_s == 0.0:
            self._p("  hold still")
            self._hold_last = 0.0
            return
        if not final and s.elapsed_s - self._hold_last < self.hold_every_s:
            return
        self._hold_last = -math.inf if final else s.elapsed_s
        lim = s.limits
        posture = ", ".join(f"{c.name} {_num(c.value, '.0f')} ({c.target}"
                            f"{'' if c.ok else ' OFF'})" for c in s.posture)
        self._p(
            f"  hold {s.elapsed_s:.1f}/{s.hold_s:g} s: {s.frames} frames, {s.samples} "
            f"samples; joints {_num(100 * s.joint_std_m, '.1f')} cm (max "
            f"{100 * lim.max_joint_std_m:.1f}), forearm {_num(s.forearm_spread_deg, '.1f')}"
            f" deg (max {lim.max_orientation_spread_deg:.1f})"
            + (f", wrist {_num(s.wrist_spread_deg, '.1f')} deg, angles "
               f"{_num(s.angle_std_deg, '.1f')} deg (max {lim.max_angle_std_deg:.1f})"
               if s.stage == "reference" else "")
            + f": {'steady' if s.steady else ('MOVING' if s.has_data else 'no data')}"
            + (f"; {posture}" if posture else ""))

    def stage_result(self, result: Any, attempt: int, attempts: int) -> None:
        if result.accepted:
            detail = ", ".join(f"{k} {v:.3g}" for k, v in result.summary.items())
            self._p(f"  accepted ({detail})")
        elif attempt < attempts:
            self._p(f"  rejected: {result.reason}; again")
        else:
            self._p(f"  rejected: {result.reason}")


# --------------------------------------------------------------------------- rich UI

# On the panel, words a person reads at a glance (the plain lines keep the procedure's
# names, which its rejection reasons use).
_LABELS = {"upper_arm_flexion": "upper arm fwd/back", "upper_arm_abduction":
           "upper arm sideways", "elbow_flexion": "elbow bend", "forearm_lateral":
           "forearm sideways", "upper_arm_elevation": "upper arm raised"}


class RichUI(CalibrationUI):
    """A live panel on a terminal: bars per sensor and subsystem, the posture with a big
    countdown and the steadiness check as it will be judged."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.live import Live

        self.console = Console()
        self.live = Live(console=self.console, refresh_per_second=12, transient=False)
        self.live.start()
        self._panel: Any = None
        self._posture: tuple[Posture, int, int, int, int] | None = None

    def _show(self, renderable: Any) -> None:
        self._panel = renderable
        self.live.update(renderable, refresh=True)

    def message(self, text: str) -> None:
        self.live.console.print(text)

    def bno_start(self, timeout_s: float) -> None:
        self.live.console.print(
            f"[bold]BNO055 calibration[/]: every subsystem of both sensors to 3 "
            f"(timeout {timeout_s:g} s)")

    def bno_status(self, status: BnoStatus, elapsed_s: float, timeout_s: float) -> None:
        from rich.console import Group
        from rich.panel import Panel
        from rich.table import Table
        from rich.text import Text

        t = Table(box=None, padding=(0, 2))
        t.add_column("sensor", style="bold")
        for k in SUBSYSTEMS:
            t.add_column(SUBSYSTEM_NAMES[k])
        for s in SENSORS:
            cells: list[Any] = [s]
            for k in SUBSYSTEMS:
                lv = status.level(s, k)
                if lv is None:
                    cells.append(Text("no data", style="dim"))
                    continue
                colour = "green" if lv == 3 else ("yellow" if lv else "red")
                cells.append(Text("█" * lv + "░" * (3 - lv) + f" {lv}/3", style=colour))
            t.add_row(*cells)
        lines = []
        nxt = status.next_subsystem()
        for k in ORDER:
            done = all(status.level(s, k) == 3 for s in SENSORS)
            mark = "[green]✓[/]" if done else ("[bold yellow]→[/]" if k == nxt else " ")
            style = "dim" if done else ("bold" if k == nxt else "")
            lines.append(Text.from_markup(f"{mark} {SUBSYSTEM_NAMES[k]:<13} ")
                         + Text(INSTRUCTIONS[k], style=style))
        self._show(Panel(Group(t, Text(""), *lines),
                         title=f"BNO055 calibration  {elapsed_s:5.1f} s / {timeout_s:g} s"))

    def bno_end(self, outcome: BnoOutcome) -> None:
        if outcome.complete:
            self.live.console.print(
                f"[green]BNO055 calibration complete[/] after {outcome.elapsed_s:.1f} s")
        else:
            self.live.console.print(f"[red]BNO055 calibration incomplete[/] after "
                                    f"{outcome.elapsed_s:.1f} s: "
                                    f"{outcome.status.describe_missing()}")

    def offsets_saved(self, saved: SavedOffsets) -> None:
        self.live.console.print(f"offsets stored in the glove (both sensors) and in "
                                f"[bold]{saved.path}[/]")

    def _posture_header(self) -> list[Any]:
        from rich.text import Text

        assert self._posture is not None
        posture, index, total, attempt, attempts = self._posture
        out: list[Any] = [Text.from_markup(
            f"[bold]Posture {index}/{total}: {posture.title}[/]  (attempt {attempt} of "
            f"{attempts})")]
        out += [Text(f"  • {line}") for line in posture.instructions]
        out.append(Text(""))
        return out

    def posture(self, posture: Posture, index: int, total: int, attempt: int,
                attempts: int) -> None:
        self._posture = (posture, index, total, attempt, attempts)

    def countdown(self, seconds_left: int) -> None:
        from rich.console import Group
        from rich.panel import Panel
        from rich.text import Text

        self._show(Panel(Group(*self._posture_header(),
                               Text(f"get into position: {seconds_left}",
                                    style="bold yellow")), title="posture calibration"))

    def hold(self, s: Steadiness) -> None:
        from rich.console import Group
        from rich.panel import Panel
        from rich.progress_bar import ProgressBar
        from rich.table import Table
        from rich.text import Text

        lim = s.limits
        t = Table(box=None, padding=(0, 2))
        for c in ("check", "now", "limit", ""):
            t.add_column(c)

        def row(name: str, value: str, limit: str, ok: bool) -> None:
            t.add_row(name, value, limit, Text("ok" if ok else "MOVE", style="green" if ok
                                               else "bold red"))

        row("joints (std)", f"{_num(100 * s.joint_std_m, '.1f')} cm",
            f"<= {100 * lim.max_joint_std_m:.1f} cm", s.joints_ok)
        row("forearm IMU", f"{_num(s.forearm_spread_deg, '.1f')} deg",
            f"<= {lim.max_orientation_spread_deg:.1f} deg", s.forearm_ok)
        if s.stage == "reference":
            row("wrist", f"{_num(s.wrist_spread_deg, '.1f')} deg",
                f"<= {lim.max_orientation_spread_deg:.1f} deg", s.wrist_ok)
            row("arm angles (std)", f"{_num(s.angle_std_deg, '.1f')} deg",
                f"<= {lim.max_angle_std_deg:.1f} deg", s.angles_ok)
        for c in s.posture:
            t.add_row(_LABELS.get(c.name, c.name), f"{_num(c.value, '.0f')} deg", c.target,
                      Text("ok" if c.ok else "ADJUST", style="green" if c.ok else "bold red"))
        status = Text("steady" if s.steady else ("hold still" if s.has_data else "waiting for "
                      "data"), style="green" if s.steady else "bold red")
        self._show(Panel(Group(
            *self._posture_header(),
            Text(f"hold {s.elapsed_s:.1f} / {s.hold_s:g} s   {s.frames} skeleton frames, "
                 f"{s.samples} glove samples   ") + status,
            ProgressBar(total=1.0, completed=s.fraction, width=50),
            Text(""), t), title="posture calibration"))

    def stage_result(self, result: Any, attempt: int, attempts: int) -> None:
        assert self._posture is not None
        title = self._posture[0].title
        if result.accepted:
            self.live.console.print(f"[green]✓ {title}: accepted[/]")
        else:
            again = "; again" if attempt < attempts else ""
            self.live.console.print(f"[red]✗ {title}: rejected[/]: {result.reason}{again}")

    def close(self) -> None:
        self.live.update("", refresh=True)
        self.live.stop()


# --------------------------------------------------------------------------- run


def _validate(a: argparse.Namespace) -> None:
    from ..ergonomics.calibration import CalibrationConfig

    need = CalibrationConfig().min_duration_s + _MIN_HOLD_MARGIN_S
    checks = (
        (math.isfinite(a.countdown) and a.countdown >= 0, "--countdown must be >= 0"),
        (math.isfinite(a.hold) and a.hold >= need,
         f"--hold must be at least {need:g} s (the procedure needs a "
         f"{need - _MIN_HOLD_MARGIN_S:g} s window)"),
        (a.attempts >= 1, "--attempts must be >= 1"),
        (math.isfinite(a.bno_timeout) and a.bno_timeout > 0, "--bno-timeout must be > 0"),
        (math.isfinite(a.skeleton_timeout) and a.skeleton_timeout > 0,
         "--skeleton-timeout must be > 0"),
    )
    for ok, msg in checks:
        if not ok:
            raise CliError(msg)


def _outputs(a: argparse.Namespace, calibration_file: str) -> tuple[Path, Path]:
    """(directory for the offsets file, target of PersonCalibration.save)."""
    if a.out:
        d = Path(a.out)
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise CliError(f"--out {d}: cannot create it ({e.strerror or e})") from None
        if not d.is_dir():
            raise CliError(f"--out {d} is not a directory")
        target = d
    elif calibration_file:
        target = Path(calibration_file)
        d = target if target.is_dir() else target.parent
        if not d.is_dir():
            raise CliError(f"person.calibration_file {target}: directory {d} does not exist")
    else:
        d = target = Path.cwd()
    if not os.access(d, os.W_OK):
        raise CliError(f"cannot write to {d}")
    return d, target


def _open_source(spec: str) -> Any:
    from ..skeleton_sources import SkeletonSourceError, open_source

    try:
        return open_source(spec).open()
    except (SkeletonSourceError, OSError, ValueError, ImportError) as e:
        raise CliError(f"--skeleton {spec}: {e}") from None


def run(a: argparse.Namespace) -> int:
    from ..ergonomics.calibration import calibration_path

    _validate(a)
    cfg = load_settings(a)
    arm = a.arm or cfg.person.arm
    try:
        calibration_path(".", a.person, arm)
    except ValueError as e:
        raise CliError(f"--person: {e}") from None
    offsets_dir, target = _outputs(a, cfg.person.calibration_file)
    if a.skeleton is None and cfg.source_of("skeleton.source") == "default":
        # The built-in default ("sim") is a worker reaching targets: it never takes the
        # calibration postures, so falling back to it would only fail after a minute.
        raise CliError("give --skeleton SPEC (the camera's feed), or set skeleton.source "
                       "in the configuration")
    spec = a.skeleton or cfg.skeleton.source
    if spec == "sim":
        if a.port is not None:
            raise CliError("--skeleton sim plays the person on its own glove-sim: leave "
                           "out --port (or give the camera's feed as --skeleton SPEC)")
        with _SimulatedPerson(a.seed, arm) as person:
            a.port = person.glove.port
            return _calibrate(a, arm, person.skeleton_spec, procedure_ui=person.follow,
                              offsets_dir=offsets_dir, target=target,
                              who=f"a simulated person (seed {a.seed})")
    return _calibrate(a, arm, spec, offsets_dir=offsets_dir, target=target)


class _SimulatedPerson:
    """glove-sim driven by a simulated person (``ergoglove.calibrate_sim``) who takes each
    posture the calibration announces, and a UDP skeleton feed from the same person."""

    def __init__(self, seed: int, arm: str) -> None:
        self.seed, self.arm = seed, arm

    def __enter__(self) -> _SimulatedPerson:
        import os
        import select

        from ..calibrate_sim import LiveSender, SimPerson, free_udp_port
        from .sim_glove import SimGlove

        if self.arm not in ("right", "left"):
            raise CliError(f"--arm must be right or left, not {self.arm}")
        import tempfile
        # the simulated glove's own flash: not the user's output directory
        self._store = tempfile.TemporaryDirectory(prefix="ergoglove-sim-store-")
        self.glove = SimGlove(["--motion-udp", "0", "--store", self._store.name])
        try:
            # glove-sim's second line names its motion port
            assert self.glove.proc.stdout is not None
            fd, line = self.glove.proc.stdout.fileno(), b""
            deadline = time.monotonic() + 5.0
            while not line.endswith(b"\n"):
                ready, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0))
                if not ready:
                    raise CliError("glove-sim printed no motion port (--motion-udp)")
                line += os.read(fd, 1)
            motion_port = int(line.split()[-1])
            sk_port = free_udp_port()
            self.skeleton_spec = f"udp://127.0.0.1:{sk_port}"
            self.sender = LiveSender(SimPerson(self.seed, arm=self.arm),
                                     ("127.0.0.1", sk_port), motion_port).start()
        except BaseException:
            self.glove.stop()
            self._store.cleanup()
            raise
        return self

    def follow(self, ui: CalibrationUI) -> CalibrationUI:
        sender = self.sender

        class Following:
            """The UI, and the person hears each posture it announces."""

            def __getattr__(self, name: str) -> Any:
                return getattr(ui, name)

            def posture(self, posture: Posture, *args: Any, **kw: Any) -> None:
                ui.posture(posture, *args, **kw)
                sender.stage = posture.stage
        return Following()  # type: ignore[return-value]

    def __exit__(self, *exc: object) -> None:
        self.sender.stop()
        self.glove.stop()
        self._store.cleanup()


def _calibrate(a: argparse.Namespace, arm: str, spec: str, *, offsets_dir: Path,
               target: Path, procedure_ui: Any = None, who: str | None = None) -> int:
    from ..calibrate import (
        LiveInputs,
        WallClock,
        offsets_filename,
        run_bno_calibration,
        run_posture_calibration,
        store_offsets,
    )
    from ..device import Device, DeviceTimeoutError
    from ..ergonomics.calibration import CalibrationProcedure

    procedure = CalibrationProcedure(a.person, arm)  # type: ignore[arg-type]
    settings = PostureSettings(countdown_s=a.countdown, hold_s=a.hold, attempts=a.attempts,
                               frame_timeout_s=a.skeleton_timeout)
    source = _open_source(spec)
    dev = None
    inputs = None
    ui: CalibrationUI | None = None
    try:
        dev = Device.open(a.port, timeout=a.timeout, baudrate=a.baudrate)
        try:
            ident = dev.identify()
        except DeviceTimeoutError:
            raise CliError(f"no glove answers on {a.port} (no answer to IDENTIFY within "
                           f"{a.timeout:g} s)") from None
        dev.start()  # a previous session may have stopped the samples
        inputs = LiveInputs(dev.stream, source, skeleton_spec=spec)
        if not inputs.wait_for_glove(3.0):
            raise CliError(f"the glove on {a.port} sends no samples")
        headless = a.headless or not sys.stdout.isatty()
        ui = PlainUI() if headless else RichUI()
        if procedure_ui is not None:
            ui = procedure_ui(ui)
        clock = WallClock()
        ui.message(f"glove {ident.board_name} on {a.port}; skeleton {spec}; person "
                   f"{a.person}, {arm} arm" + (f"; played by {who}" if who else ""))
        if a.no_bno:
            ui.message("BNO055 calibration skipped (--no-bno)")
        else:
            outcome = run_bno_calibration(inputs.bno_status, clock, ui, a.bno_timeout)
            if not outcome.complete:
                raise CliError(
                    f"BNO055 calibration incomplete after {outcome.elapsed_s:.0f} s "
                    f"({outcome.status.describe_missing()}): offsets not saved; follow the "
                    "instructions and try again, or --bno-timeout S for longer")
            saved = store_offsets(dev, offsets_dir / offsets_filename(ident), ident)
            ui.offsets_saved(saved)
        cal = run_posture_calibration(procedure, inputs, clock, ui, settings)
        path = cal.save(target)
        ui.message(f"saved the calibration of {cal.person} ({cal.arm} arm): {path}")
    except CalibrationError as e:
        raise CliError(str(e)) from None
    finally:
        if ui is not None:
            ui.close()
        if inputs is not None:
            inputs.close()
        source.close()
        if dev is not None:
            dev.close()
    return 0
