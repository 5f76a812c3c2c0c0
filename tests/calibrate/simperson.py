"""The calibration tests' helpers around the simulated person (which lives in the
package, ``ergoglove.calibrate_sim``, for ``calibrate --skeleton sim``).

* ``SimInputs``: the calibration's :class:`~ergoglove.calibrate.Inputs` on a fake clock
  (``SensorSuite.block`` produces exactly the data of the elapsed time);
* ``LiveSender`` (from the package): the real CLI calibrates a "person" who follows its
  printed instructions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ergoglove.calibrate import GloveFrame
from ergoglove.calibrate_sim import POSTURES, LiveSender, SimPerson, free_udp_port
from ergoglove.ergonomics.skeleton import Skeleton
from ergoglove.stream.types import Calibration

__all__ = ["POSTURES", "FakeClock", "LiveSender", "SimInputs", "SimPerson", "free_udp_port",
           "sim_levels"]


class FakeClock:
    def __init__(self, t0: float = 0.0) -> None:
        self.t = t0
        self.sleeps = 0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.sleeps += 1
        self.t += max(seconds, 0.0)


class SimInputs:
    """The calibration's inputs from a :class:`SimPerson` on a :class:`FakeClock`."""

    skeleton_spec = "sim-person"

    def __init__(self, who: SimPerson, clock: FakeClock,
                 calib: Mapping[str, Calibration | None] | None = None) -> None:
        self.who = who
        self.clock = clock
        self._t = clock.now()
        self.calib = calib
        self.skeleton_ended = False
        self.silent_camera = False

    def poll(self) -> tuple[list[Skeleton], list[GloveFrame]]:
        sk_all: list[Skeleton] = []
        gl_all: list[GloveFrame] = []
        t1 = self.clock.now()
        block = self.who.worker.motion.reaction_delay_s  # SensorSuite's causality limit
        while self._t < t1 - 1e-12:
            te = min(self._t + block, t1)
            sk, readings, _, _ = self.who.suite.block(self._t, te)
            self.who.worker.fold(self._t)
            sk_all += sk
            gl_all += [GloveFrame(r.t, tuple(r.q_hand), tuple(r.q_forearm))  # type: ignore[arg-type]
                       for r in readings]
            self._t = te
        return ([] if self.silent_camera else sk_all), gl_all

    def bno_status(self) -> Mapping[str, Calibration | None]:
        return self.calib or {}


def sim_levels(t: float) -> dict[str, Calibration]:
    """CALIB_STAT as glove-sim raises it while fusing: gyro per 0.5 s, mag per 1 s, acc
    per 2 s, sys the lowest."""
    g, m, a = (min(3, math.floor(t / p)) for p in (0.5, 1.0, 2.0))
    c = Calibration(min(g, m, a), g, a, m)
    return {"hand": c, "forearm": c}
