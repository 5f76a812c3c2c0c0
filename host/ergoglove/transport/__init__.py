"""Byte transports behind one interface, picked by URL.

``open_transport("replay:rec.bin")`` replays a recording; a registered scheme
(``register_backend``, e.g. a later CAN backend) uses its factory; anything else goes to
pyserial's ``serial_for_url`` (``/dev/ttyACM0``, ``COM3``, ``socket://``, ``loop://``,
``rfc2217://``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from .base import NotConnectedError, PlaybackTransport, Transport, TransportError
from .handed import HandedTransport
from .replay import ReplayTransport
from .serial import DEFAULT_BAUDRATE, PortInUseError, SerialTransport

TransportFactory = Callable[..., Transport]
_BACKENDS: dict[str, TransportFactory] = {}
#: schemes whose backend registers itself when its module is imported, done on first use
#: (as python-can's interface table): python-can is not loaded by every command's start-up
_LAZY_BACKENDS = {"can": "ergoglove.canbus", "canlog": "ergoglove.canbus"}


def register_backend(scheme: str, factory: TransportFactory) -> None:
    """Make ``open_transport("SCHEME:...")`` call ``factory(url, **kwargs)``."""
    _BACKENDS[scheme.lower()] = factory


def _replay_factory(url: str, **kwargs: Any) -> Transport:
    return ReplayTransport.from_url(url)


register_backend("replay", _replay_factory)


def create_transport(url: str, **kwargs: Any) -> Transport:
    """A transport for ``url``, not yet opened."""
    if not url:
        raise TransportError("empty port URL")
    scheme = url.split(":", 1)[0].lower() if ":" in url else ""
    factory = _BACKENDS.get(scheme)
    if factory is None and scheme in _LAZY_BACKENDS:
        importlib.import_module(_LAZY_BACKENDS[scheme])
        factory = _BACKENDS.get(scheme)
    if factory is not None:
        return factory(url, **kwargs)
    return SerialTransport(url, **kwargs)


def open_transport(url: str, **kwargs: Any) -> Transport:
    """A transport for ``url``, opened (raises TransportError if it cannot be)."""
    t = create_transport(url, **kwargs)
    t.open()
    return t


__all__ = ["DEFAULT_BAUDRATE", "HandedTransport", "NotConnectedError", "PlaybackTransport",
           "PortInUseError", "ReplayTransport", "SerialTransport",
           "Transport", "TransportError", "create_transport", "open_transport",
           "register_backend"]
