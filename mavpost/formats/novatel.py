"""NovAtel ASCII logs (``INSPVAA``, ``INSPVAXA``, ``BESTPOSA``) → :class:`~mavpost.log.FlightLog`.

The common output of a NovAtel SPAN reference system.  Written by hand: no maintained
Python library reads NovAtel ASCII logs.  Field lists from NovAtel's OEM7 / SPAN
documentation (the ROS ``novatel_oem7_msgs`` definitions mirror them); the shared data hold
no real NovAtel file, so the tests build their files from the same field lists.

A record is ``#NAMEA,port,sequence,idle,time status,week,seconds,receiver status,
reserved,version;field,field,...*crc`` with the CRC-32 of NovAtel's
``CalculateBlockCRC32`` (polynomial 0xEDB88320, initial value 0, no final inversion) over
the bytes between ``#`` and ``*``.

* ``INSPVAXA`` (preferred) or ``INSPVAA`` → the log's ``reference``: latitude,
  longitude, height (INSPVAX gives height above mean sea level plus the undulation,
  summed here to the ellipsoidal height; INSPVA gives the ellipsoidal height), north/east/up
  velocity (up → ``vd_mps = −up``), roll, pitch, azimuth (SPAN's vehicle-frame angles:
  roll about the forward axis, pitch about the right axis, azimuth clockwise from north,
  applied azimuth–pitch–roll, i.e. the 3-2-1 roll, pitch, yaw of the body FRD frame;
  yaw wrapped to (−π, π]), INSPVAX's standard deviations as 1σ, and the INS status.
  Time: INSPVA's own week and seconds; INSPVAX's header week and seconds (GPS time).
* ``BESTPOSA`` → ``receiver_pvt`` (height + undulation = ellipsoidal height; 1σ
  horizontal from the latitude/longitude σ; satellites used; the position type name in
  the extra column ``pos_type``).

A record whose CRC is wrong or whose fields do not parse is skipped and counted in a
warning with its line; a file cut inside its last record is read up to the record before
it (warning with byte and time).  Other NovAtel logs in the file are listed as not used.
"""

from __future__ import annotations

import re
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from mavpost.errors import FormatError
from mavpost.formats._io import open_bytes
from mavpost.formats.notes import cut_warning
from mavpost.geo.rotations import angle_wrap
from mavpost.geo.time import SECONDS_PER_WEEK
from mavpost.log import NAV_SOLUTION, RECEIVER_PVT, FlightLog, Metadata, NavSolution

_RECORD = re.compile(rb"^#([A-Z0-9_]+?)A,")
N_HEADER_FIELDS = 10
INSPVA_FIELDS = 12
INSPVAX_FIELDS = 23
BESTPOS_FIELDS = 21


def crc32(block: bytes) -> int:
    """NovAtel's block CRC-32 (polynomial 0xEDB88320, initial 0, no final inversion)."""
    return zlib.crc32(block, 0xFFFFFFFF) ^ 0xFFFFFFFF


def sniff(path: Path, head: bytes) -> bool:
    """True when the file starts with NovAtel ASCII records (``#NAMEA,...;...*crc``)."""
    lines = [ln for ln in head.split(b"\n")[:4] if ln.strip()]
    return bool(lines) and all(_RECORD.match(ln.strip()) and b";" in ln for ln in lines[:1])


def _split(line: bytes) -> tuple[str, list[str], list[str]] | None:
    """(log name, header fields, data fields) of a record whose CRC checks, else None."""
    body, star, crc = line.strip().rpartition(b"*")
    if not star or not body.startswith(b"#") or len(crc) != 8:
        return None
    try:
        if int(crc, 16) != crc32(body[1:]):
            return None
        head, semi, data = body[1:].decode("ascii").partition(";")
    except (ValueError, UnicodeDecodeError):
        return None
    if not semi:
        return None
    hdr = head.split(",")
    if len(hdr) != N_HEADER_FIELDS:
        return None
    name = hdr[0][:-1] if hdr[0].endswith("A") else hdr[0]  # INSPVAXA: INSPVAX in ASCII
    return name, hdr, data.split(",")


def _f(v: str) -> float:
    return float(v)


def read(path: str | Path) -> FlightLog:
    """Read a NovAtel ASCII log (module docstring).

    Raises:
        FormatError: no readable INSPVA/INSPVAX/BESTPOS record in the file.
    """
    p = Path(path)
    data = open_bytes(p)
    lines = data.split(b"\n")
    warnings: list[str] = []
    ends_cut = bool(data) and not data.endswith(b"\n")
    ref_rows: dict[str, list[tuple[float, ...]]] = {"INSPVAX": [], "INSPVA": []}
    pos_rows: list[tuple[Any, ...]] = []
    found: dict[str, int] = {}
    bad: list[int] = []
    offset = 0
    t_last: float | None = None
    for k, line in enumerate(lines):
        start, offset = offset, offset + len(line) + 1
        if not line.strip():
            continue
        if ends_cut and k == len(lines) - 1:
            warnings.append(cut_warning(p, start, None, "a NovAtel record",
                                        "read up to the last complete record",
                                        last_gps_s=t_last))
            break
        rec = _split(line)
        if rec is None:
            bad.append(k + 1)
            continue
        name, hdr, f = rec
        found[name] = found.get(name, 0) + 1
        try:
            t_hdr = int(hdr[5]) * SECONDS_PER_WEEK + float(hdr[6])
            if name == "INSPVA" and len(f) == INSPVA_FIELDS:
                t = int(f[0]) * SECONDS_PER_WEEK + _f(f[1])
                vals = [_f(x) for x in f[2:11]]
                ref_rows["INSPVA"].append((t, *vals[:3], np.nan, *vals[3:], *([np.nan] * 9)))
            elif name == "INSPVAX" and len(f) == INSPVAX_FIELDS:
                t = t_hdr
                v = [_f(x) for x in f[2:21]]
                # height above MSL + undulation = ellipsoidal height
                ref_rows["INSPVAX"].append((t, v[0], v[1], v[2] + v[3], np.nan, *v[4:10],
                                            *v[10:19]))
            elif name == "BESTPOS" and len(f) == BESTPOS_FIELDS:
                t = t_hdr
                lat, lon, hgt, und = (_f(x) for x in f[2:6])
                s_lat, s_lon, s_h = (_f(x) for x in f[7:10])
                pos_rows.append((t, lat, lon, hgt + und, s_lat, s_lon, s_h, int(f[14]),
                                 f[1], f[0]))
            else:
                continue
        except (ValueError, IndexError):
            bad.append(k + 1)
            continue
        t_last = t if t_last is None else max(t_last, t)
    if bad:
        warnings.append(f"{p}: {len(bad)} records with a wrong CRC or fields that do not parse "
                        f"were skipped (lines {', '.join(map(str, bad[:5]))}"
                        f"{', ...' if len(bad) > 5 else ''})")
    src = "INSPVAX" if ref_rows["INSPVAX"] else ("INSPVA" if ref_rows["INSPVA"] else "")
    if not src and not pos_rows:
        raise FormatError(p, "line 1", "no readable INSPVAA, INSPVAXA or BESTPOSA record "
                          f"(records found: {found or 'none'}); log those in ASCII")
    reference = None
    if src:
        a = np.asarray(ref_rows[src], dtype=np.float64)
        cols = {"t_gps_s": a[:, 0], "lat_rad": np.radians(a[:, 1]),
                "lon_rad": np.radians(a[:, 2]), "h_m": a[:, 3],
                "vn_mps": a[:, 5], "ve_mps": a[:, 6], "vd_mps": -a[:, 7],
                "roll_rad": np.radians(a[:, 8]), "pitch_rad": np.radians(a[:, 9]),
                "yaw_rad": angle_wrap(np.radians(a[:, 10]))}
        if src == "INSPVAX":
            cols.update({"pn_sigma_m": a[:, 11], "pe_sigma_m": a[:, 12],
                         "pd_sigma_m": a[:, 13], "vn_sigma_mps": a[:, 14],
                         "ve_sigma_mps": a[:, 15], "vd_sigma_mps": a[:, 16],
                         "roll_sigma_rad": np.radians(a[:, 17]),
                         "pitch_sigma_rad": np.radians(a[:, 18]),
                         "yaw_sigma_rad": np.radians(a[:, 19])})
        reference = NavSolution(NAV_SOLUTION.make(cols), "novatel_span",
                                {"source": f"NovAtel {src}", "point": "imu"})
    pvt = None
    if pos_rows:
        b = np.asarray([r[:8] for r in pos_rows], dtype=np.float64)
        pvt = RECEIVER_PVT.make({
            "t_gps_s": b[:, 0], "lat_rad": np.radians(b[:, 1]), "lon_rad": np.radians(b[:, 2]),
            "h_m": b[:, 3], "n_sat": b[:, 7].astype(np.int32),
            "h_acc_m": np.sqrt(0.5 * (b[:, 4] ** 2 + b[:, 5] ** 2)), "v_acc_m": b[:, 6],
            "pos_type": np.array([r[8] for r in pos_rows]),
            "sol_status": np.array([r[9] for r in pos_rows])})
    used = {}
    if src:
        used["reference"] = src
    if pos_rows:
        used["receiver_pvt"] = "BESTPOS"
    contents = {"found": found, "used": used,
                "not_used": {n: ("INSPVAX is used" if n == "INSPVA" and src == "INSPVAX"
                                 else "not read by mavpost") for n in found
                             if n not in used.values()}}
    meta = Metadata(receiver="NovAtel", sources=(str(p),),
                    extra={"format": "novatel", "contents": contents, "warnings": warnings})
    return FlightLog(receiver_pvt=pvt, reference=reference, meta=meta)
