"""``ergoglove conformance --port PORT``: the conformance kit (ergoglove.conformance)."""

from ..conformance import register

__all__ = ["register"]
