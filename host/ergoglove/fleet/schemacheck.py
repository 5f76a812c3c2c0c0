"""A compiled form of the recording's schema check, for the fleet's receive path.

``recording.schema.validate`` walks a schema generically for every message: at 200
stations that walk was most of the fleet's cost per message (bench/bench_fleet.py).
:func:`compile_schema` turns one schema (the same subset: type, enum, properties,
required, additionalProperties, items, minItems, maxItems) into straight-line Python,
once, so checking a message is a run of ``type(x) is ...`` tests with no dictionary
look-ups in the schema. It gives only the verdict; the caller asks the generic walk for
the one-line reason when a message fails, so the error text is the recording's own and
the generic walk stays the reference (``tests/fleet/test_schemacheck.py`` compares the
two verdicts on every channel's messages and their mutations).

Same rules as the generic walk: a ``number`` is finite (NaN and Infinity are not JSON;
``json.loads`` still makes ``inf`` of ``1e999``) and not a boolean, an ``integer`` is
not a boolean, ``additionalProperties: false`` refuses unknown keys. The checks
``type(x) is int`` etc. are exact for what ``json.loads`` builds (no subclasses), which
is the only input: the fleet checks decoded wire bytes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from typing import Any

_MAXF = sys.float_info.max  # a number beyond it is not finite (inf, or an int too large)

# JSON type -> an expression true when ``{v}`` has that type
_TYPE_EXPR = {
    "object": "type({v}) is dict",
    "array": "type({v}) is list",
    "string": "type({v}) is str",
    "boolean": "type({v}) is bool",
    "null": "{v} is None",
    "integer": "type({v}) is int",
    # finite: NaN fails both comparisons, inf and ints beyond a float's range fail one
    "number": "((type({v}) is float or type({v}) is int) and -_MAXF <= {v} <= _MAXF)",
}

_KNOWN = {"type", "enum", "properties", "required", "additionalProperties", "items",
          "minItems", "maxItems", "title", "contentEncoding", "$schema"}


class _Gen:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.consts: dict[str, Any] = {"_MAXF": _MAXF}
        self._n = 0

    def name(self, prefix: str) -> str:
        self._n += 1
        return f"{prefix}{self._n}"

    def const(self, value: Any) -> str:
        n = self.name("_c")
        self.consts[n] = value
        return n

    def emit(self, depth: int, line: str) -> None:
        self.lines.append("    " * depth + line)

    def fail_unless(self, depth: int, cond: str) -> None:
        self.emit(depth, f"if not ({cond}): return False")

    def check(self, v: str, schema: Mapping[str, Any], depth: int) -> None:
        unknown = set(schema) - _KNOWN
        if unknown:
            raise ValueError(f"schema keywords {sorted(unknown)} are not compiled")
        t = schema.get("type")
        if t is not None:
            types_ = t if isinstance(t, list) else [t]
            self.fail_unless(depth, " or ".join(_TYPE_EXPR[x].format(v=v) for x in types_))
        if "enum" in schema:
            values = list(schema["enum"])
            if all(type(x) is str for x in values):
                # only a str equals a str: the set look-up never sees an unhashable value
                self.fail_unless(depth, f"type({v}) is str and {v} in "
                                        f"{self.const(frozenset(values))}")
            else:
                self.fail_unless(depth, f"{v} in {self.const(values)}")
        obj = any(k in schema for k in ("properties", "required", "additionalProperties"))
        arr = any(k in schema for k in ("items", "minItems", "maxItems"))
        if obj:
            self.emit(depth, f"if type({v}) is dict:")
            self._object(v, schema, depth + 1)
        if arr:
            self.emit(depth, f"{'elif' if obj else 'if'} type({v}) is list:")
            self._array(v, schema, depth + 1)

    def _object(self, v: str, schema: Mapping[str, Any], depth: int) -> None:
        props: Mapping[str, Any] = schema.get("properties", {})
        required = list(schema.get("required", ()))
        extra = schema.get("additionalProperties", True)
        self.emit(depth, "pass")
        if extra is False and set(required) == set(props):
            # every key named and required: one comparison of key sets
            self.fail_unless(depth, f"{v}.keys() == {self.const(frozenset(props))}")
        else:
            if required:
                self.fail_unless(depth, f"{self.const(frozenset(required))} <= {v}.keys()")
            if extra is False:
                self.fail_unless(depth, f"{v}.keys() <= {self.const(frozenset(props))}")
        for k, sub in props.items():
            x = self.name("x")
            if k in required:
                self.emit(depth, f"{x} = {v}[{k!r}]")
                self.check(x, sub, depth)
            else:
                self.emit(depth, f"if {k!r} in {v}:")
                self.emit(depth + 1, f"{x} = {v}[{k!r}]")
                self.check(x, sub, depth + 1)
        if isinstance(extra, Mapping):
            k, x = self.name("k"), self.name("x")
            known = self.const(frozenset(props))
            self.emit(depth, f"for {k}, {x} in {v}.items():")
            self.emit(depth + 1, f"if {k} in {known}: continue")
            self.check(x, extra, depth + 1)

    def _array(self, v: str, schema: Mapping[str, Any], depth: int) -> None:
        self.emit(depth, "pass")
        lo, hi = schema.get("minItems"), schema.get("maxItems")
        if lo is not None and lo == hi:
            self.fail_unless(depth, f"len({v}) == {int(lo)}")
        else:
            if lo is not None:
                self.fail_unless(depth, f"len({v}) >= {int(lo)}")
            if hi is not None:
                self.fail_unless(depth, f"len({v}) <= {int(hi)}")
        item = schema.get("items")
        if item is not None:
            x = self.name("x")
            self.emit(depth, f"for {x} in {v}:")
            self.check(x, item, depth + 1)


def compile_schema(schema: Mapping[str, Any], name: str = "check"
                   ) -> Callable[[Any], bool]:
    """``schema`` as a function of a ``json.loads`` value: True if it matches. The
    schema is trusted (ours); the generated code is built from it alone, never from a
    message. ValueError for a keyword the generic walk knows and this does not."""
    g = _Gen()
    g.check("v", schema, 1)
    src = "\n".join([f"def {name}(v):", *g.lines, "    return True"])
    ns: dict[str, Any] = dict(g.consts)
    exec(compile(src, f"<schema {name}>", "exec"), ns)  # noqa: S102 - our own schema
    fn = ns[name]
    fn.source = src  # for a reader who wants to see what runs
    return fn


__all__ = ["compile_schema"]
