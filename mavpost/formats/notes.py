"""The readers' warning channel: one line per thing a reader skipped or assumed.

Readers collect warnings as plain strings in ``meta.extra["warnings"]`` of the
:class:`~mavpost.log.FlightLog` they return; :func:`mavpost.log.merge_logs` joins them
and the command line prints them, one line each.  This module words the common ones
the same way for every format.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from mavpost.formats._io import take_cut_note
from mavpost.geo.time import datetime_from_gps, gps_from_unix
from mavpost.log import FlightLog


def gpst_text(t_gps_s: float) -> str:
    """A GPS time for messages: ``2025-08-28 17:32:55.226 GPST``."""
    return datetime_from_gps(t_gps_s, "gps").isoformat(" ", timespec="milliseconds") + " GPST"


def cut_warning(path: str | Path, byte: int | str, last_unix_ns: int | None, unit: str,
                what_was_read: str, *, last_gps_s: float | None = None) -> str:
    """The warning for a file that ends inside a ``unit`` (a record, chunk, frame, line).

    Args:
        path: the file.
        byte: where the incomplete unit starts (a number, or text such as
            ``"1234 of the expanded text"``).
        last_unix_ns: POSIX (UTC) time of the last complete data, ns, or None.
        unit: what was cut, with its article, e.g. ``"a ROS bag record"``.
        what_was_read: e.g. ``"read up to the last complete chunk"``.
        last_gps_s: the last complete data's GPS time instead of ``last_unix_ns``.
    """
    t = last_gps_s
    if t is None and last_unix_ns is not None:
        t = float(gps_from_unix(last_unix_ns * 1e-9))
    when = f" after {gpst_text(t)}" if t is not None else ""
    return (f"{path}: the file ends inside {unit} at byte {byte}{when} (cut off, e.g. by a "
            f"power loss); {what_was_read}")


def with_cut_note(path: str | Path, log: FlightLog) -> FlightLog:
    """``log`` with the warning of a cut compressed stream of ``path`` (left by
    :func:`mavpost.formats._io.open_bytes`: the reader saw only the text up to the cut)
    first among its warnings; ``log`` itself when the stream was whole."""
    note = take_cut_note(path)
    if note is None:
        return log
    extra = dict(log.meta.extra)
    extra["warnings"] = [note, *extra.get("warnings", [])]
    return log.replace(meta=dataclasses.replace(log.meta, extra=extra))


def cut_line_warning(path: str | Path, line_no: int, unit: str) -> str:
    """The warning for a text file whose last line (``line_no``, 1-based), a ``unit``
    such as ``"solution line"``, is cut off and was left out."""
    return (f"{path}: the file ends inside a {unit} at line {line_no} (cut off, e.g. by a "
            "power loss or a stopped copy); read up to the line before")


@contextlib.contextmanager
def captured_output() -> Iterator[list[str]]:
    """Collect what a library prints to stdout/stderr, also from compiled code (pymavlink's
    indexer prints every damaged header, pyulog its corruption notices), into the yielded
    list of lines, so a reader can turn it into warnings instead of noise."""
    lines: list[str] = []
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as tmp:
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            with contextlib.redirect_stdout(io.StringIO()) as o, \
                    contextlib.redirect_stderr(io.StringIO()) as e:
                yield lines
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            lines += (o.getvalue() + e.getvalue() + text).splitlines()
