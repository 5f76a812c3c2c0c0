"""Spec strings -> sources: ``file:frames.jsonl``, ``rosbag:run.bag?topic=/tf``,
``udp://127.0.0.1:5005``, ``sim``, ...; backends register a factory per scheme.

A spec is ``SCHEME:TARGET[?key=value&...]`` (``udp://HOST:PORT`` is the URL form of
``udp:HOST:PORT``). A bare path is taken by its suffix (``.jsonl``/``.csv`` -> file,
``.bag`` or a directory with ``metadata.yaml`` -> rosbag).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from urllib.parse import parse_qsl

from .base import SkeletonSource, check_policy
from .errors import SkeletonSourceError

__all__ = ["Options", "open_source", "parse_spec", "register_backend", "schemes"]


class Options:
    """The ``?key=value`` options of a spec; a backend takes what it knows, and any
    option left over is an error naming the ones it accepts."""

    def __init__(self, spec: str, values: Mapping[str, str]) -> None:
        self.spec, self._values, self._used = spec, dict(values), set()

    def text(self, key: str, default: str | None = None) -> str | None:
        self._used.add(key)
        return self._values.get(key, default)

    def integer(self, key: str, default: int | None = None) -> int | None:
        v = self.text(key)
        if v is None:
            return default
        try:
            return int(v)
        except ValueError:
            raise SkeletonSourceError(f"{self.spec}: {key}: expected an integer, got {v!r}") \
                from None

    def number(self, key: str, default: float) -> float:
        v = self.text(key)
        if v is None:
            return default
        try:
            f = float(v)
        except ValueError:
            f = math.nan
        if not math.isfinite(f):
            raise SkeletonSourceError(f"{self.spec}: {key}: expected a number, got {v!r}")
        return f

    def done(self) -> None:
        extra = sorted(set(self._values) - self._used)
        if extra:
            raise SkeletonSourceError(
                f"{self.spec}: unknown option(s) {', '.join(extra)} "
                f"(accepted: {', '.join(sorted(self._used))})")


# factory(target, options, handedness) -> source; target is what follows "scheme:".
Factory = Callable[[str, Options, str], SkeletonSource]
_BACKENDS: dict[str, Factory] = {}
# Schemes whose backend lives outside this package: importing the module registers it
# (the simulated worker belongs to ergoglove.sim, which depends on much more).
_PROVIDERS: dict[str, str] = {"sim": "ergoglove.sim"}


def register_backend(scheme: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``scheme:...`` specs open with ``factory``. Used by ``ergoglove.sim`` for
    ``sim``; ``replace=True`` lets a test put in a stand-in."""
    if not scheme.isidentifier() or scheme != scheme.lower():
        raise ValueError(f"scheme must be a lower-case identifier, got {scheme!r}")
    if scheme in _BACKENDS and not replace:
        raise ValueError(f"skeleton source scheme {scheme!r} is already registered")
    _BACKENDS[scheme] = factory


def unregister_backend(scheme: str) -> None:
    _BACKENDS.pop(scheme, None)


def schemes() -> tuple[str, ...]:
    return tuple(sorted(set(_BACKENDS) | set(_PROVIDERS)))


def parse_spec(spec: str) -> tuple[str, str, dict[str, str]]:
    """-> (scheme, target, options)."""
    if not isinstance(spec, str) or not spec.strip():
        raise SkeletonSourceError("empty skeleton source spec")
    spec = spec.strip()
    body, sep, query = spec.partition("?")
    options: dict[str, str] = {}
    if sep:
        try:
            pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=True)
        except ValueError:
            raise SkeletonSourceError(f"{spec}: options must be key=value&key=value") from None
        for k, v in pairs:
            if k in options:
                raise SkeletonSourceError(f"{spec}: option {k} given twice")
            options[k] = v
    scheme, colon, target = body.partition(":")
    # One-letter "schemes" are Windows drive letters; no colon: a bare name or path.
    if not colon or len(scheme) == 1 or not scheme.isidentifier():
        return _guess(body, spec), body, options
    if target.startswith("//"):
        target = target[2:]
    return scheme.lower(), target, options


def _guess(path: str, spec: str) -> str:
    if path in _BACKENDS or path in _PROVIDERS:
        return path
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".jsonl", ".ndjson", ".csv"):
        return "file"
    if suffix == ".bag" or (p / "metadata.yaml").is_file():
        return "rosbag"
    raise SkeletonSourceError(
        f"{spec}: not a skeleton source; use one of "
        f"{', '.join(s + ':' for s in schemes())} (e.g. file:frames.jsonl, "
        "rosbag:run.bag?topic=/tf, udp://127.0.0.1:5005, sim)")


def open_source(spec: str, *, handedness: str | None = None) -> SkeletonSource:
    """A source for ``spec`` (not yet opened: use ``with open_source(spec) as src``).

    ``handedness`` is the default policy (from the configuration); a ``handedness=``
    option in the spec wins over it.
    """
    scheme, target, values = parse_spec(spec)
    if scheme not in _BACKENDS and scheme in _PROVIDERS:
        try:
            importlib.import_module(_PROVIDERS[scheme])
        except ImportError as e:
            raise SkeletonSourceError(
                f"{spec}: the {scheme!r} source is not available ({e})") from None
    factory = _BACKENDS.get(scheme)
    if factory is None:
        if scheme in _PROVIDERS:
            raise SkeletonSourceError(
                f"{spec}: the {scheme!r} source is not available: {_PROVIDERS[scheme]} "
                "did not register it")
        raise SkeletonSourceError(
            f"{spec}: unknown skeleton source {scheme!r}; use one of {', '.join(schemes())}")
    opts = Options(spec, values)
    policy = check_policy(opts.text("handedness", handedness or "raise") or "raise")
    up = opts.text("up")  # every source: world up x,y,z, or "standing" to estimate it
    source = factory(target, opts, policy)
    opts.done()
    if up is not None:
        source.set_world_up(up)
    return source


# ----------------------------------------------------------------------------- built-ins


def _file(target: str, o: Options, handedness: str) -> SkeletonSource:
    from .file import FileSource

    if not target:
        raise SkeletonSourceError("file: needs a path (file:frames.jsonl)")
    return FileSource(target, encoding=o.text("format"),
                      on_error=o.text("on_error", "raise"),  # type: ignore[arg-type]
                      speed=o.number("speed", 0.0), handedness=handedness,  # type: ignore[arg-type]
                      spec=o.spec)


def _rosbag(target: str, o: Options, handedness: str) -> SkeletonSource:
    from .rosbag import RosbagSource

    if not target:
        raise SkeletonSourceError("rosbag: needs a path (rosbag:run.bag?topic=/tf)")
    return RosbagSource(target, topic=o.text("topic"), user=o.integer("user"),
                        body=o.integer("body"),
                        labels=o.text("labels", "tracker"),  # type: ignore[arg-type]
                        on_error=o.text("on_error", "raise"),  # type: ignore[arg-type]
                        handedness=handedness, spec=o.spec)  # type: ignore[arg-type]


def _udp(target: str, o: Options, handedness: str) -> SkeletonSource:
    from .udp import DEFAULT_HOST, DEFAULT_PORT, UdpSource

    host, port = DEFAULT_HOST, DEFAULT_PORT
    if target:
        if target.startswith("["):  # [::1]:5005
            h, _, rest = target[1:].partition("]")
            host, p = h, rest.lstrip(":")
        else:
            h, _, p = target.rpartition(":") if ":" in target else (target, "", "")
            host = h or DEFAULT_HOST
        if p:
            try:
                port = int(p)
            except ValueError:
                raise SkeletonSourceError(f"{o.spec}: port must be a number, got {p!r}") \
                    from None
    return UdpSource(host, port, queue_size=o.integer("queue", 256) or 0,
                     handedness=handedness, spec=o.spec)  # type: ignore[arg-type]


def _mediapipe(target: str, o: Options, handedness: str) -> SkeletonSource:
    from .camera import MediapipeSource

    if not target:
        raise SkeletonSourceError("mediapipe: needs a camera index, a video or a folder "
                                  "(mediapipe:0, mediapipe:clip.mp4, mediapipe:images/)")
    return MediapipeSource(target, min_detection=o.number("min_detection", 0.5),
                           min_visibility=o.number("min_visibility", 0.5),
                           fps=o.number("fps", 30.0), handedness=handedness,  # type: ignore[arg-type]
                           spec=o.spec)


register_backend("file", _file)
register_backend("mediapipe", _mediapipe)
register_backend("rosbag", _rosbag)
register_backend("udp", _udp)
