"""The glove stream's sample type: one SAMPLE, unwrapped and in physical units."""

from __future__ import annotations

from dataclasses import dataclass

from ..protocol.messages import Flag, Sample

# Plain ints: an IntFlag ``&`` builds an enum member per test, and ``valid`` is asked of
# every sample by the pipeline.
_VALID, _FAULT = int(Flag.VALID), int(Flag.FAULT)
_RESET_SEEN, _CONFIGURING = int(Flag.RESET_SEEN), int(Flag.CONFIGURING)


@dataclass(frozen=True, slots=True)
class Calibration:
    """CALIB_STAT split into its subsystems, each 0 (uncalibrated) to 3 (fully)."""

    sys: int
    gyr: int
    acc: int
    mag: int

    @classmethod
    def from_byte(cls, b: int) -> Calibration:
        return cls((b >> 6) & 3, (b >> 4) & 3, (b >> 2) & 3, b & 3)


@dataclass(frozen=True, slots=True)
class SensorReading:
    """One sensor in one sample. ``quat`` is (w, x, y, z) as floats, raw / 16384; when
    ``valid`` is false the quaternion and calibration are zeros and must be ignored."""

    quat: tuple[float, float, float, float]
    calib_stat: int
    flags: int

    @property
    def valid(self) -> bool:
        return bool(self.flags & _VALID)

    @property
    def fault(self) -> bool:
        return bool(self.flags & _FAULT)

    @property
    def reset_seen(self) -> bool:
        return bool(self.flags & _RESET_SEEN)

    @property
    def configuring(self) -> bool:
        return bool(self.flags & _CONFIGURING)

    @property
    def calib(self) -> Calibration:
        return Calibration.from_byte(self.calib_stat)


@dataclass(frozen=True, slots=True)
class GloveSample:
    """A decoded sample.

    ``seq``: the 16-bit wire sequence number; ``index``: the same, unwrapped (counts past
    65535; restarts with the device). ``t_us``: device time in microseconds, unwrapped past
    2^32. ``host_time``: ``time.monotonic()`` when the bytes were read. ``gap``: samples
    missing just before this one according to ``seq``. ``raw``: the wire message.
    """

    seq: int
    index: int
    t_us: int
    host_time: float
    hand: SensorReading
    forearm: SensorReading
    gap: int
    raw: Sample

    @property
    def sensors(self) -> tuple[SensorReading, SensorReading]:
        return (self.hand, self.forearm)

    @property
    def device_time(self) -> float:
        """Device time in seconds (unwrapped)."""
        return self.t_us * 1e-6

    def to_json(self) -> dict[str, object]:
        def sensor(s: SensorReading) -> dict[str, object]:
            c = s.calib
            return {"quat": list(s.quat), "valid": s.valid, "flags": s.flags,
                    "calib": {"sys": c.sys, "gyr": c.gyr, "acc": c.acc, "mag": c.mag}}
        return {"seq": self.seq, "index": self.index, "t_us": self.t_us,
                "host_time": self.host_time, "gap": self.gap,
                "hand": sensor(self.hand), "forearm": sensor(self.forearm)}
