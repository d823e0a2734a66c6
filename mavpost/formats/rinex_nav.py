"""RINEX 2.10/2.11/3.0x navigation files → EPHEMERIS and GLONASS_EPHEMERIS tables.

Hand-written for the same reasons as the observation reader (:mod:`rinex_obs`); a
navigation file is small (a day of mixed broadcast records is ~25 000 lines), so a
plain Python pass over the records is fast enough (~0.1 s).

Records understood:

* RINEX 2 ``N`` (GPS), ``G`` (GLONASS), ``H`` (SBAS) files; RINEX 3 single-system and
  mixed (``M``) files with GPS LNAV, QZSS, Galileo (I/NAV and F/NAV; the data-source
  bits are kept as broadcast), BeiDou D1/D2, NavIC/IRNSS (all Keplerian, 8 lines) and
  GLONASS / SBAS state vectors (4 lines; RINEX 3.05 GLONASS records may carry a 5th).
* Header: ION ALPHA / ION BETA (RINEX 2), IONOSPHERIC CORR (RINEX 3) into
  ``FlightLog.iono``; LEAP SECONDS, TIME SYSTEM CORR, DELTA-UTC, CORR TO SYSTEM TIME
  into ``meta.extra``.  RINEX 4 files are refused with a clear message.

Times (all converted to continuous GPS seconds with :mod:`mavpost.geo.time`):

* GPS, QZSS, Galileo, NavIC epochs are on the GPS scale (GST and IRNWT are steered to
  it; their RINEX week numbers are GPS-aligned).  ``t_toe_s = week·604800 + toe``.
* BeiDou toc is BDT (GPST = BDT + 14 s); ``t_toe_s = gps_from_bdt(week, toe)``;
  ``week`` and ``toe_sow`` stay as broadcast (BDT).
* GLONASS toc is UTC(SU) → GPS with the leap seconds; SBAS toc is GPS time (RINEX
  2.10 §9 and 3.0x: "Toc, GPS").  The GLONASS/SBAS tables carry an extra
  ``t_tx_s`` column: the message frame time (GLONASS tk, seconds of the UTC day in
  RINEX 2 and of the UTC week in RINEX 3) or the SBAS transmission time, in GPS time.
* ``t_tx_s`` of Keplerian records is the transmission time of the message (NaN for
  the "unknown" value 0.9999e9), put in the week that is within half a week of toe.
* ``fit_h``: GPS fit interval in hours, 0 stored as 4 h (IS-GPS-200: fit flag 0 =
  4 hours); QZSS fit flag 0 stored as 2 h, flag 1 ("more than 2 hours") as NaN;
  NaN for the other systems and when blank.
* ``l2_codes``, ``l2p_flag``: GPS/QZSS "codes on L2 channel" and "L2 P data flag" as
  broadcast (NaN for the other systems and when blank), so a written file has them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import FormatError
from mavpost.formats._io import decompress_file
from mavpost.formats.navmsg import nearest_time
from mavpost.formats.rinex_common import (
    RawHeader,
    gps_from_calendar,
    parse_float,
    parse_int,
    read_raw_header,
    split_header,
    version_type,
)
from mavpost.geo.time import SECONDS_PER_WEEK, gps_from_bdt, gps_seconds, resolve_week_rollover
from mavpost.log import EPHEMERIS, GLONASS_EPHEMERIS, FlightLog, Metadata

KEPLER_SYSTEMS = "GEJCI"
"""Systems with Keplerian broadcast records (8 lines)."""

_LINES = {"G": (8, 8), "E": (8, 8), "J": (8, 8), "C": (8, 8), "I": (8, 8), "R": (4, 5),
          "S": (4, 4)}
_TX_UNKNOWN = 0.9999e9
_IONO_KEYS = {"GPSA": "gps_alpha", "GPSB": "gps_beta", "GAL": "gal_ai", "BDSA": "bds_alpha",
              "BDSB": "bds_beta", "QZSA": "qzs_alpha", "QZSB": "qzs_beta",
              "IRNA": "irn_alpha", "IRNB": "irn_beta"}
_IONO_N = {"gal_ai": 3}


@dataclass(frozen=True)
class NavHeader:
    """What the header of a RINEX navigation file says.

    Attributes:
        version: RINEX version.
        system: ``"G"``, ``"R"``, ``"S"`` (RINEX 2 N/G/H files), or the RINEX 3 letter
            (``"M"`` mixed).
        program: creating program.
        iono: broadcast ionosphere coefficients (keys as ``FlightLog.iono``: ``gps_alpha``,
            ``gps_beta``, ``gal_ai``, ``bds_alpha``, ``bds_beta``; also ``qzs_*``, ``irn_*``).
        leap_seconds: GPS−UTC, s (None when absent).
        leap_seconds_future: ``{"delta_t_lsf", "wn_lsf", "dn"}`` of a RINEX 3 LEAP SECONDS
            line when given.
        time_system_corr: TIME SYSTEM CORR by type (``"GPUT"``, ``"GAGP"``, ...):
            ``{"a0_s", "a1_sps", "t_ref_s", "week", "source", "utc_id"}``; RINEX 2
            DELTA-UTC is given as ``"GPUT"``.
        comments: COMMENT lines.
        n_lines: header lines (END OF HEADER included).
        extra: other header values (RINEX 2 CORR TO SYSTEM TIME, D-UTC, ...).
    """

    version: float
    system: str
    program: str = ""
    iono: dict[str, tuple[float, ...]] = field(default_factory=dict)
    leap_seconds: int | None = None
    leap_seconds_future: dict[str, int] = field(default_factory=dict)
    time_system_corr: dict[str, dict[str, Any]] = field(default_factory=dict)
    comments: tuple[str, ...] = ()
    n_lines: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def parse_nav_header(path: str | Path, raw: RawHeader) -> NavHeader:
    """Parse the header lines of a navigation file."""
    p = Path(path)
    version, ftype, system = version_type(p, raw)
    no0 = f"line {raw.line_no(0)}"
    if version >= 4.0:
        raise FormatError(p, no0, f"RINEX {version:.2f} navigation files are not supported "
                          "(2.10-3.05 are); convert it to RINEX 3.05 (e.g. gfzrnx -vo 3)")
    if version < 2.0:
        raise FormatError(p, no0, f"RINEX version {version} is not supported")
    if version < 3.0:
        kinds = {"N": "G", "G": "R", "H": "S"}
        if ftype not in kinds:
            raise FormatError(p, no0, f"not a RINEX 2 navigation file (file type {ftype!r})")
        system = kinds[ftype]
    elif ftype != "N":
        raise FormatError(p, no0, f"not a RINEX navigation file (file type {ftype!r}); "
                          "use read_obs for observation files")
    f: dict[str, Any] = {"version": version, "system": system or "G"}
    iono: dict[str, tuple[float, ...]] = {}
    tsc: dict[str, dict[str, Any]] = {}
    extra: dict[str, Any] = {}
    comments: list[str] = []
    iono_records: list[dict[str, Any]] = []
    for i, line in enumerate(raw.lines):
        label = raw.label(i)
        no = raw.line_no(i)
        if label == "COMMENT":
            comments.append(line[:60].rstrip())
        elif label == "PGM / RUN BY / DATE":
            f["program"] = line[0:20].strip()
        elif label in ("ION ALPHA", "ION BETA"):
            v = [parse_float(p, no, line[k:k + 12], label) for k in (2, 14, 26, 38)]
            iono.setdefault("gps_alpha" if label == "ION ALPHA" else "gps_beta", tuple(v))
        elif label == "IONOSPHERIC CORR":
            kind = line[0:4].strip()
            v = [parse_float(p, no, line[k:k + 12], label) for k in (5, 17, 29, 41)]
            key = _IONO_KEYS.get(kind)
            iono_records.append({"type": kind, "values": tuple(v),
                                 "time_mark": line[54:55].strip(), "sv": line[56:58].strip()})
            if key is not None:
                iono.setdefault(key, tuple(v[: _IONO_N.get(key, 4)]))
        elif label == "DELTA-UTC: A0,A1,T,W":
            tsc.setdefault("GPUT", {
                "a0_s": parse_float(p, no, line[3:22], label),
                "a1_sps": parse_float(p, no, line[22:41], label),
                "t_ref_s": parse_int(p, no, line[41:50], label),
                "week": parse_int(p, no, line[50:59], label), "source": "", "utc_id": None})
        elif label == "TIME SYSTEM CORR":
            kind = line[0:4].strip()
            tsc.setdefault(kind, {
                "a0_s": parse_float(p, no, line[5:22], label),
                "a1_sps": parse_float(p, no, line[22:38], label),
                "t_ref_s": parse_int(p, no, line[38:45], label, blank=0),
                "week": parse_int(p, no, line[45:50], label, blank=0),
                "source": line[51:56].strip(),
                "utc_id": parse_int(p, no, line[57:59], label, blank=-1)})
        elif label == "LEAP SECONDS":
            f["leap_seconds"] = parse_int(p, no, line[0:6], label)
            if version >= 3.0 and line[6:24].strip():
                f["leap_seconds_future"] = {
                    "delta_t_lsf": parse_int(p, no, line[6:12], label, blank=0),
                    "wn_lsf": parse_int(p, no, line[12:18], label, blank=0),
                    "dn": parse_int(p, no, line[18:24], label, blank=0)}
        elif label == "CORR TO SYSTEM TIME":
            extra["corr_to_system_time"] = {
                "date": tuple(parse_int(p, no, line[k:k + 6], label) for k in (0, 6, 12)),
                "minus_tau_c_s": parse_float(p, no, line[21:40], label)}
        elif label == "D-UTC A0,A1,T,W,S,U":
            extra["d_utc"] = line[:60].rstrip()
    if iono_records:
        extra["ionospheric_corr"] = tuple(iono_records)
    f.update(iono=iono, time_system_corr=tsc, comments=tuple(comments), extra=extra,
             n_lines=raw.first_line_no - 1 + len(raw.lines))
    return NavHeader(**f)


# --- records --------------------------------------------------------------------------


@dataclass
class _Rec:
    sat: str
    line_no: int
    cal: tuple[int, int, int, int, int, float]
    v: list[float]


def _records(path: Path, lines: list[str], first_no: int, v3: bool, system: str,
             version: float, cut_tail: bool = False,
             warnings: list[str] | None = None) -> Iterator[_Rec]:
    """The records of the body, each with its values in reading order.  A last record
    that the end of the file cuts (too few lines, or ``cut_tail``: the last line has no
    line end) is left out with a warning in ``warnings``."""
    n = len(lines)
    while n and not lines[n - 1].strip():
        n -= 1
    i = 0
    lead = 4 if v3 else 3
    while i < n:
        line = lines[i]
        no = first_no + i
        if not line.strip():
            i += 1
            continue
        if line[:lead - 1].strip() == "":
            raise FormatError(path, f"line {no}", f"expected the first line of a record "
                              f"(satellite and epoch), found {line[:40]!r}; a line of the "
                              "record before is extra or the file is corrupt")
        if v3:
            if line.startswith(">"):
                raise FormatError(path, f"line {no}", "a RINEX 4 record ('>' line) in a "
                                  "RINEX 3 file; the file is not what its header says")
            sys = line[0]
            if sys not in _LINES:
                raise FormatError(path, f"line {no}", f"unknown satellite system {sys!r}")
            prn = parse_int(path, no, line[1:3], "satellite number")
            cal_s = [line[4:8], line[9:11], line[12:14], line[15:17], line[18:20]]
            sec_s = line[21:23]
            starts0, cont = (23, 42, 61), (4, 23, 42, 61)
        else:
            sys = system
            prn = parse_int(path, no, line[0:2], "satellite number")
            cal_s = [line[3:5], line[6:8], line[9:11], line[12:14], line[15:17]]
            sec_s = line[17:22]
            starts0, cont = (22, 41, 60), (3, 22, 41, 60)
        try:
            y, mo, d, h, mi = (int(c) for c in cal_s)
            sec = float(sec_s)
            if not v3:
                y += 2000 if y < 80 else 1900
            if not (1 <= mo <= 12 and 1 <= d <= 31 and 0 <= h <= 23 and 0 <= mi <= 59
                    and 0 <= sec < 61):
                raise ValueError
        except ValueError:
            raise FormatError(path, f"line {no}", f"the epoch of the record "
                              f"{line[:23].rstrip()!r} does not parse; the file is "
                              "garbled — re-download it") from None
        lo, hi = _LINES[sys]
        if sys == "R" and not (v3 and version >= 3.05):
            hi = lo
        j = i + 1
        while j < n and j - i < hi and lines[j][:lead].strip() == "" and lines[j].strip():
            j += 1
        if j >= n and (j - i < lo or cut_tail) and warnings is not None:
            warnings.append(f"{path}: the file ends inside the record of {sys}{prn:02d} that "
                            f"starts at line {no} (cut off, e.g. by a power loss or a "
                            "stopped download); read up to the last complete record")
            return
        if j - i < lo:
            if j >= n:
                raise FormatError(path, f"line {first_no + n - 1}", f"the file ends inside "
                                  f"the record of {sys}{prn:02d} at line {no} ({j - i} of "
                                  f"{lo} lines); it is truncated — re-download it")
            raise FormatError(path, f"line {first_no + j}", f"the record of {sys}{prn:02d} "
                              f"at line {no} has {j - i} lines, {lo} expected; a line is "
                              "missing or the file is corrupt")
        v = [_field(path, no, line, s) for s in starts0]
        for k in range(i + 1, j):
            cl = lines[k]
            v.extend(_field(path, first_no + k, cl, s) for s in cont)
            if cl[cont[-1] + 19:].strip():
                raise FormatError(path, f"line {first_no + k}", "more than four values on "
                                  "a record line; the file is corrupt")
        yield _Rec(f"{sys}{prn:02d}", no, (y, mo, d, h, mi, sec), v)
        i = j


def _field(path: Path, no: int, line: str, s: int) -> float:
    text = line[s:s + 19]
    if not text.strip():
        return math.nan
    if text[-1:] == " " or len(text) < 19:
        raise FormatError(path, f"line {no}", f"the value {text.strip()!r} at columns "
                          f"{s + 1}-{s + 19} is cut short (a D19.12 field ends in its last "
                          "column); the file is truncated or garbled — re-download it")
    return parse_float(path, no, text, "navigation value")


# --- tables -----------------------------------------------------------------------------


def _required(path: Path, r: _Rec, idx: range | list[int]) -> None:
    for k in idx:
        if k >= len(r.v) or math.isnan(r.v[k]):
            raise FormatError(path, f"line {r.line_no}", f"the record of {r.sat} lacks "
                              f"broadcast value #{k + 1}; the file is truncated or garbled")


def _int(x: float, missing: int = -1) -> int:
    return missing if math.isnan(x) else round(x)


def _kepler_row(path: Path, r: _Rec) -> dict[str, Any]:
    sys = r.sat[0]
    v = r.v + [math.nan] * max(0, 31 - len(r.v))
    _required(path, r, [*range(0, 20), 21, 24])
    t_cal = gps_seconds(*r.cal[:5], r.cal[5])
    week = round(v[21])
    toe = v[11]
    if sys == "C":
        t_toc = float(gps_from_calendar(t_cal, "BDT"))
        t_toe = float(gps_from_bdt(week, toe))
        t_tx = math.nan if (math.isnan(v[27]) or v[27] >= _TX_UNKNOWN) else float(
            gps_from_bdt(week, v[27]))
    else:
        t_toc = t_cal
        full = week
        if abs(full - math.floor(t_toc / SECONDS_PER_WEEK)) > 1:
            full = int(resolve_week_rollover(week, t_toc))
        t_toe = full * SECONDS_PER_WEEK + toe
        t_tx = math.nan if (math.isnan(v[27]) or v[27] >= _TX_UNKNOWN) else (
            full * SECONDS_PER_WEEK + v[27])
    if not math.isnan(t_tx):
        t_tx = nearest_time(t_tx, t_toe)
    fit = math.nan
    if sys == "G" and not math.isnan(v[28]):
        fit = 4.0 if v[28] == 0 else v[28]
    elif sys == "J" and not math.isnan(v[28]):
        fit = 2.0 if v[28] == 0 else (math.nan if v[28] == 1 else v[28])
    iode = _int(v[3])
    iodc = {"G": _int(v[26]), "J": _int(v[26]), "E": iode, "C": _int(v[28]), "I": iode}[sys]
    return {
        "sat": r.sat, "t_toc_s": t_toc, "t_toe_s": t_toe, "t_tx_s": t_tx,
        "af0_s": v[0], "af1_sps": v[1], "af2_sps2": v[2], "iode": iode, "iodc": iodc,
        "crs_m": v[4], "delta_n_rps": v[5], "m0_rad": v[6], "cuc_rad": v[7], "ecc": v[8],
        "cus_rad": v[9], "sqrt_a_sqrtm": v[10], "toe_sow": toe, "cic_rad": v[12],
        "omega0_rad": v[13], "cis_rad": v[14], "i0_rad": v[15], "crc_m": v[16],
        "omega_rad": v[17], "omega_dot_rps": v[18], "idot_rps": v[19], "week": week,
        "accuracy_m": v[23], "health": _int(v[24]), "tgd_s": v[25],
        "tgd2_s": v[26] if sys in "EC" else math.nan, "fit_h": fit,
        "data_source": _int(v[20], 0) if sys == "E" else 0,
        "l2_codes": v[20] if sys in "GJ" else math.nan,
        "l2p_flag": v[22] if sys in "GJ" else math.nan,
    }


def _state_row(path: Path, r: _Rec, v3: bool) -> dict[str, Any]:
    sys = r.sat[0]
    v = r.v + [math.nan] * max(0, 15 - len(r.v))
    _required(path, r, [0, 1, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13])
    t_cal = gps_seconds(*r.cal[:5], r.cal[5])
    if sys == "R":
        t_toc = float(gps_from_calendar(t_cal, "UTC"))
        t_tx = math.nan
        if not math.isnan(v[2]):
            period = SECONDS_PER_WEEK if v3 else 86400.0
            start = math.floor(t_cal / period) * period  # UTC week (day) of toc
            t_tx = float(gps_from_calendar(nearest_time(start + v[2], t_cal, period), "UTC"))
        k = _int(v[10], 0)
    else:
        t_toc = t_cal
        t_tx = math.nan
        if not math.isnan(v[2]) and v[2] < _TX_UNKNOWN:
            start = math.floor(t_cal / SECONDS_PER_WEEK) * SECONDS_PER_WEEK
            t_tx = nearest_time(start + v[2], t_cal)
        k = 0
    return {
        "sat": r.sat, "t_toc_s": t_toc, "tau_n_s": v[0], "gamma_n": v[1],
        "x_m": v[3] * 1e3, "y_m": v[7] * 1e3, "z_m": v[11] * 1e3,
        "vx_mps": v[4] * 1e3, "vy_mps": v[8] * 1e3, "vz_mps": v[12] * 1e3,
        "ax_mps2": v[5] * 1e3, "ay_mps2": v[9] * 1e3, "az_mps2": v[13] * 1e3,
        "health": _int(v[6], 0), "freq_num": k, "t_tx_s": t_tx,
    }


def _table(schema: Any, rows: list[dict[str, Any]]) -> pd.DataFrame:
    if not rows:
        return schema.empty()
    cols = {k: [r[k] for r in rows] for k in rows[0]}
    return schema.make(cols)


def read_nav_header(path: str | Path) -> NavHeader:
    """The header of a navigation file, without reading its body (decompressing as needed)."""
    return parse_nav_header(path, read_raw_header(path))


def read_nav(path: str | Path) -> FlightLog:
    """Read a RINEX 2.10/2.11/3.0x navigation file (plain or compressed).

    Returns:
        A :class:`FlightLog` with ``ephemeris`` (:data:`mavpost.log.EPHEMERIS`, GPS,
        Galileo, BeiDou, QZSS, NavIC records in file order), ``glonass_ephemeris``
        (:data:`mavpost.log.GLONASS_EPHEMERIS` plus ``t_tx_s``, GLONASS and SBAS), each
        None when the file has no such records; ``iono``; ``meta.extra`` with
        ``leap_seconds``, ``time_system_corr`` and the :class:`NavHeader`
        (``"rinex_nav_header"``).  Times as described in the module docstring.
    Raises:
        FormatError: not a navigation file, RINEX 4, or garbled (names the line).  A file
            cut inside its last record is read up to the record before, with a warning.
    """
    p = Path(path)
    data, _ = decompress_file(p)
    raw = split_header(p, data)
    hdr = parse_nav_header(p, raw)
    v3 = hdr.version >= 3.0
    lines = data[raw.body_offset:].decode("latin-1").splitlines()
    first_no = raw.first_line_no + len(raw.lines)
    kep: list[dict[str, Any]] = []
    state: list[dict[str, Any]] = []
    warnings: list[str] = []
    cut_tail = not data.endswith((b"\n", b"\r"))
    for r in _records(p, lines, first_no, v3, hdr.system, hdr.version, cut_tail, warnings):
        if r.sat[0] in KEPLER_SYSTEMS:
            kep.append(_kepler_row(p, r))
        else:
            state.append(_state_row(p, r, v3))
    glo = _table(GLONASS_EPHEMERIS, state) if state else None
    if glo is not None:
        glo["t_tx_s"] = glo["t_tx_s"].astype(np.float64)
    extra: dict[str, Any] = {
        "rinex_nav_header": hdr, "rinex_version": hdr.version,
        "leap_seconds": hdr.leap_seconds, "time_system_corr": hdr.time_system_corr,
        **hdr.extra, "warnings": warnings,
    }
    return FlightLog(
        ephemeris=_table(EPHEMERIS, kep) if kep else None,
        glonass_ephemeris=glo,
        iono=dict(hdr.iono),
        meta=Metadata(sources=(str(p),), extra=extra),
    )
