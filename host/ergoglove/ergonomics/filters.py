"""Noise handling for camera joints: the One Euro filter and constant bone lengths.

The One Euro filter (Casiez, Roussel & Vogel, CHI 2012) is a first-order low-pass whose
cut-off rises with speed: still joints are smoothed hard (centimetre jitter goes), fast
ones pass with little lag.  Cut-off ``fc = min_cutoff + beta * |dx/dt|`` with the
derivative itself low-passed at ``d_cutoff``; ``alpha = 1 / (1 + 1 / (2 pi fc dt))``.
"""

from __future__ import annotations

import math
from bisect import bisect_left, insort
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from .skeleton import JOINT_INDEX, Arm, Skeleton

FloatArray = npt.NDArray[np.float64]


def _alpha(cutoff_hz: FloatArray | float, dt: float) -> FloatArray:
    tau = 1.0 / (2.0 * np.pi * np.asarray(cutoff_hz, dtype=np.float64))
    return 1.0 / (1.0 + tau / dt)


@dataclass(frozen=True)
class OneEuroConfig:
    """Defaults tuned for joint positions in metres at 30 Hz: 1 Hz cut-off at rest,
    ``beta`` per (m/s) so a 1 m/s reach opens the cut-off to about 6 Hz."""

    min_cutoff_hz: float = 1.0
    beta: float = 5.0
    d_cutoff_hz: float = 1.0

    def __post_init__(self) -> None:
        if self.min_cutoff_hz <= 0 or self.d_cutoff_hz <= 0 or self.beta < 0:
            raise ValueError(f"invalid One Euro parameters: {self}")


class OneEuroFilter:
    """One Euro filter over an array of any fixed shape (e.g. all joints at once).

    NaN elements pass through as NaN and restart that element's filter when they come
    back, so a joint lost for a while does not drag in its stale position.
    """

    def __init__(self, config: OneEuroConfig | None = None) -> None:
        self.config = config or OneEuroConfig()
        self._x: FloatArray | None = None
        self._dx: FloatArray | None = None
        self._t: float | None = None

    def reset(self) -> None:
        self._x = self._dx = None
        self._t = None

    def __call__(self, t: float, x: npt.ArrayLike) -> FloatArray:
        xa = np.asarray(x, dtype=np.float64)
        if not np.isfinite(t):
            raise ValueError(f"timestamp must be finite, got {t}")
        if self._x is None or self._x.shape != xa.shape or self._t is None:
            self._x, self._dx, self._t = xa.copy(), np.zeros_like(xa), float(t)
            return xa.copy()
        dt = float(t) - self._t
        if dt <= 0.0:
            raise ValueError(f"timestamps must increase (dt = {dt} s)")
        c = self.config
        fresh = ~np.isfinite(self._x) & np.isfinite(xa)
        prev = np.where(fresh, xa, self._x)
        dx_raw = (xa - prev) / dt
        a_d = _alpha(c.d_cutoff_hz, dt)
        dx = np.where(fresh, 0.0, self._dx + a_d * (dx_raw - self._dx))
        cutoff = c.min_cutoff_hz + c.beta * np.abs(dx)
        out = prev + _alpha(cutoff, dt) * (xa - prev)
        self._x, self._dx, self._t = out, np.where(np.isfinite(dx), dx, 0.0), float(t)
        return out.copy()


def one_euro_series(
    t: npt.ArrayLike, x: npt.ArrayLike, config: OneEuroConfig | None = None
) -> FloatArray:
    """Filter a whole recording x (N, ...) sampled at times t (N,)."""
    ta = np.asarray(t, dtype=np.float64)
    xa = np.asarray(x, dtype=np.float64)
    if ta.ndim != 1 or xa.shape[:1] != ta.shape:
        raise ValueError(f"t {ta.shape} and x {xa.shape} do not match")
    f = OneEuroFilter(config)
    return np.stack([f(float(ti), xi) for ti, xi in zip(ta, xa, strict=True)])


def filter_skeleton(f: OneEuroFilter, skeleton: Skeleton) -> Skeleton:
    """One filter step on a single-frame skeleton (timestamp taken from it)."""
    if skeleton.batch_shape:
        raise ValueError("filter_skeleton takes one frame; use one_euro_series for recordings")
    return replace(skeleton, positions=f(float(skeleton.timestamp), skeleton.positions))


@dataclass(frozen=True)
class BoneLengthReport:
    """Relative length errors (measured / calibrated - 1) before enforcement."""

    upper_arm: FloatArray
    lower_arm: FloatArray


def enforce_bone_lengths(
    skeleton: Skeleton, arm: Arm, lengths: Mapping[str, float]
) -> tuple[Skeleton, BoneLengthReport]:
    """Put the elbow and wrist of ``arm`` at the calibrated distances a, b along the
    measured directions (shoulder -> elbow, elbow -> wrist).

    ``lengths`` = {"upper_arm": a, "lower_arm": b} in metres.  Angles are unchanged (the
    directions are kept); what changes is the wrist position used downstream, e.g. when
    the forearm IMU reconstructs a lost hand.  The report tells how far off the camera
    was, for the plausibility check.
    """
    # Scalars, or one length per frame (learnt online: SegmentLengthLearner).
    a = np.asarray(lengths["upper_arm"], dtype=np.float64)[..., None]
    b = np.asarray(lengths["lower_arm"], dtype=np.float64)[..., None]
    if not (np.all(a > 0) and np.all(b > 0)):
        raise ValueError(f"segment lengths must be positive, got a={a}, b={b}")
    p = skeleton.positions.copy()
    i_s, i_e, i_w = (JOINT_INDEX[f"{arm}_{j}"] for j in ("shoulder", "elbow", "wrist"))
    up = p[..., i_e, :] - p[..., i_s, :]
    fo = p[..., i_w, :] - p[..., i_e, :]
    nu = np.linalg.norm(up, axis=-1, keepdims=True)
    nf = np.linalg.norm(fo, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        elbow = p[..., i_s, :] + a * up / nu
        p[..., i_w, :] = elbow + b * fo / nf
    p[..., i_e, :] = elbow
    report = BoneLengthReport(upper_arm=(nu / a - 1.0)[..., 0],
                              lower_arm=(nf / b - 1.0)[..., 0])
    return replace(skeleton, positions=p), report


class SegmentLengthLearner:
    """The person's own upper- and lower-arm lengths, learnt online and robustly: the
    median of the last ``window`` finite measurements of each segment.

    Used instead of a calibration's lengths when there is no calibration (adult averages
    refused 8-11 % of the frames of a real Azure Kinect recording as implausible): the
    median ignores a minority of bad frames (a joint that jumps for a few frames) and
    follows the tracker's own bias.  ``update`` is called once per skeleton frame, in
    order; both stream scorers and ``score_recording`` use this one class.
    """

    def __init__(self, a0: float, b0: float, window: int = 150) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        # each segment: its last measurements in arrival order, and the same sorted
        # (the median read off it; sorting 150 values every frame cost ~3 us a segment)
        self._ua: tuple[deque[float], list[float]] = (deque(), [])
        self._lo: tuple[deque[float], list[float]] = (deque(), [])
        self.window = window
        self.a, self.b = float(a0), float(b0)

    @staticmethod
    def _push(buf: tuple[deque[float], list[float]], v: float, window: int) -> float | None:
        if not math.isfinite(v) or v <= 0.0:
            return None
        order, srt = buf
        order.append(v)
        insort(srt, v)
        if len(order) > window:
            del srt[bisect_left(srt, order.popleft())]
        n = len(srt)
        i = n // 2
        # statistics.median's own arithmetic: the middle value, or the mean of the two
        return srt[i] if n % 2 else (srt[i - 1] + srt[i]) / 2

    def update(self, upper: float, lower: float) -> tuple[float, float]:
        """Feed one frame's measured lengths (m; NaN when not seen); returns (a, b)."""
        m = self._push(self._ua, upper, self.window)
        if m is not None:
            self.a = m
        m = self._push(self._lo, lower, self.window)
        if m is not None:
            self.b = m
        return self.a, self.b
