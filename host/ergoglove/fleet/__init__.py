"""Many stations over Zenoh: each station publishes its session under
``ergoglove/<site>/<station>/...``; one fleet service watches a whole site
(docs/fleet.md)."""

from .ledger import Ledger, RangeSet, Shifts
from .protocol import FORMAT, VERSION, Envelope, PayloadError, decode
from .zconfig import Security, make_config, station_acl

__all__ = ["FORMAT", "VERSION", "Envelope", "Ledger", "PayloadError", "RangeSet",
           "Security", "Shifts", "decode", "make_config", "station_acl"]
