"""The readers' warning channel: one line per thing a reader skipped or assumed.

Readers collect warnings as plain strings in ``meta.extra["warnings"]`` of the
:class:`~mavpost.log.FlightLog` they return; :func:`mavpost.log.merge_logs` joins them
and the command line prints them, one line each.  This module words the common ones
the same way for every format.
"""

from __future__ import annotations

from pathlib import Path

from mavpost.geo.time import datetime_from_gps, gps_from_unix


def gpst_text(t_gps_s: float) -> str:
    """A GPS time for messages: ``2025-08-28 17:32:55.226 GPST``."""
    return datetime_from_gps(t_gps_s, "gps").isoformat(" ", timespec="milliseconds") + " GPST"


def cut_warning(path: str | Path, byte: int, last_unix_ns: int | None, unit: str,
                what_was_read: str, *, last_gps_s: float | None = None) -> str:
    """The warning for a file that ends inside a ``unit`` (a record, chunk, frame, line).

    Args:
        path: the file.
        byte: where the incomplete unit starts.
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
