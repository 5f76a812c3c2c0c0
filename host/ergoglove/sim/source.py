"""The ``sim`` skeleton source: a simulated worker of the study's population reaching
the study box's targets in turn, seen by the simulated camera, live (paced to the wall
clock) - a skeleton for ``monitor``/``record`` without a camera.

Spec: ``sim[?height=1.79&sex=female&seed=0&period=8]``: the person's height (m), sex,
the seed of the worker's and the camera's noise, and the seconds per target.
"""

from __future__ import annotations

import collections
import dataclasses
import time
from typing import Any

from ..ergonomics.skeleton import Skeleton
from ..skeleton_sources.base import SkeletonSource
from ..skeleton_sources.errors import SkeletonSourceError

BLOCK_S = 0.2  # simulated ahead of the wall clock (<= the worker's reaction delay)


class SimSkeletonSource(SkeletonSource):
    live = True

    def __init__(self, spec: str, *, height_m: float = 1.79, sex: str = "female",
                 seed: int = 0, period_s: float = 8.0, handedness: Any = "raise") -> None:
        super().__init__(spec, handedness=handedness)
        if not 1.40 <= height_m <= 2.10:
            raise SkeletonSourceError(f"{spec}: height must be 1.40..2.10 m")
        if sex not in ("female", "male"):
            raise SkeletonSourceError(f"{spec}: sex must be female or male")
        if not 2.0 <= period_s <= 600.0:
            raise SkeletonSourceError(f"{spec}: period must be 2..600 s")
        if seed < 0:
            raise SkeletonSourceError(f"{spec}: seed must be >= 0")
        self.height_m, self.sex, self.seed, self.period_s = height_m, sex, seed, period_s
        self._q: collections.deque[Skeleton] = collections.deque()

    def _open(self) -> None:
        from .study import TARGETS, SessionSpec, StudyConfig, build_scene

        cfg = StudyConfig(participants=1, trials=1, seed=self.seed)
        self._scene = build_scene(SessionSpec(0, 0, "human_only", 0, self.height_m,
                                              self.sex), cfg)  # type: ignore[arg-type]
        self._targets = TARGETS
        self._t = 0.0
        self._next_target = 0.0
        self._k = 0
        self._wall0 = time.monotonic()

    def _close(self) -> None:
        self._q.clear()

    def _simulate(self) -> None:
        sc = self._scene
        if self._t >= self._next_target:
            # The robot holds the box still here: the worker just goes from target to target.
            sc.show_target(self._t, self._targets[self._k % len(self._targets)])
            self._k += 1
            self._next_target += self.period_s
        t1 = self._t + BLOCK_S
        skeletons, _, _, _ = sc.sensors.block(self._t, t1)
        sc.worker.fold(t1)
        self._t = t1
        self._q.extend(skeletons)

    def _recv(self, timeout: float | None) -> tuple[Skeleton, str] | None:
        while not self._q:
            self._simulate()
        sk = self._q[0]
        due = self._wall0 + float(sk.timestamp)
        wait = due - time.monotonic()
        if wait > 0:
            if timeout is not None and wait > timeout:
                time.sleep(timeout)
                return None
            time.sleep(wait)
        self._q.popleft()
        # The frame's own time is the simulation's; the reader stamps it on arrival.
        return dataclasses.replace(sk, timestamp=float(sk.timestamp)), "sim"


def factory(target: str, o: Any, handedness: str) -> SkeletonSource:
    if target not in ("", "sim"):  # a bare "sim" parses as its own target
        raise SkeletonSourceError(f"{o.spec}: sim takes options only "
                                  "(sim?height=1.79&sex=female&seed=0&period=8)")
    return SimSkeletonSource(o.spec, height_m=o.number("height", 1.79),
                             sex=o.text("sex", "female") or "female",
                             seed=o.integer("seed", 0) or 0,
                             period_s=o.number("period", 8.0), handedness=handedness)
