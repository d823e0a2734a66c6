"""One exception hierarchy for mavpost.

Every error a user can cause (a bad file, a bad option, a missing channel) is a
:class:`MavpostError`.  Messages are one line and say what went wrong, where
(file and line, byte offset or time) and what to do.  The command line turns
them into that line and a non-zero exit code; tracebacks only with ``--debug``.
"""

from __future__ import annotations

from pathlib import Path


class MavpostError(Exception):
    """Base class of every error mavpost raises on purpose."""

    exit_code = 1


class FormatError(MavpostError):
    """A file cannot be read: unknown format, truncated, garbled.

    Args:
        path: the file.
        where: the place in it, e.g. ``"line 1234"``, ``"byte 5678"`` or ``"t=…"``;
            empty when the whole file is at fault.
        what: what is wrong, and what to do about it.
    """

    exit_code = 2

    def __init__(self, path: str | Path, where: str, what: str) -> None:
        self.path = str(path)
        self.where = " ".join(where.split())
        self.what = " ".join(what.split())  # one line, whatever a library put in it
        where, what = self.where, self.what
        place = f"{self.path}, {where}" if where else self.path
        super().__init__(f"{place}: {what}")


class SchemaError(MavpostError):
    """A table lacks a column it needs or holds values of the wrong kind."""

    exit_code = 2


class ConfigError(MavpostError):
    """A configuration file or option is invalid."""

    exit_code = 2


class DataError(MavpostError):
    """The input is readable but cannot support the requested computation
    (no ephemeris for an epoch, no overlap with the reference, ...)."""

    exit_code = 3


