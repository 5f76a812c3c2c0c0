"""Ground truth: the RULA arm/wrist score of the worker's actual posture (what a perfect
sensor would score), for checking the measured scores. Same thresholds as the scorer's
defaults (``ScoringConfig``): abduction and forearm out of plane above 10 deg, wrist
neutral band 5 deg, deviation above 10 deg; no shoulder raise (the trunk is fixed)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import rula
from ..ergonomics.scoring import ScoringConfig
from .arm import ArmGeometry, forward

__all__ = ["TrueScore", "true_score"]


@dataclass(frozen=True)
class TrueScore:
    upper_arm_flexion: float
    upper_arm_abduction: float
    elbow_flexion: float
    forearm_lateral: float
    wrist_flexion: float
    wrist_deviation: float
    upper_arm: int
    lower_arm: int
    wrist: int
    arm_score: int  # table A


def true_score(geom: ArmGeometry, q: npt.ArrayLike, config: ScoringConfig | None = None
               ) -> TrueScore:
    c = config or ScoringConfig()
    p = forward(geom, q)
    s = geom.s
    u = p.elbow / np.linalg.norm(p.elbow)
    f = (p.wrist - p.elbow) / np.linalg.norm(p.wrist - p.elbow)
    flex = math.degrees(math.atan2(u[1], -u[2]))
    abd = math.degrees(math.asin(float(np.clip(s * u[0], -1, 1))))
    elbow = math.degrees(math.acos(float(np.clip(u @ f, -1, 1))))
    lat = math.degrees(math.asin(float(np.clip(s * f[0], -1, 1))))
    wf, wd = math.degrees(float(p.q[5])), math.degrees(float(p.q[6]))
    up = rula.upper_arm_score(flex, False, abd > c.abduction_deg, c.arm_supported)
    lo = rula.lower_arm_score(elbow, abs(lat) > c.forearm_lateral_deg)
    w_in = 0.0 if abs(wf) <= c.wrist.neutral_band_deg else wf
    wr = rula.wrist_score(w_in, abs(wd) > c.wrist.deviation_deg)
    return TrueScore(flex, abd, elbow, lat, wf, wd, up, lo, wr, rula.table_a(up, lo, wr, 1))
