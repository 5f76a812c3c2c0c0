"""The fleet's compiled schema check gives the generic walk's verdict on every channel:
real messages of a session, and each of them broken in every place one field can be
(a key gone, an unknown key, a value of another type, NaN, infinity, an integer beyond
any float, an array one item longer or shorter)."""

from __future__ import annotations

import copy
import dataclasses
import json
from collections.abc import Iterator
from typing import Any

import pytest
from fleet_helpers import FakeZ, session_calls

from ergoglove.fleet import protocol as p
from ergoglove.fleet.schemacheck import compile_schema
from ergoglove.fleet.station import StationPublisher
from ergoglove.recording import schema as rs

_OTHER = [None, True, False, 0, -3, 1.5, float("inf"), float("-inf"), float("nan"),
          10**400, "x", "glove", "sensor_fault", [], [1.0, 2.0, 3.0], {}, {"a": 1}]


@pytest.fixture(scope="module")
def messages() -> dict[str, list[dict[str, Any]]]:
    """A few real messages of every channel, as a station publishes them."""
    z = FakeZ()
    s = StationPublisher(z, "plant", "s1", worker="w1")
    s._stop.set()  # no status/fault thread: what follows is published by hand
    for name, a, kw in session_calls()[:2000]:  # the cached session of the other tests
        getattr(s, name)(*a, **kw)
    s._fault("sensor_fault", True, "BNO055 fault: hand")  # raised, then cleared
    s._fault("sensor_fault", False)
    s.publish("status", s.status())
    by: dict[str, list[dict[str, Any]]] = {c: [] for c in p.CHANNELS}
    for d in z.out:
        env = json.loads(d)
        by[env["channel"]].append(env["msg"])
    out = {}
    for c, msgs in by.items():
        assert msgs, f"the session published no {c}"
        # the first, the last, and the ones of every other shape (invalid frames, ...)
        shapes: dict[str, dict[str, Any]] = {}
        for m in msgs:
            shapes.setdefault(json.dumps(_shape(m)), m)
        out[c] = [msgs[0], msgs[-1], *list(shapes.values())[:2]]
    return out


def _shape(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _shape(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_shape(x) for x in v[:1]]
    return type(v).__name__


def _mutations(v: Any) -> Iterator[Any]:
    """``v`` changed in one place, everywhere."""
    yield from (o for o in _OTHER if o != v or type(o) is not type(v))
    if isinstance(v, dict):
        for k in v:
            yield {kk: x for kk, x in v.items() if kk != k}
            for m in _mutations(v[k]):
                yield {**v, k: m}
        yield {**v, "unknown_key": 1}
    elif isinstance(v, list):
        yield [*v, copy.deepcopy(v[-1]) if v else 1.0]
        if v:
            yield v[:-1]
            for i, x in enumerate(v[:2]):
                for m in _mutations(x):
                    yield [*v[:i], m, *v[i + 1:]]


def _walk_ok(v: Any, schema: dict[str, Any]) -> bool:
    try:
        rs.validate(v, schema)
    except (rs.SchemaError, OverflowError):
        return False
    return True


@pytest.mark.parametrize("channel", p.CHANNELS)
def test_compiled_check_agrees_with_the_walk(channel: str,
                                             messages: dict[str, list[Any]]) -> None:
    schema = p.SCHEMAS[channel]
    check = compile_schema(schema)
    verdicts = {True: 0, False: 0}
    for msg in messages[channel]:
        assert check(msg) and _walk_ok(msg, schema)
        for m in _mutations(msg):
            want = _walk_ok(m, schema)
            assert check(m) is want, (channel, json.dumps(m, default=str)[:300])
            verdicts[want] += 1
    # both verdicts were exercised: the test could see either kind of disagreement
    assert verdicts[False] > 50 and verdicts[True] > 5, verdicts


def test_decode_refuses_what_json_loads_would_let_through() -> None:
    env = p.Envelope("plant", "s1", "w1", "b1", "fault", 3, 1.0,
                     {"t": 1.0, "kind": "sensor_fault", "active": True, "detail": "x"})
    good = env.encode()
    got = p.decode(p.key("plant", "s1", "fault"), good)
    assert got == env and repr(got) == repr(env)
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.seq = 4  # type: ignore[misc]
    bad = {
        "NaN": good.replace(b'"t":1.0', b'"t":NaN'),
        "Infinity": good.replace(b'"t":1.0', b'"t":Infinity'),
        "a double's overflow": good.replace(b'"t":1.0', b'"t":1e999'),
        "an integer beyond any float": good.replace(b'"t":1.0', b'"t":1' + b'0' * 400),
        "a lone surrogate": good.replace(b'"detail":"x"', b'"detail":"\\ud800"'),
        "not UTF-8": good.replace(b'"detail":"x"', b'"detail":"\xff"'),
        "a name ending in a newline": good.replace(b'"worker":"w1"',
                                                   b'"worker":"w1\\n"'),
        "a boolean version": good.replace(b'"v":1', b'"v":true'),
        "a boolean seq": good.replace(b'"seq":3', b'"seq":true'),
        "an infinite wall": good.replace(b'"wall":1.0', b'"wall":1e400'),
        "deep nesting": good.replace(b'"detail":"x"', b'"detail":' + b"[" * 5000
                                     + b"]" * 5000),
    }
    for what, data in bad.items():
        assert data != good, what
        with pytest.raises(p.PayloadError):
            p.decode(None, data)
            pytest.fail(what)


def test_a_refusal_names_the_field_as_the_walk_does() -> None:
    env = p.Envelope("plant", "s1", "w1", "b1", "fault", 3, 1.0,
                     {"t": 1.0, "kind": "sensor_fault", "active": "yes", "detail": "x"})
    with pytest.raises(p.PayloadError, match=r"^fault\.active: expected boolean"):
        p.decode(None, env.encode())


def test_unknown_keywords_are_not_compiled_silently() -> None:
    with pytest.raises(ValueError, match="pattern"):
        compile_schema({"type": "string", "pattern": "^a"})
