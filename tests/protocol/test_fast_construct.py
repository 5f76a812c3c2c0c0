"""The hot path's objects (built through slot descriptors) are the ordinary objects."""

from __future__ import annotations

import dataclasses

import pytest

from ergoglove.protocol import Sample, SampleSensor
from ergoglove.protocol.messages import parse_sample
from ergoglove.stream import SampleTracker
from ergoglove.stream.types import GloveSample, SensorReading


def _sample() -> Sample:
    return Sample(7, 123_456, (SampleSensor((16000, -5, 300, -2000), 0xFC, 1),
                               SampleSensor((-16384, 1, 2, 3), 0x3F, 5)))


def test_parse_sample_builds_the_same_frozen_sample() -> None:
    ref = _sample()
    got = parse_sample(ref.body())
    assert type(got) is Sample and all(type(s) is SampleSensor for s in got.sensors)
    assert got == ref and hash(got) == hash(ref) and repr(got) == repr(ref)
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.seq = 1  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.hand.flags = 0  # type: ignore[misc]


def test_tracker_builds_the_same_frozen_glove_sample() -> None:
    s = _sample()
    g = SampleTracker().add(s, 5.0)
    h, f = s.sensors
    ref = GloveSample(7, 7, 123_456, 5.0,
                      SensorReading(tuple(v / 16384 for v in h.quat), 0xFC, 1),  # type: ignore[arg-type]
                      SensorReading(tuple(v / 16384 for v in f.quat), 0x3F, 5),  # type: ignore[arg-type]
                      0, s)
    assert type(g) is GloveSample and type(g.hand) is SensorReading
    assert g == ref and hash(g) == hash(ref) and repr(g) == repr(ref)
    assert g.hand.valid and g.forearm.valid and g.forearm.fault is False
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.gap = 3  # type: ignore[misc]
