"""The reader registry: which module reads a file, told by its content, never its name.

:data:`READERS` maps a format name to a :class:`Reader`.  :func:`sniff` shows each
reader the first bytes of a file (after gzip/bzip2/zip decompression, see
:func:`mavpost.formats._io.read_head`) and returns the first that claims it;
:func:`open_file` reads one file as what it is (log, solutions, header facts);
:func:`open_log` reads the files of one flight and merges them into one
:class:`~mavpost.log.FlightLog`.

Readers are imported only when first used, and format modules never import each other
(only the helpers ``_io``, ``navmsg`` and :mod:`mavpost.fileio`), so adding a format is one
:func:`register` call.  Order matters: binary formats with magic bytes come first,
text formats that are recognised by their header line last.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mavpost.errors import FormatError
from mavpost.formats.notes import with_cut_note
from mavpost.log import FlightLog, NavSolution, merge_logs

HEAD_BYTES = 4096
"""How many (decompressed) bytes each sniffer sees."""


@dataclass(frozen=True)
class Reader:
    """One input format.

    Attributes:
        name: short format name (``"rinex"``, ``"mcap"``, ...).
        description: what it is, for messages (``"RINEX 2/3 obs/nav"``).
        sniff: ``sniff(path, head) -> bool``; ``head`` is up to :data:`HEAD_BYTES` of the
            decompressed start of the file.  Must not raise for foreign content.
        read: ``read(path) -> FlightLog``.
        read_all: optional ``read_all(path) -> (FlightLog, {key: NavSolution})`` for
            formats that also hold solutions (MCAP, solution CSV).
        header: optional ``header(path) -> dict | None``: JSON-able header facts as the
            file states them (e.g. a RINEX observation header), for ``inspect``.
        sniff_with: optional ``sniff_with(path, head, options) -> bool`` used instead of
            ``sniff`` when reader options are given for this format (a mapping given on
            the command line can make a file readable that its content alone does not
            identify, e.g. an IMU CSV).  Readers that take options accept them as keyword
            arguments of ``read``/``read_all`` (see :func:`open_log`).
    """

    name: str
    description: str
    sniff: Callable[[Path, bytes], bool]
    read: Callable[[Path], FlightLog]
    read_all: Callable[[Path], tuple[FlightLog, dict[str, NavSolution]]] | None = None
    header: Callable[[Path], Mapping[str, Any] | None] | None = None
    sniff_with: Callable[[Path, bytes, Mapping[str, Any]], bool] | None = None


ReaderOptions = Mapping[str, Mapping[str, Any]]
"""Options for readers by format name, passed as keyword arguments to its ``read``, e.g.
``{"imu_csv": {"mapping": ImuCsvMapping(...)}, "rosbag": {"topics": {"imu": "/imu"}}}``."""


@dataclass(frozen=True)
class Opened:
    """One file read by :func:`open_file`.

    Attributes:
        path: the file.
        format: the name of the reader that read it.
        log: its log (empty channels for a solution file).
        solutions: the solutions it holds, by key.
        header: header facts (see :attr:`Reader.header`), or None.
    """

    path: Path
    format: str
    log: FlightLog
    solutions: Mapping[str, NavSolution] = field(default_factory=dict)
    header: Mapping[str, Any] | None = None


READERS: dict[str, Reader] = {}


def register(reader: Reader, *, before: str | None = None) -> None:
    """Add (or replace) a reader; ``before`` puts it ahead of the named reader."""
    READERS.pop(reader.name, None)
    if before is None or before not in READERS:
        READERS[reader.name] = reader
        return
    items = list(READERS.items())
    READERS.clear()
    for name, r in items:
        if name == before:
            READERS[reader.name] = reader
        READERS[name] = r


def _lazy(module: str, attr: str) -> Callable[..., Any]:
    """A function that imports ``module`` on first call and calls its ``attr``."""

    def call(*args: Any, **kwargs: Any) -> Any:
        return getattr(importlib.import_module(module), attr)(*args, **kwargs)

    call.__name__ = attr
    call.__qualname__ = f"{module}.{attr}"
    return call


def _head(path: Path) -> bytes:
    from mavpost.formats._io import read_head

    return read_head(path, HEAD_BYTES)


def _check_file(path: Path) -> None:
    if not path.exists():
        raise FormatError(path, "", "no such file or directory")
    if not path.is_file():
        raise FormatError(path, "", "not a regular file")


def sniff(path: str | Path, options: ReaderOptions | None = None) -> str | None:
    """The name of the first reader that claims ``path``, or None.

    A reader with options in ``options`` (and a ``sniff_with``) is asked with them.
    """
    p = Path(path)
    _check_file(p)
    head = _head(p)
    if not head:
        return None
    for reader in READERS.values():
        opts = (options or {}).get(reader.name)
        if opts and reader.sniff_with is not None:
            if reader.sniff_with(p, head, opts):
                return reader.name
        elif reader.sniff(p, head):
            return reader.name
    return None


def _unknown(path: Path) -> FormatError:
    head = _head(path)
    if not head:
        return FormatError(path, "", "empty file")
    from mavpost.formats.signatures import unknown_message

    known = ", ".join(r.description for r in READERS.values())
    return FormatError(path, "byte 0", unknown_message(head, known))


@dataclass(frozen=True)
class Expanded:
    """Files named on a command line, folders listed.

    Attributes:
        files: ``(path, format name)`` of every file to read, in order.
        skipped: files inside listed folders that no reader claims.
    """

    files: tuple[tuple[Path, str], ...]
    skipped: tuple[Path, ...] = ()


def expand_paths(paths: Sequence[str | Path],
                 options: ReaderOptions | None = None) -> Expanded:
    """Resolve files and folders to the files to read and their formats.

    A folder stands for the files in it (not recursive; hidden files skipped), sorted by
    name; files in it that no reader claims are skipped and listed.  A file named
    directly must be readable.

    Raises:
        FormatError: a missing path, a named file of unknown format, or a folder with
            no readable file.
    """
    files: list[tuple[Path, str]] = []
    skipped: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            found = 0
            for child in sorted(p.iterdir()):
                if child.name.startswith(".") or not child.is_file():
                    continue
                try:
                    name = sniff(child, options)
                except FormatError:  # e.g. a multi-file zip (.npz) beside the logs
                    name = None
                if name is None:
                    skipped.append(child)
                else:
                    files.append((child, name))
                    found += 1
            if not found:
                listed = ", ".join(c.name for c in skipped if c.parent == p) or "none"
                subs = sum(1 for c in p.iterdir() if c.is_dir() and not c.name.startswith("."))
                inner = (f"; its {subs} sub-folder{'s' if subs > 1 else ''} are not searched, "
                         "name them") if subs else ""
                raise FormatError(p, "", f"no file in this folder is a log mavpost reads "
                                  f"(files: {listed}{inner})")
            continue
        name = sniff(p, options)
        if name is None:
            raise _unknown(p)
        files.append((p, name))
    return Expanded(tuple(files), tuple(skipped))


def open_file(path: str | Path, format: str | None = None,
              options: ReaderOptions | None = None) -> Opened:
    """Read one file as what it is: its log, its solutions and its header facts.

    Args:
        path: the file.
        format: the reader to use; sniffed from the content when None.
        options: reader options by format name (:data:`ReaderOptions`).
    Raises:
        FormatError: unknown format, or what the reader raises for a broken file.
    """
    p = Path(path)
    name = format or sniff(p, options)
    if name is None:
        raise _unknown(p)
    reader = READERS[name]
    kw = dict((options or {}).get(name) or {})
    if reader.read_all is not None:
        log, sols = reader.read_all(p, **kw)
    else:
        log, sols = reader.read(p, **kw), {}
    log = with_cut_note(p, log)
    header = reader.header(p) if reader.header is not None else None
    return Opened(p, name, log, sols, header)


def open_log(paths: Sequence[str | Path], options: ReaderOptions | None = None, *,
             mixed_receivers: bool = False) -> FlightLog:
    """Read the files (and folders) of one flight into one FlightLog.

    Each file is sniffed and read by its reader; the logs are merged with
    :func:`mavpost.log.merge_logs`.  Solutions stored in MCAP files are not part of
    a FlightLog (use :func:`open_file`); a solution CSV becomes the log's reference.
    Files skipped in folders are listed in ``meta.extra["skipped_files"]``.  ``options``
    (:data:`ReaderOptions`) go to the readers they name as keyword arguments.  What the
    readers had to skip or assume is in ``meta.extra["warnings"]`` (one line each).
    ``mixed_receivers``: see :func:`~mavpost.log.merge_logs`.

    Raises:
        FormatError: see :func:`expand_paths` and the readers.
        DataError: observations of different receivers (see :func:`merge_logs`).
    """
    exp = expand_paths(paths, options)
    logs = [with_cut_note(p, READERS[name].read(p, **dict((options or {}).get(name) or {})))
            for p, name in exp.files]
    log = merge_logs(logs, mixed_receivers=mixed_receivers)
    if exp.skipped:
        extra = {**log.meta.extra, "skipped_files": [str(s) for s in exp.skipped]}
        log = log.replace(meta=dataclasses.replace(log.meta, extra=extra))
    return log


# --- the formats ---------------------------------------------------------------------------

register(Reader(
    "mcap", "MCAP (mavpost container)",
    sniff=_lazy("mavpost.formats.mcap", "sniff"),
    read=_lazy("mavpost.formats.mcap", "read"),
    read_all=_lazy("mavpost.formats.mcap", "read_mcap"),
))
register(Reader(
    "rinex", "RINEX 2/3 obs or nav (plain, compressed or Hatanaka)",
    sniff=_lazy("mavpost.formats.rinex", "sniff"),
    read=_lazy("mavpost.formats.rinex", "read"),
    header=_lazy("mavpost.formats.rinex", "header_facts"),
))
register(Reader(
    "ubx", "u-blox UBX",
    sniff=_lazy("mavpost.formats.ubx", "sniff"),
    read=_lazy("mavpost.formats.ubx", "read"),
))
register(Reader(
    "solution_csv", "solution CSV",
    sniff=_lazy("mavpost.formats.solution_csv", "sniff"),
    read=_lazy("mavpost.formats.solution_csv", "read"),
    read_all=_lazy("mavpost.formats.solution_csv", "read_all"),
))
register(Reader(
    "rtklib_pos", "RTKLIB solution (.pos)",
    sniff=_lazy("mavpost.formats.rtklib_pos", "sniff"),
    read=_lazy("mavpost.formats.rtklib_pos", "read"),
    read_all=_lazy("mavpost.formats.rtklib_pos", "read_all"),
))
register(Reader(
    "imu_csv", "IMU CSV (with a column mapping or an RTKLIB .tag time-tag file)",
    sniff=_lazy("mavpost.formats.imu_csv", "sniff"),
    read=_lazy("mavpost.formats.imu_csv", "read"),
    sniff_with=_lazy("mavpost.formats.imu_csv", "sniff_with"),
))
register(Reader(
    "rosbag", "ROS 1 bag or ROS 2 bag/MCAP",
    sniff=_lazy("mavpost.formats.rosbag", "sniff"),
    read=_lazy("mavpost.formats.rosbag", "read"),
), before="mcap")
register(Reader(
    "ulog", "PX4 ULog",
    sniff=_lazy("mavpost.formats.ulog", "sniff"),
    read=_lazy("mavpost.formats.ulog", "read"),
    read_all=_lazy("mavpost.formats.ulog", "read_all"),
), before="rosbag")
register(Reader(
    "dataflash", "ArduPilot DataFlash log (.bin)",
    sniff=_lazy("mavpost.formats.dataflash", "sniff"),
    read=_lazy("mavpost.formats.dataflash", "read"),
    read_all=_lazy("mavpost.formats.dataflash", "read_all"),
), before="rosbag")
register(Reader(
    "novatel", "NovAtel ASCII log (INSPVA, INSPVAX, BESTPOS)",
    sniff=_lazy("mavpost.formats.novatel", "sniff"),
    read=_lazy("mavpost.formats.novatel", "read"),
))
register(Reader("carmen", "CARMEN log (FLASER/ROBOTLASER1)", sniff=_lazy(
    "mavpost.formats.carmen", "sniff"), read=_lazy("mavpost.formats.carmen", "read")))
