"""Spec strings and the backend registry (the ``sim`` entry is filled from outside)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from skeleton_helpers import native

from ergoglove.ergonomics.skeleton import Skeleton
from ergoglove.skeleton_sources import (
    Options,
    SkeletonSource,
    SkeletonSourceError,
    open_source,
    parse_spec,
    register_backend,
    schemes,
)
from ergoglove.skeleton_sources.registry import unregister_backend


@pytest.mark.parametrize("spec, expected", [
    ("file:frames.jsonl", ("file", "frames.jsonl", {})),
    ("file:/a/b.csv?on_error=skip", ("file", "/a/b.csv", {"on_error": "skip"})),
    ("rosbag:run.bag?topic=/tf&user=2", ("rosbag", "run.bag", {"topic": "/tf", "user": "2"})),
    ("udp://127.0.0.1:5005", ("udp", "127.0.0.1:5005", {})),
    ("sim", ("sim", "sim", {})),
    ("frames.csv", ("file", "frames.csv", {})),
    ("C:/data/run.bag", ("rosbag", "C:/data/run.bag", {})),
])
def test_parse_spec(spec: str, expected: tuple[str, str, dict[str, str]]) -> None:
    assert parse_spec(spec) == expected


@pytest.mark.parametrize("spec, message", [
    ("", "empty"),
    ("cam:0", "unknown skeleton source 'cam'"),
    ("frames.txt", "not a skeleton source"),
    ("file:x.jsonl?a=1&a=2", "option a given twice"),
    ("file:x.jsonl?junk", "key=value"),
])
def test_bad_specs(spec: str, message: str) -> None:
    with pytest.raises(SkeletonSourceError, match=message):
        open_source(spec)


class Fixed(SkeletonSource):
    def __init__(self, spec: str, n: int, handedness: str) -> None:
        super().__init__(spec, handedness=handedness)  # type: ignore[arg-type]
        self._frames: Iterator[Skeleton] = iter([native(i / 30.0) for i in range(n)])

    def _open(self) -> None:
        pass

    def _close(self) -> None:
        pass

    def _recv(self, timeout: float | None) -> tuple[Skeleton, str] | None:
        sk = next(self._frames, None)
        if sk is None:
            self._end()
            return None
        return sk, f"{self.spec} frame"


def test_sim_is_registered_from_outside() -> None:
    from ergoglove.skeleton_sources import registry

    assert "sim" in schemes()
    # put back after: ergoglove.sim registers "sim" once, when it is first imported
    original = registry._BACKENDS.get("sim")

    def factory(target: str, o: Options, handedness: str) -> SkeletonSource:
        return Fixed(o.spec, o.integer("frames", 3) or 0, handedness)

    register_backend("sim", factory, replace=True)
    try:
        with open_source("sim?frames=4") as src:
            assert len(list(src)) == 4 and src.stats.frames == 4
        with pytest.raises(SkeletonSourceError, match="unknown option.*seed.*accepted: frames"):
            open_source("sim?seed=1")
        with pytest.raises(ValueError, match="already registered"):
            register_backend("sim", factory)
    finally:
        unregister_backend("sim")
        if original is not None:
            register_backend("sim", original)
    assert registry._BACKENDS.get("sim") is original


@pytest.mark.parametrize("provider, message", [
    ("ergoglove_no_such_provider", r"'sim' source is not available \(No module named"),
    ("json", r"'sim' source is not available: json did not register it"),
])
def test_sim_without_a_provider_is_a_clear_error(monkeypatch: pytest.MonkeyPatch,
                                                 provider: str, message: str) -> None:
    # Whether or not ergoglove.sim is importable here, a provider that cannot be imported
    # or that imports without registering gives one clear line (never a KeyError).
    from ergoglove.skeleton_sources import registry

    monkeypatch.setitem(registry._PROVIDERS, "sim", provider)
    monkeypatch.delitem(registry._BACKENDS, "sim", raising=False)
    with pytest.raises(SkeletonSourceError, match=message):
        open_source("sim")


def test_closed_source_cannot_reopen() -> None:
    src = Fixed("x", 1, "raise")
    with src:
        pass
    assert src.ended
    with pytest.raises(SkeletonSourceError, match="closed"):
        src.open()
