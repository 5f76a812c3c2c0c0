"""The glove on a CAN bus (protocol/SPEC.md section 7), on python-can.

Importing this package registers the ``can://`` and ``canlog:`` schemes with
``ergoglove.transport.open_transport``.
"""

from __future__ import annotations

from typing import Any

from ergoglove.transport import Transport, register_backend

from .codec import CanCounters, CanDecoder, can_id, command_frames, restore_w
from .transport import DEFAULT_NODE, CanLogTransport, CanTransport

# Serial-only options that callers pass to every transport (``baudrate``) mean nothing on
# a CAN bus and are dropped here rather than handed to python-can.
_SERIAL_ONLY = ("baudrate",)


def _live(url: str, **kwargs: Any) -> Transport:
    for k in _SERIAL_ONLY:
        kwargs.pop(k, None)
    return CanTransport.from_url(url, **kwargs)


def _log(url: str, **kwargs: Any) -> Transport:
    for k in _SERIAL_ONLY:
        kwargs.pop(k, None)
    return CanLogTransport.from_url(url, **kwargs)


register_backend("can", _live)
register_backend("canlog", _log)


def parse_can_spec(spec: str) -> tuple[str | None, str | None]:
    """``INTERFACE:CHANNEL`` (as in ``--can slcan:/dev/ttyACM0``) -> (interface, channel).

    Either part may be empty to leave it to python-can's configuration."""
    interface, _, channel = spec.partition(":")
    return interface or None, channel or None


__all__ = ["DEFAULT_NODE", "CanCounters", "CanDecoder", "CanLogTransport", "CanTransport",
           "can_id", "command_frames", "parse_can_spec", "restore_w"]
