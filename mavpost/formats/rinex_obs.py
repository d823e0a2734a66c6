"""RINEX 2.10/2.11/3.0x observation files → the long-form GNSS_OBS table.

Why hand-written: speed.  A full day of 30 s multi-GNSS data (NYA1, 28 MB, 2880 epochs,
~40 satellites each) takes georinex ~20 s for the GPS part alone, and there is no
fast, well-kept reader to depend on.  This one reads the whole file in about a second:

1. :func:`mavpost.formats._io.decompress_file` decompresses (gzip, compress, bzip2; Hatanaka
   CRINEX 1/3 through the ``hatanaka`` package's bundled ``crx2rnx``).
2. Line offsets come from one vectorised newline search; a short Python walk over the
   *epoch* lines (not the satellite lines) checks the record structure — every epoch
   announces its satellite count, so a missing or extra line is found and named.
3. One compiled (numba, cached) pass over the bytes of all satellite lines parses the
   F14.3 values with their LLI and SSI digits; it validates every character and stops
   at the first garbled field, which is mapped back to its line number.
4. Long form is built with numpy indexing: one row per epoch × satellite × signal.

Conventions (all documented on :func:`read_obs`): values of exactly 0.000 are
missing (RINEX: "missing observations are written as 0.0 or blanks"); rows where
pseudorange, phase, Doppler and C/N0 are all missing are dropped; RINEX 2 codes are
mapped to RINEX 3 signals by :func:`mavpost.signals.rinex2_signal_map`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import FormatError
from mavpost.formats._io import decompress_file
from mavpost.formats.notes import cut_warning
from mavpost.formats.rinex_common import (
    RawHeader,
    gps_from_calendar,
    line_bounds,
    parse_float,
    parse_int,
    read_raw_header,
    split_header,
    version_type,
)
from mavpost.geo.time import gps_seconds
from mavpost.log import EPOCHS, GNSS_OBS, FlightLog, Metadata
from mavpost.signals import (
    GLONASS_FDMA_HZ,
    SYSTEMS,
    TIME_SYSTEMS,
    carrier_hz,
    rinex2_signal_map,
)

_KINDS = "CLDS"  # pseudorange, phase, Doppler, signal strength


@dataclass(frozen=True)
class ObsHeader:
    """What the header of a RINEX observation file says.

    Attributes:
        version: RINEX version, e.g. 3.05 or 2.10.
        system: file system letter (``"M"`` mixed, ``"G"``, ``"R"``, ...; RINEX 2 blank → G).
        program: creating program (PGM / RUN BY / DATE).
        marker, marker_number: MARKER NAME and MARKER NUMBER.
        receiver, receiver_number, receiver_version: REC # / TYPE / VERS.
        antenna, antenna_number: antenna type (with radome) and serial, ANT # / TYPE.
        approx_r_e_m: APPROX POSITION XYZ, ECEF m (None when absent or all zero).
        antenna_delta_hen_m: ANTENNA: DELTA H/E/N, m (height, east, north of the ARP
            above the marker).
        obs_types: observation codes in header order by system, e.g.
            ``{"G": ("C1C", "L1C", ...)}``.  RINEX 2 has one list for all systems; it is
            given under the file's system letter (``"M"`` for mixed files) as written
            (``("L1", "C1", "L2", "P2")``).
        interval_s: INTERVAL, s (NaN when absent).
        time_first_gps_s, time_last_gps_s: TIME OF FIRST / LAST OBS in GPS seconds
            (None when absent).
        time_system: time system of the epochs (``"GPS"``, ``"GLO"``, ``"GAL"``, ``"BDT"``,...).
        glonass_slots: GLONASS frequency channel k by satellite (GLONASS SLOT / FRQ #).
        leap_seconds: LEAP SECONDS (None when absent).
        scale_factors: SYS / SCALE FACTOR: ``{system: {code: factor}}`` (the file's values
            are divided by them on reading).
        signal_strength_unit: SIGNAL STRENGTH UNIT (e.g. ``"DBHZ"``; empty when absent).
        comments: COMMENT lines of the header.
        n_lines: number of header lines (END OF HEADER included).
    """

    version: float
    system: str
    program: str = ""
    marker: str = ""
    marker_number: str = ""
    receiver: str = ""
    receiver_number: str = ""
    receiver_version: str = ""
    antenna: str = ""
    antenna_number: str = ""
    approx_r_e_m: tuple[float, float, float] | None = None
    antenna_delta_hen_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    obs_types: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    interval_s: float = float("nan")
    time_first_gps_s: float | None = None
    time_last_gps_s: float | None = None
    time_system: str = "GPS"
    glonass_slots: Mapping[str, int] = field(default_factory=dict)
    leap_seconds: int | None = None
    scale_factors: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    signal_strength_unit: str = ""
    comments: tuple[str, ...] = ()
    n_lines: int = 0

    @property
    def is_v2(self) -> bool:
        return self.version < 3.0

    def rinex3_codes(self, system: str) -> tuple[str | None, ...]:
        """RINEX 3 code (kind + band + attribute) of each observation column of a system.

        RINEX 2 codes are mapped with :func:`mavpost.signals.rinex2_signal_map`; codes
        that are not C/L/D/S observables give None.  RINEX 3.02 BeiDou band 1 (B1I) is
        renamed band 2, as RINEX 3.03 and later write it.
        """
        return _rinex3_codes(self, system, self.obs_types)

    def signals(self, system: str) -> tuple[str, ...]:
        """The RINEX 3 signals (``"1C"``, ``"2W"``, ...) a system's observations hold."""
        out: list[str] = []
        for c in self.rinex3_codes(system):
            if c is not None and c[1:3] not in out:
                out.append(c[1:3])
        return tuple(out)


def _rinex3_codes(hdr: ObsHeader, system: str,
                  obs_types: Mapping[str, tuple[str, ...]]) -> tuple[str | None, ...]:
    if hdr.version < 3.0:
        codes = obs_types.get(hdr.system) or next(iter(obs_types.values()), ())
        mapping = rinex2_signal_map(system, codes)
        return tuple(mapping.get(c) for c in codes)
    out: list[str | None] = []
    for c in obs_types.get(system, ()):
        if len(c) != 3 or c[0] not in _KINDS:
            out.append(None)
            continue
        if system == "C" and 3.02 <= hdr.version < 3.03 and c[1] == "1":
            c = c[0] + "2" + c[2]
        out.append(c)
    return tuple(out)


# --- header ---------------------------------------------------------------------------


def _triple(path: Path, raw: RawHeader, i: int, what: str) -> tuple[float, float, float]:
    line = raw.lines[i]
    v = [parse_float(path, raw.line_no(i), line[k:k + 14], what) for k in (0, 14, 28)]
    return (v[0], v[1], v[2])


def _epoch_field(path: Path, raw: RawHeader, i: int, what: str) -> tuple[float, str]:
    """(seconds on the file's scale, time system) of TIME OF FIRST/LAST OBS."""
    line = raw.lines[i]
    no = raw.line_no(i)
    y, mo, d, h, mi = (parse_int(path, no, line[k:k + 6], what) for k in (0, 6, 12, 18, 24))
    s = parse_float(path, no, line[30:43], what)
    if not (1 <= mo <= 12 and 1 <= d <= 31 and 0 <= h <= 23 and 0 <= mi <= 59
            and 0 <= s < 61):
        raise FormatError(path, f"line {no}", f"{what}: {line[:43].strip()!r} is not a date")
    return gps_seconds(y, mo, d, h, mi, s), line[48:51].strip()


def _obs_types_v3(path: Path, items: Sequence[tuple[int, str]]) -> dict[str, tuple[str, ...]]:
    """SYS / # / OBS TYPES records (with continuation lines) → {system: codes}."""
    out: dict[str, tuple[str, ...]] = {}
    k = 0
    while k < len(items):
        no, line = items[k]
        sys = line[0:1]
        if sys == " ":
            raise FormatError(path, f"line {no}", "SYS / # / OBS TYPES continuation line "
                              "without a system line before it")
        n = parse_int(path, no, line[3:6], "number of observation types")
        codes: list[str] = []
        while True:
            for i in range(13):
                c = line[7 + 4 * i:10 + 4 * i].strip()
                if c and len(codes) < n:
                    codes.append(c)
            if len(codes) >= n:
                break
            k += 1
            if k >= len(items) or items[k][1][0:1] != " ":
                raise FormatError(path, f"line {no}", f"SYS / # / OBS TYPES of {sys} "
                                  f"announces {n} types but lists {len(codes)}")
            no, line = items[k]
        if any(len(c) != 3 for c in codes):
            raise FormatError(path, f"line {no}", f"bad observation code in {codes}")
        out[sys] = tuple(codes)
        k += 1
    return out


def _obs_types_v2(path: Path, items: Sequence[tuple[int, str]]) -> tuple[str, ...]:
    """# / TYPES OF OBSERV records → codes."""
    no, line = items[0]
    n = parse_int(path, no, line[0:6], "number of observation types")
    codes: list[str] = []
    for _, line in items:
        for i in range(9):
            c = line[10 + 6 * i:12 + 6 * i].strip()
            if c:
                codes.append(c)
    if len(codes) != n:
        raise FormatError(path, f"line {items[0][0]}", f"# / TYPES OF OBSERV announces {n} "
                          f"types but lists {len(codes)}")
    return tuple(codes)


def _scale_factors(path: Path, items: Sequence[tuple[int, str]],
                   obs_types: Mapping[str, tuple[str, ...]]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    k = 0
    while k < len(items):
        no, line = items[k]
        sys = line[0:1]
        fac = float(parse_int(path, no, line[2:6], "scale factor"))
        n = parse_int(path, no, line[8:10], "number of scaled types", blank=0)
        codes: list[str] = []
        while len(codes) < n:
            for i in range(12):
                c = line[11 + 4 * i:14 + 4 * i].strip()
                if c and len(codes) < n:
                    codes.append(c)
            if len(codes) < n:
                k += 1
                if k >= len(items):
                    raise FormatError(path, f"line {no}", "SYS / SCALE FACTOR lists fewer "
                                      "types than it announces")
                no, line = items[k]
        if n == 0:
            codes = list(obs_types.get(sys, ()))
        out.setdefault(sys, {}).update({c: fac for c in codes})
        k += 1
    return out


def parse_obs_header(path: str | Path, raw: RawHeader) -> ObsHeader:
    """Parse the header lines of an observation file into an :class:`ObsHeader`."""
    p = Path(path)
    version, ftype, system = version_type(p, raw)
    if ftype != "O":
        raise FormatError(p, f"line {raw.line_no(0)}",
                          f"not a RINEX observation file (file type {ftype!r}); "
                          "use read_nav for navigation files")
    if version >= 4.0 or version < 2.0:
        raise FormatError(p, f"line {raw.line_no(0)}",
                          f"RINEX {version:.2f} observation files are not supported "
                          "(2.10-3.05 are); convert the file to RINEX 3 (e.g. gfzrnx)")
    if system in (" ", ""):
        system = "G"
    f: dict[str, Any] = {"version": version, "system": system}
    groups: dict[str, list[tuple[int, str]]] = {}
    comments: list[str] = []
    first = last = None
    for i, line in enumerate(raw.lines):
        label = raw.label(i)
        no = raw.line_no(i)
        if label == "COMMENT":
            comments.append(line[:60].rstrip())
        elif label == "PGM / RUN BY / DATE":
            f["program"] = line[0:20].strip()
        elif label == "MARKER NAME":
            f["marker"] = line[0:60].strip()
        elif label == "MARKER NUMBER":
            f["marker_number"] = line[0:20].strip()
        elif label == "REC # / TYPE / VERS":
            f["receiver_number"] = line[0:20].strip()
            f["receiver"] = line[20:40].strip()
            f["receiver_version"] = line[40:60].strip()
        elif label == "ANT # / TYPE":
            f["antenna_number"] = line[0:20].strip()
            f["antenna"] = line[20:40].strip()
        elif label == "APPROX POSITION XYZ":
            r = _triple(p, raw, i, "APPROX POSITION XYZ")
            f["approx_r_e_m"] = r if any(v != 0.0 and math.isfinite(v) for v in r) else None
        elif label == "ANTENNA: DELTA H/E/N":
            d = _triple(p, raw, i, "ANTENNA: DELTA H/E/N")
            f["antenna_delta_hen_m"] = tuple(0.0 if math.isnan(v) else v for v in d)
        elif label == "INTERVAL":
            f["interval_s"] = parse_float(p, no, line[0:10], "INTERVAL")
        elif label == "TIME OF FIRST OBS":
            first = _epoch_field(p, raw, i, "TIME OF FIRST OBS")
        elif label == "TIME OF LAST OBS":
            last = _epoch_field(p, raw, i, "TIME OF LAST OBS")
        elif label == "LEAP SECONDS":
            f["leap_seconds"] = parse_int(p, no, line[0:6], "LEAP SECONDS")
        elif label == "SIGNAL STRENGTH UNIT":
            f["signal_strength_unit"] = line[0:20].strip()
        elif label in ("SYS / # / OBS TYPES", "# / TYPES OF OBSERV", "GLONASS SLOT / FRQ #",
                       "SYS / SCALE FACTOR"):
            groups.setdefault(label, []).append((no, line))
    if version >= 3.0:
        if "SYS / # / OBS TYPES" not in groups:
            raise FormatError(p, f"line {raw.line_no(len(raw.lines) - 1)}",
                              "the header has no SYS / # / OBS TYPES; the file cannot be read")
        obs_types = _obs_types_v3(p, groups["SYS / # / OBS TYPES"])
    else:
        if "# / TYPES OF OBSERV" not in groups:
            raise FormatError(p, f"line {raw.line_no(len(raw.lines) - 1)}",
                              "the header has no # / TYPES OF OBSERV; the file cannot be read")
        obs_types = {system: _obs_types_v2(p, groups["# / TYPES OF OBSERV"])}
    f["obs_types"] = obs_types
    if "SYS / SCALE FACTOR" in groups:
        f["scale_factors"] = _scale_factors(p, groups["SYS / SCALE FACTOR"], obs_types)
    slots: dict[str, int] = {}
    for no, line in groups.get("GLONASS SLOT / FRQ #", []):
        for i in range(8):
            s = line[4 + 7 * i:7 + 7 * i].strip()
            if s:
                prn = parse_int(p, no, s[1:], "GLONASS slot")
                slots[f"R{prn:02d}"] = parse_int(p, no, line[8 + 7 * i:10 + 7 * i],
                                                 "GLONASS frequency number")
    f["glonass_slots"] = slots
    ts = (first[1] if first and first[1] else "") or TIME_SYSTEMS.get(system, "GPS")
    ts = ts.upper()
    if ts not in ("GPS", "GLO", "GAL", "BDT", "QZS", "IRN", "UTC"):
        raise FormatError(p, "header", f"unknown time system {ts!r} in TIME OF FIRST OBS")
    f["time_system"] = ts
    if first:
        f["time_first_gps_s"] = float(gps_from_calendar(first[0], ts))
    if last:
        f["time_last_gps_s"] = float(gps_from_calendar(last[0], last[1] or ts))
    f["comments"] = tuple(comments)
    f["n_lines"] = raw.first_line_no - 1 + len(raw.lines)
    return ObsHeader(**f)


def read_obs_header(path: str | Path) -> ObsHeader:
    """The header of an observation file, without reading its body.

    Works on plain, gzip/compress/bzip2 and Hatanaka-compressed files (the compact
    RINEX header holds the RINEX header verbatim).  ``n_lines`` counts the lines of
    the RINEX (expanded) file.
    """
    return parse_obs_header(path, read_raw_header(path))


# --- the compiled field parser ----------------------------------------------------------


def _parse_fields_py(buf: np.ndarray, line_start: np.ndarray, line_end: np.ndarray,
                     rec_line: np.ndarray, rec_nobs: np.ndarray, fpl: int, off: int,
                     vals: np.ndarray, lli: np.ndarray, ssi: np.ndarray,
                     err: np.ndarray) -> None:
    """Parse the F14.3 + LLI + SSI fields of every satellite record (compiled by numba).

    Record r has ``rec_nobs[r]`` fields; field j sits on line ``rec_line[r] + j // fpl``
    at column ``off + 16 * (j % fpl)``.  Characters beyond a line's end are blanks.
    A value is ``[-]digits[.digits]`` right-justified in its 14 columns.  On the first
    bad field ``err`` gets (record, field, code) — code 1 value, 2 LLI, 3 SSI — or
    (record, line of the record, 4) for characters beyond the last declared field, and
    parsing stops.
    """
    pow10 = np.empty(19)
    for k in range(19):
        pow10[k] = 10.0 ** k
    for r in range(rec_line.shape[0]):
        n = rec_nobs[r]
        for j in range(n):
            li = rec_line[r] + j // fpl
            s = line_start[li] + off + 16 * (j % fpl)
            e = line_end[li]
            mant = 0
            ndig = 0
            ndec = -1
            started = False
            neg = False
            bad = False
            for c in range(14):
                p = s + c
                ch = buf[p] if p < e else 32
                if ch == 32:
                    if started:
                        bad = True
                        break
                    continue
                if not started:
                    started = True
                    if ch == 45:
                        neg = True
                        continue
                if 48 <= ch <= 57:
                    if ndig < 18:
                        mant = mant * 10 + (ch - 48)
                        ndig += 1
                        if ndec >= 0:
                            ndec += 1
                    else:
                        bad = True
                        break
                elif ch == 46 and ndec < 0:
                    ndec = 0
                else:
                    bad = True
                    break
            if started and ndig == 0:
                bad = True
            if bad:
                err[0] = r
                err[1] = j
                err[2] = 1
                return
            if started:
                v = mant / pow10[ndec] if ndec > 0 else float(mant)
                vals[r, j] = -v if neg else v
            p = s + 14
            ch = buf[p] if p < e else 32
            if 48 <= ch <= 57:
                lli[r, j] = ch - 48
            elif ch != 32:
                err[0] = r
                err[1] = j
                err[2] = 2
                return
            p = s + 15
            ch = buf[p] if p < e else 32
            if 48 <= ch <= 57:
                ssi[r, j] = ch - 48
            elif ch != 32:
                err[0] = r
                err[1] = j
                err[2] = 3
                return
        # nothing may follow the last field of each line of the record
        nlines = (n + fpl - 1) // fpl if n > 0 else 1
        for k in range(nlines):
            li = rec_line[r] + k
            nf = min(fpl, n - k * fpl)
            p = line_start[li] + off + 16 * max(nf, 0)
            while p < line_end[li]:
                if buf[p] != 32:
                    err[0] = r
                    err[1] = k
                    err[2] = 4
                    return
                p += 1


_KERNEL: Callable[..., None] | None = None


def _kernel() -> Callable[..., None]:
    global _KERNEL
    if _KERNEL is None:
        import numba

        _KERNEL = numba.njit(cache=True, nogil=True)(_parse_fields_py)
    return _KERNEL


# --- the record walk ----------------------------------------------------------------------


_Cal = tuple[int, int, int, int, int, float]


def _cal_seconds(cals: Sequence[_Cal | None]) -> np.ndarray:
    """Seconds since 1980-01-06 on the file's time scale of calendar tuples (NaN for None)."""
    out = np.full(len(cals), np.nan)
    ok = [i for i, c in enumerate(cals) if c is not None]
    if ok:
        a = np.array([cals[i] for i in ok], dtype=np.float64)
        out[ok] = gps_seconds(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64),
                              a[:, 2].astype(np.int64), a[:, 3].astype(np.int64),
                              a[:, 4].astype(np.int64), a[:, 5])
    return out


@dataclass
class _Walk:
    """The record structure found by walking the epoch lines."""

    ep_t: list[_Cal | None] = field(default_factory=list)
    ep_flag: list[int] = field(default_factory=list)
    ep_clock: list[float] = field(default_factory=list)
    ep_n: list[int] = field(default_factory=list)
    blk_first: list[int] = field(default_factory=list)  # first sat line of an obs block
    blk_n: list[int] = field(default_factory=list)  # satellites in the block
    blk_step: list[int] = field(default_factory=list)  # lines per satellite
    blk_epoch: list[int] = field(default_factory=list)
    blk_seg: list[int] = field(default_factory=list)
    sats_v2: list[str] = field(default_factory=list)  # satellite ids (RINEX 2 only)
    events: list[dict[str, Any]] = field(default_factory=list)
    n_slip_records: int = 0
    cut_line: int | None = None  # body line index of the incomplete last epoch record


class _Ctx:
    """The file being read: bytes, line bounds and line-number bookkeeping."""

    def __init__(self, path: Path, data: bytes, header: ObsHeader, raw: RawHeader,
                 crx: bool) -> None:
        self.path = path
        self.data = data
        self.header = header
        self.crx = crx
        self.first_body_line = raw.first_line_no + len(raw.lines)
        self.buf = np.frombuffer(data, dtype=np.uint8)
        self.starts, self.ends = line_bounds(self.buf, raw.body_offset)
        self.segments: list[dict[str, tuple[str, ...]]] = [dict(header.obs_types)]
        self.scales: list[Mapping[str, Mapping[str, float]]] = [header.scale_factors]

    def complete_lines(self) -> int:
        """Lines that end with a newline (a file cut by a power loss ends inside one)."""
        n = len(self.starts)
        if n and self.data and not self.data.endswith(b"\n"):
            return n - 1
        return n

    def where(self, i: int) -> str:
        """'line N' of body line index i (of the expanded text for Hatanaka files)."""
        s = f"line {self.first_body_line + i}"
        return s + " (of the expanded Hatanaka file)" if self.crx else s

    def text(self, i: int) -> str:
        return self.data[int(self.starts[i]):int(self.ends[i])].decode("latin-1")

    def fail(self, i: int, what: str) -> FormatError:
        return FormatError(self.path, self.where(i), what)

    def new_segment(self, i: int, lines: list[str]) -> bool:
        """Apply obs-type header records found in an event record; True if they changed."""
        items = [(self.first_body_line + i + 1 + k, ln) for k, ln in enumerate(lines)]
        v3 = [it for it in items if it[1][60:80].strip() == "SYS / # / OBS TYPES"]
        v2 = [it for it in items if it[1][60:80].strip() == "# / TYPES OF OBSERV"]
        sc = [it for it in items if it[1][60:80].strip() == "SYS / SCALE FACTOR"]
        if not (v3 or v2 or sc):
            return False
        types = dict(self.segments[-1])
        if v3:
            types.update(_obs_types_v3(self.path, v3))
        if v2:
            types = {self.header.system: _obs_types_v2(self.path, v2)}
        scales = dict(self.scales[-1])
        if sc:
            scales.update(_scale_factors(self.path, sc, types))
        self.segments.append(types)
        self.scales.append(scales)
        return True


def _epoch_fields(ctx: _Ctx, i: int, v3: bool) -> tuple[_Cal | None, int, int, float]:
    """(calendar fields or None, flag, count, receiver clock or NaN) of an epoch line."""
    line = ctx.text(i)
    try:
        if v3:
            ys, mos, ds, hs, mis, ss = (line[2:6], line[7:9], line[10:12], line[13:15],
                                        line[16:18], line[18:29])
            fl, ns, cs = line[31:32], line[32:35], line[41:56]
        else:
            ys, mos, ds, hs, mis, ss = (line[1:3], line[4:6], line[7:9], line[10:12],
                                        line[13:15], line[15:26])
            fl, ns, cs = line[28:29], line[29:32], line[68:80]
        flag = int(fl) if fl.strip() else 0
        n = int(ns) if ns.strip() else 0
        if not 0 <= flag <= 6 or n < 0:
            raise ValueError
        clock = float(cs) if cs.strip() else math.nan
        if not (ys + mos + ds + hs + mis + ss).strip() and flag in (2, 3, 4, 5):
            return None, flag, n, clock
        y, mo, d, h, mi = int(ys), int(mos), int(ds), int(hs), int(mis)
        s = float(ss)
        if not v3:
            if not 0 <= y <= 99 or ys[0] == "-":
                raise ValueError
            y += 2000 if y < 80 else 1900
        if not (1 <= mo <= 12 and 1 <= d <= 31 and 0 <= h <= 23 and 0 <= mi <= 59
                and 0.0 <= s < 61.0 and 1980 <= y <= 2200):
            raise ValueError
    except ValueError:
        lead = "an epoch record ('>' line)" if v3 else "an epoch line"
        raise ctx.fail(i, f"expected {lead}, found {line[:60].rstrip()!r}; the record "
                       "structure is broken (garbled epoch line, or a satellite line "
                       "missing or extra before it) — repair or re-export the file") from None
    return (y, mo, d, h, mi, s), flag, n, clock


def _walk_v3(ctx: _Ctx) -> _Walk:
    w = _Walk()
    nlines = len(ctx.starts)
    is_ep = ctx.buf[np.minimum(ctx.starts, max(len(ctx.buf) - 1, 0))] == ord(">")
    is_ep &= ctx.ends > ctx.starts
    cand = np.flatnonzero(is_ep).tolist()
    cand.append(nlines)
    seg = 0
    pos = 0
    k = 0
    full = ctx.complete_lines()
    while pos < nlines:
        while cand[k] < pos:
            k += 1
        if pos >= full:  # a cut epoch line: the end of a file cut by a power loss
            w.cut_line = pos
            break
        if cand[k] != pos:
            raise ctx.fail(pos, f"expected an epoch record ('>' line), found "
                           f"{ctx.text(pos)[:40]!r}; a satellite line is extra or the epoch "
                           "line before it announces too few satellites — repair the file")
        t, flag, n, clock = _epoch_fields(ctx, pos, True)
        end = pos + 1 + n
        if end > full:  # the file ends inside this record: keep the complete ones
            w.cut_line = pos
            break
        if (flag <= 1 or flag == 6) and cand[k + 1] < end:
            raise ctx.fail(pos, f"the epoch record announces {n} satellites but a new "
                           f"epoch starts after {cand[k + 1] - pos - 1} satellite lines, "
                           f"at {ctx.where(cand[k + 1])}; the file is corrupt — repair or "
                           "re-export it")
        if flag <= 1:
            w.blk_first.append(pos + 1)
            w.blk_n.append(n)
            w.blk_step.append(1)
            w.blk_epoch.append(len(w.ep_t))
            w.blk_seg.append(seg)
            w.ep_t.append(t)
            w.ep_flag.append(flag)
            w.ep_clock.append(clock)
            w.ep_n.append(n)
        elif flag == 6:
            w.n_slip_records += 1
        else:
            lines = [ctx.text(j) for j in range(pos + 1, end)]
            w.events.append({"line": ctx.first_body_line + pos, "flag": flag, "t_cal_s": t,
                             "records": tuple(ln.rstrip() for ln in lines)})
            if flag in (3, 4) and ctx.new_segment(pos, lines):
                seg += 1
        pos = end
    return w


def _walk_v2(ctx: _Ctx) -> _Walk:
    w = _Walk()
    nlines = len(ctx.starts)
    seg = 0
    nobs = len(next(iter(ctx.segments[0].values())))
    per_sat = max(1, (nobs + 4) // 5)
    pos = 0
    full = ctx.complete_lines()
    while pos < nlines:
        if pos >= full:  # a cut epoch line: the end of a file cut by a power loss
            w.cut_line = pos
            break
        t, flag, n, clock = _epoch_fields(ctx, pos, False)
        if flag <= 1 or flag == 6:
            n_sat_lines = max(1, (n + 11) // 12)
            end = pos + n_sat_lines + n * per_sat
            if end > full:  # the file ends inside this record: keep the complete ones
                w.cut_line = pos
                break
            if flag == 6:
                w.n_slip_records += 1
                pos = end
                continue
            sats: list[str] = []
            for q in range(n_sat_lines):
                line = ctx.text(pos + q)
                if q > 0 and line[:32].strip():
                    raise ctx.fail(pos + q, f"expected the continuation of the satellite list "
                                   f"of {ctx.where(pos)} ({n} satellites), found "
                                   f"{line[:40]!r}; the file is corrupt")
                for m in range(min(12, n - 12 * q)):
                    s = line[32 + 3 * m:35 + 3 * m]
                    sys = s[0] if s[0] != " " else "G"
                    num = s[1:].strip()
                    if sys not in SYSTEMS or not num.isdigit():
                        raise ctx.fail(pos + q, f"bad satellite id {s!r} in the satellite "
                                       "list of the epoch line; the file is corrupt")
                    sats.append(f"{sys}{int(num):02d}")
            w.blk_first.append(pos + n_sat_lines)
            w.blk_n.append(n)
            w.blk_step.append(per_sat)
            w.blk_epoch.append(len(w.ep_t))
            w.blk_seg.append(seg)
            w.sats_v2.extend(sats)
            w.ep_t.append(t)
            w.ep_flag.append(flag)
            w.ep_clock.append(clock)
            w.ep_n.append(n)
            pos = end
        else:
            end = pos + 1 + n
            if end > full:
                w.cut_line = pos
                break
            lines = [ctx.text(j) for j in range(pos + 1, end)]
            w.events.append({"line": ctx.first_body_line + pos, "flag": flag, "t_cal_s": t,
                             "records": tuple(ln.rstrip() for ln in lines)})
            if flag in (3, 4) and ctx.new_segment(pos, lines):
                seg += 1
                nobs = len(next(iter(ctx.segments[-1].values())))
                per_sat = max(1, (nobs + 4) // 5)
            pos = end
    return w


# --- assembly -------------------------------------------------------------------------


def _records(ctx: _Ctx, w: _Walk) -> dict[str, np.ndarray]:
    """Per satellite record: first line, epoch, segment, system letter, PRN."""
    blk_n = np.asarray(w.blk_n, dtype=np.int64)
    n_rec = int(blk_n.sum())
    rec_blk = np.repeat(np.arange(len(blk_n)), blk_n)
    blk_start = np.cumsum(blk_n) - blk_n
    within = np.arange(n_rec) - blk_start[rec_blk]
    rec_line = (np.asarray(w.blk_first, dtype=np.int64)[rec_blk]
                + within * np.asarray(w.blk_step, dtype=np.int64)[rec_blk])
    out: dict[str, np.ndarray] = {
        "line": rec_line,
        "epoch": np.asarray(w.blk_epoch, dtype=np.int64)[rec_blk],
        "seg": np.asarray(w.blk_seg, dtype=np.int64)[rec_blk],
    }
    if ctx.header.is_v2:
        ids = np.asarray(w.sats_v2, dtype="U3")
        chars = ids.view("U1").reshape(-1, 3) if n_rec else np.empty((0, 3), "U1")
        out["sys"] = np.frombuffer(chars[:, 0].astype("S1").tobytes(), np.uint8).copy()
        out["prn"] = (chars[:, 1:].astype(np.int64) * [10, 1]).sum(axis=1) if n_rec else (
            np.empty(0, np.int64))
        return out
    st = ctx.starts[rec_line]
    b = ctx.buf
    n = len(b)
    sysc = b[np.minimum(st, n - 1)]
    d1 = b[np.minimum(st + 1, n - 1)].astype(np.int64)
    d2 = b[np.minimum(st + 2, n - 1)].astype(np.int64)
    short = (ctx.ends[rec_line] - st) < 3
    ok1 = ((d1 >= 48) & (d1 <= 57)) | (d1 == 32)
    ok2 = (d2 >= 48) & (d2 <= 57)
    letters = np.frombuffer("".join(SYSTEMS).encode(), np.uint8)
    ok = ok1 & ok2 & np.isin(sysc, letters) & ~short
    if not ok.all():
        r = int(np.flatnonzero(~ok)[0])
        i = int(rec_line[r])
        raise ctx.fail(i, f"expected a satellite line (system letter and 2-digit number), "
                       f"found {ctx.text(i)[:40]!r}; the file is corrupt — repair or "
                       "re-export it")
    out["sys"] = sysc.copy()
    out["prn"] = np.where(d1 == 32, 0, d1 - 48) * 10 + (d2 - 48)
    return out


def _nobs_per_record(ctx: _Ctx, rec: dict[str, np.ndarray]) -> np.ndarray:
    nobs = np.zeros(len(rec["line"]), dtype=np.int64)
    for s, types in enumerate(ctx.segments):
        in_seg = rec["seg"] == s
        if ctx.header.is_v2:
            nobs[in_seg] = len(next(iter(types.values())))
            continue
        lut = np.full(256, -1, dtype=np.int64)
        for sys, codes in types.items():
            lut[ord(sys)] = len(codes)
        nobs[in_seg] = lut[rec["sys"][in_seg]]
    missing = np.flatnonzero(nobs < 0)
    if len(missing):
        i = int(rec["line"][missing[0]])
        sysl = chr(int(rec["sys"][missing[0]]))
        raise ctx.fail(i, f"satellite system {sysl!r} has no SYS / # / OBS TYPES in the "
                       "header; the file is inconsistent — re-export it")
    return nobs


def _kernel_error(ctx: _Ctx, rec: dict[str, np.ndarray], nobs: np.ndarray, err: np.ndarray,
                  fpl: int, off: int) -> FormatError:
    r, j, code = (int(x) for x in err)
    sat = f"{chr(int(rec['sys'][r]))}{int(rec['prn'][r]):02d}"
    seg = ctx.segments[int(rec["seg"][r])]
    codes = next(iter(seg.values())) if ctx.header.is_v2 else seg.get(sat[0], ())
    if code == 4:
        i = int(rec["line"][r]) + j
        nf = min(fpl, int(nobs[r]) - j * fpl)
        col = off + 16 * nf
        line = ctx.text(i)
        return ctx.fail(i, f"the line of {sat} holds more than the {nf} observations the "
                        f"header declares for it ({line[col:col + 20]!r} at column {col + 1}); "
                        "the file is corrupt")
    i = int(rec["line"][r]) + j // fpl
    line = ctx.text(i)
    col = off + 16 * (j % fpl)
    name = codes[j] if j < len(codes) else f"#{j + 1}"
    what = {1: "value", 2: "loss-of-lock indicator", 3: "signal-strength indicator"}[code]
    text = line[col:col + 14] if code == 1 else line[col + 12 + code:col + 13 + code]
    return ctx.fail(i, f"{sat} {name}: the {what} {text!r} (columns {col + 1}-{col + 16}) "
                    "is not a number in RINEX F14.3/I1/I1 form; the file is garbled or "
                    "truncated — re-download or re-export it")


def _long_form(ctx: _Ctx, rec: dict[str, np.ndarray], vals: np.ndarray, lli: np.ndarray,
               ssi: np.ndarray, pad: int) -> tuple[dict[str, np.ndarray], list[str]]:
    """Long-form columns (record index, signal code, values...) in file order.

    ``vals``/``lli``/``ssi`` have a padding column ``pad`` that holds NaN/0, used for
    the kinds a signal does not have.  Two passes: the first finds the kept
    (record, signal) cells of each (segment, system) group and so every row's final
    place; the second writes the values there (no concatenate-and-sort copies).
    Returns the columns and the signal names that the ``sig`` codes index.
    """
    hdr = ctx.header
    n_rec = len(rec["line"])
    key = rec["seg"] * 256 + rec["sys"].astype(np.int64)
    groups: list[tuple[str, int, np.ndarray, np.ndarray, np.ndarray, list[str], np.ndarray]] = []
    counts = np.zeros(n_rec, dtype=np.int64)
    for k in np.unique(key).tolist():
        s, sysl = divmod(k, 256)
        sys = chr(sysl)
        g = np.flatnonzero(key == k)
        table: dict[str, list[int]] = {}
        for col, c in enumerate(_rinex3_codes(hdr, sys, ctx.segments[s])):
            if c is not None:
                idx = table.setdefault(c[1:3], [pad, pad, pad, pad])
                kind = _KINDS.index(c[0])
                if idx[kind] == pad:
                    idx[kind] = col
        if not table:
            continue
        names = list(table)
        idx_a = np.asarray([table[n] for n in names], dtype=np.int64)  # (nsig, 4)
        keep = np.zeros((len(g), len(names)), dtype=bool)
        for m in range(4):
            keep |= ~np.isnan(vals[g[:, None], idx_a[None, :, m]])
        rr, kk = np.nonzero(keep)
        counts += np.bincount(g[rr], minlength=n_rec)
        groups.append((sys, s, g, rr, kk, names, idx_a))
    n = int(counts.sum())
    sig_names: list[str] = []
    if n == 0:
        return {}, sig_names
    start = np.cumsum(counts) - counts
    out: dict[str, np.ndarray] = {
        "rec": np.empty(n, np.int64), "sig": np.empty(n, np.int64),
        **{c: np.empty(n) for c in ("pr_m", "cp_cyc", "dop_hz", "cn0_dbhz", "freq_hz")},
        "lli": np.empty(n, np.uint8), "ssi": np.empty(n, np.uint8),
    }
    for sys, s, g, rr, kk, names, idx_a in groups:
        rows = g[rr]
        pos = start[rows] + (np.arange(len(rr)) - np.searchsorted(rr, rr, side="left"))
        cols = [idx_a[kk, m] for m in range(4)]
        scale = ctx.scales[s].get(sys, {}) if not hdr.is_v2 else {}
        fac = np.ones(pad + 1)
        for col, c in enumerate(ctx.segments[s].get(sys, ()) if scale else ()):
            fac[col] = scale.get(c, 1.0)
        for m, name in enumerate(("pr_m", "cp_cyc", "dop_hz", "cn0_dbhz")):
            v = vals[rows, cols[m]]
            out[name][pos] = v / fac[cols[m]] if scale else v
        ssi_rows = ssi[rows, cols[1]]
        for m in (0, 2, 3):  # SSI of the phase, else of the code, Doppler, strength
            z = np.flatnonzero(ssi_rows == 0)
            if len(z) == 0:
                break
            ssi_rows[z] = ssi[rows[z], cols[m][z]]
        out["ssi"][pos] = ssi_rows
        out["lli"][pos] = lli[rows, cols[1]]
        f_rows = np.array([carrier_hz(sys, nm) for nm in names])[kk]
        if sys == "R":
            kch = np.full(100, np.nan)
            for sat, ch in hdr.glonass_slots.items():
                if sat[1:].isdigit() and int(sat[1:]) < 100:
                    kch[int(sat[1:])] = ch
            band = np.array([nm[0] for nm in names])[kk]
            krow = kch[rec["prn"][rows]]
            for b, (f0, df) in GLONASS_FDMA_HZ.items():
                sel = band == b
                f_rows[sel] = f0 + krow[sel] * df
        out["freq_hz"][pos] = f_rows
        code = np.array([_index_of(sig_names, nm) for nm in names], dtype=np.int64)
        out["sig"][pos] = code[kk]
        out["rec"][pos] = rows
    return out, sig_names


def _index_of(names: list[str], name: str) -> int:
    if name not in names:
        names.append(name)
    return names.index(name)


def _sat_codes(rec: dict[str, np.ndarray]) -> tuple[np.ndarray, list[str]]:
    """Per record an index into the returned list of satellite ids."""
    code = rec["sys"].astype(np.int64) * 100 + rec["prn"]
    uniq, inv = np.unique(code, return_inverse=True)
    return inv.astype(np.int64), [f"{chr(c // 100)}{c % 100:02d}" for c in uniq.tolist()]


def _strings(names: list[str], codes: np.ndarray) -> Any:
    """``names[codes]`` as the pandas array a string column gets by default (the ``str``
    dtype in pandas 3, object before), built by one take instead of a Python loop."""
    return pd.Series(np.asarray(names, dtype=object)).take(codes).array


def read_obs(path: str | Path) -> FlightLog:
    """Read a RINEX 2.10/2.11/3.0x observation file (plain, compressed or Hatanaka).

    Returns:
        A :class:`FlightLog` with

        * ``gnss_obs`` (:data:`mavpost.log.GNSS_OBS`): one row per epoch × satellite ×
          signal, in file order (epochs, satellite lines, signals in header order).
          Codes C/L/D/S of one signal (RINEX 3 band + attribute) fill ``pr_m``,
          ``cp_cyc``, ``dop_hz``, ``cn0_dbhz``.  ``lli`` comes from the phase field,
          ``ssi`` from the phase field or, when blank there, from the code, Doppler
          or strength field.  ``freq_hz`` per row; GLONASS FDMA from the header's
          GLONASS SLOT / FRQ # (NaN when the header has none).  Values written as
          exactly 0.000 are missing (NaN), as RINEX allows; rows with all four values
          missing are dropped.  SYS / SCALE FACTOR is applied.
        * ``gnss_epochs`` (:data:`mavpost.log.EPOCHS`): one row per observation epoch
          (flags 0 and 1).  Event records (flags 2-5) are listed in
          ``meta.extra["events"]``; their header lines are applied when they change the
          observation types (flags 3/4).  Cycle-slip records (flag 6) are skipped and
          counted in ``meta.extra["n_cycle_slip_records"]``.
        * ``meta``: marker, receiver, approximate position, sources; ``extra`` holds
          the :class:`ObsHeader` (``"rinex_obs_header"``) and its main fields.

        Epochs are converted to GPS time from the header's time system (GAL, QZS, IRN
        as GPS; BDT + 14 s; GLO/UTC + leap seconds).
    Raises:
        FormatError: the file is not a RINEX observation file, or is truncated or
            garbled; the message names the line.
    """
    p = Path(path)
    data, layers = decompress_file(p)
    crx = "crx" in layers
    raw = split_header(p, data)
    hdr = parse_obs_header(p, raw)
    ctx = _Ctx(p, data, hdr, raw, crx)
    w = _walk_v2(ctx) if hdr.is_v2 else _walk_v3(ctx)
    warnings: list[str] = []
    if w.cut_line is not None:
        if not w.ep_t:
            raise ctx.fail(w.cut_line, "the file ends inside its first epoch record; there "
                           "is no complete epoch to read")
        cut_byte = int(ctx.starts[w.cut_line])
        t_last = float(gps_from_calendar(_cal_seconds(w.ep_t[-1:]), hdr.time_system)[0])
        byte = f"{cut_byte} of the expanded text" if layers else cut_byte
        warnings.append(cut_warning(p, byte, None, f"the epoch record of {ctx.where(w.cut_line)}",
                                    "read up to the last complete epoch", last_gps_s=t_last))
    rec = _records(ctx, w)
    nobs = _nobs_per_record(ctx, rec)
    fpl, off = (5, 0) if hdr.is_v2 else (1 << 20, 3)
    pad = int(nobs.max()) if len(nobs) else 0  # the last column stays NaN / 0
    vals = np.full((len(nobs), pad + 1), np.nan)
    lli = np.zeros((len(nobs), pad + 1), dtype=np.uint8)
    ssi = np.zeros((len(nobs), pad + 1), dtype=np.uint8)
    err = np.full(3, -1, dtype=np.int64)
    if len(nobs):
        _kernel()(ctx.buf, ctx.starts, ctx.ends, rec["line"], nobs, fpl, off, vals, lli, ssi,
                  err)
    if err[0] >= 0:
        raise _kernel_error(ctx, rec, nobs, err, fpl, off)
    vals[vals == 0.0] = np.nan
    cols, sig_names = _long_form(ctx, rec, vals, lli, ssi, pad)
    del vals, lli, ssi, ctx, data  # the text and the wide arrays are no longer needed
    ep_t = gps_from_calendar(_cal_seconds(w.ep_t), hdr.time_system)
    if cols:
        sat_code, sat_names = _sat_codes(rec)
        obs = pd.DataFrame({
            "t_gps_s": ep_t[rec["epoch"][cols["rec"]]],
            "sat": _strings(sat_names, sat_code[cols["rec"]]),
            "signal": _strings(sig_names, cols["sig"]),
            "pr_m": cols["pr_m"], "cp_cyc": cols["cp_cyc"], "dop_hz": cols["dop_hz"],
            "cn0_dbhz": cols["cn0_dbhz"], "lli": cols["lli"], "ssi": cols["ssi"],
            "freq_hz": cols["freq_hz"],
        }, copy=False)
    else:
        obs = GNSS_OBS.empty()
    epochs = EPOCHS.make({
        "t_gps_s": ep_t, "flag": np.asarray(w.ep_flag, dtype=np.uint8),
        "rcv_clock_s": np.asarray(w.ep_clock, dtype=np.float64),
        "n_sat": np.asarray(w.ep_n, dtype=np.int32),
    })
    events = tuple(
        {**{k: v for k, v in ev.items() if k != "t_cal_s"},
         "t_gps_s": float(gps_from_calendar(_cal_seconds([ev["t_cal_s"]]), hdr.time_system)[0])}
        for ev in w.events
    )
    extra: dict[str, Any] = {
        "rinex_obs_header": hdr,
        "rinex_version": hdr.version,
        "antenna": hdr.antenna,
        "antenna_delta_hen_m": hdr.antenna_delta_hen_m,
        "interval_s": hdr.interval_s,
        "time_system": hdr.time_system,
        "obs_types": dict(hdr.obs_types),
        "glonass_slots": dict(hdr.glonass_slots),
        "events": events,
        "n_cycle_slip_records": w.n_slip_records,
        "warnings": warnings,
    }
    meta = Metadata(approx_r_e_m=hdr.approx_r_e_m, marker=hdr.marker, receiver=hdr.receiver,
                    sources=(str(p),), extra=extra)
    return FlightLog(gnss_obs=obs, gnss_epochs=epochs, meta=meta)
