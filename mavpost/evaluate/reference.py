"""Reading solutions and references: any file the format registry reads that holds one.

A reference is a :class:`~mavpost.log.NavSolution` like any other: its attitude (NaN
when it has none: an RTK track) is that of its own IMU frame r, its ``config["point"]``
says which point its position is of (``"antenna"`` for an RTK track).  Read today:
mavpost solution CSV and MCAP (a log's ``/reference`` or a stored solution) and RTKLIB
``.pos``.

A new reference format (NovAtel, SBG, Applanix, …) plugs in at two places:

1. a reader in :mod:`mavpost.formats` registered with
   :func:`mavpost.formats.registry.register` whose ``read_all`` returns the reference as
   ``log.reference`` or among the solutions — then nothing here changes;
2. where the file needs more than that (a choice among several streams, a frame or
   time-scale convention of the vendor), a :data:`REFERENCE_ADAPTERS` entry for that
   format name: ``adapter(opened) -> NavSolution``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mavpost.errors import DataError
from mavpost.formats.registry import Opened, open_file
from mavpost.log import NavSolution

REFERENCE_ADAPTERS: dict[str, Callable[[Opened], NavSolution]] = {}
"""Format name → function picking the reference out of an opened file (see above)."""


def register_reference_adapter(format_name: str,
                               adapter: Callable[[Opened], NavSolution]) -> None:
    """Add (or replace) the reference adapter of a format."""
    REFERENCE_ADAPTERS[format_name] = adapter


def solutions_in(path: str | Path) -> dict[str, NavSolution]:
    """Every solution a file holds, by name: the stored solutions, else the log's
    reference (a solution CSV or .pos is read as a reference by the registry).

    Raises:
        FormatError: the file cannot be read.
        DataError: it holds no solution.
    """
    op = open_file(path)
    sols = dict(op.solutions)
    if not sols and op.log.reference is not None:
        sols[op.log.reference.name] = op.log.reference
    if not sols:
        raise DataError(f"{path}: holds no navigation solution (channels: "
                        f"{', '.join(op.log.channels()) or 'none'}); give a solution file "
                        "(solution CSV, MCAP with a solution, RTKLIB .pos)")
    return sols


def read_reference(path: str | Path) -> NavSolution:
    """The reference in a file: the format's adapter when it has one, else the log's
    reference, else the file's only solution.

    Raises:
        FormatError: the file cannot be read.
        DataError: no reference in it, or several solutions and none marked reference.
    """
    op = open_file(path)
    if op.format in REFERENCE_ADAPTERS:
        return REFERENCE_ADAPTERS[op.format](op)
    if op.log.reference is not None:
        return op.log.reference
    if len(op.solutions) == 1:
        return next(iter(op.solutions.values()))
    if op.solutions:
        raise DataError(f"{path}: holds several solutions ({', '.join(op.solutions)}) and "
                        "no reference; export the reference alone as a solution CSV")
    raise DataError(f"{path}: holds no reference solution; give the reference system's "
                    "file (solution CSV, MCAP with /reference, RTKLIB .pos)")
