"""RINEX observation and navigation files (2.10, 2.11, 3.0x; plain, gzip, Hatanaka CRX).

The public face of the RINEX format; the work is done in

* :mod:`mavpost.formats.rinex_obs` — the fast observation reader (hand-written for
  speed: a full 28 MB multi-GNSS day in about a second, where georinex needs ~20 s for
  its GPS part; numpy plus one cached numba pass over the bytes; Hatanaka CRX is
  expanded with the ``hatanaka`` package),
* :mod:`mavpost.formats.rinex_nav` — broadcast ephemerides of every system,
* :mod:`mavpost.formats.rinex_write` — RINEX 3.05 writers,
* :mod:`mavpost.formats.rinex_common` — header, lines and time-system helpers.

Functions: :func:`sniff`, :func:`read` (observation or navigation, told by the
header), :func:`read_obs`, :func:`read_nav`, :func:`read_obs_header`,
:func:`read_nav_header`, :func:`header_facts`, :func:`write_obs`, :func:`write_nav`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from mavpost.errors import FormatError
from mavpost.formats._io import is_crinex, read_until
from mavpost.formats.notes import with_cut_note
from mavpost.formats.rinex_nav import NavHeader, read_nav, read_nav_header
from mavpost.formats.rinex_obs import ObsHeader, read_obs, read_obs_header
from mavpost.formats.rinex_write import write_nav, write_obs
from mavpost.log import FlightLog

__all__ = [
    "NavHeader", "ObsHeader", "header_facts", "kind", "read", "read_nav", "read_nav_header",
    "read_obs", "read_obs_header", "sniff", "write_nav", "write_obs",
]

_NAV_TYPES_V2 = ("N", "G", "H")


def _version_line(head: bytes) -> str | None:
    """The RINEX VERSION / TYPE line of a (possibly compact) RINEX head, or None."""
    lines = head[:1024].split(b"\n", 4)
    if not lines:
        return None
    idx = 0
    if is_crinex(head):
        idx = 2  # CRINEX VERS / TYPE, CRINEX PROG / DATE, then the RINEX header
    if len(lines) <= idx:
        return None
    line = lines[idx].rstrip(b"\r").decode("latin-1")
    return line if line[60:80].strip() == "RINEX VERSION / TYPE" else None


def _classify(line: str) -> str | None:
    try:
        version = float(line[0:9])
    except ValueError:
        return None
    ftype = line[20:21].upper()
    if not 2.0 <= version < 5.0:
        return None
    if ftype == "O":
        return "obs"
    if ftype == "N" or (version < 3.0 and ftype in _NAV_TYPES_V2):
        return "nav"
    return None


def sniff(path: Path, head: bytes) -> bool:
    """True if ``head`` (the decompressed first bytes) starts a RINEX obs or nav file.

    Compact RINEX (CRINEX 1/3) heads are recognised too.  RINEX 4 files are claimed
    so that :func:`read` can say clearly that they are not supported.
    """
    line = _version_line(head)
    return line is not None and _classify(line) is not None


def kind(path: str | Path) -> str:
    """``"obs"`` or ``"nav"`` from the header of a RINEX file.

    Raises:
        FormatError: not a RINEX observation or navigation file.
    """
    p = Path(path)
    head = read_until(p, b"\n", 4096)
    if is_crinex(head):
        head = read_until(p, b"RINEX VERSION / TYPE", 1 << 16)
    line = _version_line(head)
    k = _classify(line) if line is not None else None
    if k is None:
        raise FormatError(p, "line 1", "not a RINEX observation or navigation file (no "
                          "RINEX VERSION / TYPE line of type O or N)")
    return k


def read(path: str | Path) -> FlightLog:
    """Read a RINEX observation or navigation file into a :class:`FlightLog`.

    See :func:`mavpost.formats.rinex_obs.read_obs` and
    :func:`mavpost.formats.rinex_nav.read_nav` for what each gives.  A compressed file
    cut off is read up to the cut (its last complete epoch or record), with warnings.
    """
    log = read_obs(path) if kind(path) == "obs" else read_nav(path)
    return with_cut_note(path, log)  # a cut gzip stream: read up to the cut


def header_facts(path: str | Path) -> dict[str, Any]:
    """What the header says, as plain JSON-able values (for ``mavpost inspect``).

    Observation files: the :class:`ObsHeader` fields plus ``"kind": "obs"``; navigation
    files: the :class:`NavHeader` fields plus ``"kind": "nav"``.
    """
    p = Path(path)
    if kind(p) == "obs":
        h: ObsHeader | NavHeader = read_obs_header(p)
        out = {"kind": "obs", **dataclasses.asdict(h)}
    else:
        h = read_nav_header(p)
        out = {"kind": "nav", **dataclasses.asdict(h)}
    return out

