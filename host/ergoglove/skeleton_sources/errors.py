"""Errors of the skeleton sources. Both are ``ValueError``s so that the command line
prints them as one line (cli.main turns ValueError into ``ergoglove: error: ...``)."""

from __future__ import annotations

__all__ = ["SkeletonFormatError", "SkeletonSourceError"]


class SkeletonSourceError(ValueError):
    """A source cannot be opened or read: bad spec, missing file, unsupported bag topic."""


class SkeletonFormatError(SkeletonSourceError):
    """A frame (line, row, datagram, bag message) is not valid; the message says where."""
