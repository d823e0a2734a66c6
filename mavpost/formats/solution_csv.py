"""Solution CSV: a :class:`~mavpost.log.NavSolution` as a plain text table any CSV reader reads.

Layout: the column header is the first line, one line per epoch below it, nothing else::

    t_gps_s,gps_week,tow_s,lat_deg,lat_sigma_m,lon_deg,lon_sigma_m,h_m,h_sigma_m,vn_mps,...
    1398729600.0,2312,345600.0,78.92911,0.012,11.86508,0.011,...

and beside it the sidecar ``SOLUTION.json`` (same name, suffix ``.json``; see
:func:`mavpost.fileio.sidecar_path`) with the producing configuration::

    {"mavpost": "0.1.0", "solution": "spp", "csv": "spp.csv", "rows": 3279,
     "config": {...}, "columns": {"t_gps_s": "...", ...}}

* ``t_gps_s``: continuous GPS seconds since 1980-01-06 00:00:00 GPST; ``gps_week`` (full
  week number, no 1024 rollover) and ``tow_s`` (time of week, s) are the same instant.
* ``lat_deg, lon_deg`` geodetic WGS84 of the solution's point, ``h_m`` ellipsoidal height;
  ``vn/ve/vd_mps`` velocity v_eb_n; ``roll/pitch/yaw_deg`` 3-2-1 Euler angles of C_nb.
* A 1σ column follows each value: ``lat_sigma_m`` is the north position 1σ,
  ``lon_sigma_m`` east, ``h_sigma_m`` down (= up), ``vn_sigma_mps`` ..., ``roll_sigma_deg``
  .... Further columns (estimated sensor states such as ``bg_x_rps``, ``clk_m``, or the
  GNSS solution's ``n_sat``, ``pl_m``, ``spp_flags``) follow unchanged, in SI units as the
  solution holds them.
* Numbers are written with the shortest repr that reads back to the same float64
  (lat/lon to ~1e-15 deg); NaN is ``nan`` (an epoch without a position has ``nan``
  there).  Degrees convert back to radians to within 1 ulp.

Reading accepts files from other tools too (and gzip/bzip2/zip-compressed ones): leading
``#`` lines are comments (files of mavpost 0.1.0 carry the configuration there as one
JSON line, still read), the first other line is the column header; the core columns
must be present (the error names the file, the header line and the missing columns),
every data line must have as many fields as the header and numbers where numbers belong
(the error names the line).  ``gps_week``/``tow_s`` are derived and not kept in the
table.  The sidecar, when present and naming this CSV, gives the name and configuration.
"""

from __future__ import annotations

import json
import re
from io import StringIO
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost import __version__
from mavpost.errors import FormatError
from mavpost.fileio import atomic_output, jsonable, sidecar_path
from mavpost.formats._io import open_bytes
from mavpost.formats.csvtext import write_csv_to
from mavpost.formats.notes import cut_line_warning
from mavpost.geo.time import week_tow
from mavpost.log import NAV_SOLUTION, FlightLog, Metadata, NavSolution

# (csv value column, csv sigma column, table value column, table sigma column, degrees?)
_CORE: tuple[tuple[str, str, str, str, bool], ...] = (
    ("lat_deg", "lat_sigma_m", "lat_rad", "pn_sigma_m", True),
    ("lon_deg", "lon_sigma_m", "lon_rad", "pe_sigma_m", True),
    ("h_m", "h_sigma_m", "h_m", "pd_sigma_m", False),
    ("vn_mps", "vn_sigma_mps", "vn_mps", "vn_sigma_mps", False),
    ("ve_mps", "ve_sigma_mps", "ve_mps", "ve_sigma_mps", False),
    ("vd_mps", "vd_sigma_mps", "vd_mps", "vd_sigma_mps", False),
    ("roll_deg", "roll_sigma_deg", "roll_rad", "roll_sigma_rad", True),
    ("pitch_deg", "pitch_sigma_deg", "pitch_rad", "pitch_sigma_rad", True),
    ("yaw_deg", "yaw_sigma_deg", "yaw_rad", "yaw_sigma_rad", True),
)
_SIGMA_DEG = {"roll_sigma_deg", "pitch_sigma_deg", "yaw_sigma_deg"}
_SIGMA_CSV = {c[1] for c in _CORE}
REQUIRED = ["t_gps_s", *[c[0] for c in _CORE]]
"""Columns a solution CSV must have (the 1σ columns are optional)."""
_TABLE_COLS = {"t_gps_s", *[c[2] for c in _CORE], *[c[3] for c in _CORE]}
_HEADER_RE = re.compile(r"^# mavpost (\S+) solution (.*?); config: (.*)$")
_TIME_COLS = ("gps_week", "tow_s")
"""Derived time columns written beside ``t_gps_s`` (not kept when reading)."""
_COLUMN_DOCS = {
    "t_gps_s": "GPS time, continuous seconds since 1980-01-06 00:00:00 GPST",
    "gps_week": "GPS week number (full, no 1024 rollover) of t_gps_s",
    "tow_s": "GPS time of week of t_gps_s, s",
    "lat_deg": "geodetic latitude, WGS84, deg", "lat_sigma_m": "north position 1 sigma, m",
    "lon_deg": "longitude, WGS84, deg", "lon_sigma_m": "east position 1 sigma, m",
    "h_m": "ellipsoidal height, m", "h_sigma_m": "down (= up) position 1 sigma, m",
    "vn_mps": "north velocity, m/s", "ve_mps": "east velocity, m/s",
    "vd_mps": "down velocity, m/s",
    "roll_deg": "roll, 3-2-1 Euler angles of C_nb, deg", "pitch_deg": "pitch, deg",
    "yaw_deg": "yaw (heading), deg",
    "pl_m": "3-D protection level: the largest position error one undetected faulty "
            "satellite could cause without the residual test seeing it, m (nan without "
            "redundancy)",
    "spp_flags": "bit flags of the position fix: 1 no position, 2 too few satellites, "
                 "4 not converged, 8 DOP too high, 16 no redundancy (untested), "
                 "32 a satellite excluded by the fault test, 64 residual test failed, "
                 "128 protection level above the limit",
}


def _column_docs(columns: list[str]) -> dict[str, str]:
    schema = {c.name: c.doc for c in NAV_SOLUTION.columns}
    out = {}
    for c in columns:
        doc = _COLUMN_DOCS.get(c)
        if doc is None and c.endswith(("_sigma_mps", "_sigma_deg")):
            doc = f"1 sigma of {c.replace('_sigma', '')}"
        out[c] = doc or schema.get(c, "")
    return out


def csv_columns(sol: NavSolution) -> dict[str, Any]:
    """The columns of ``sol`` as the solution CSV holds them (name → 1-D array, in
    order: time, the core values each with its 1σ in degrees or metres, the rest)."""
    df = sol.table
    t = df["t_gps_s"].to_numpy(np.float64)
    week, tow = week_tow(t)
    out: dict[str, Any] = {"t_gps_s": t, "gps_week": np.asarray(week, dtype=np.int64),
                           "tow_s": np.asarray(tow, dtype=np.float64)}
    for csv_v, csv_s, tab_v, tab_s, deg in _CORE:
        v = df[tab_v].to_numpy(np.float64)
        s = df[tab_s].to_numpy(np.float64) if tab_s in df.columns else np.full(len(df), np.nan)
        out[csv_v] = np.degrees(v) if deg else v
        out[csv_s] = np.degrees(s) if csv_s in _SIGMA_DEG else s
    for c in df.columns:
        if c not in _TABLE_COLS and c not in _TIME_COLS:
            out[str(c)] = df[c].to_numpy()
    return out


def write_solution_csv(path: str | Path, sol: NavSolution) -> Path:
    """Write ``sol`` as a solution CSV and its sidecar (layout: module docstring).

    Both files are written to temporary names and renamed when complete.

    Returns:
        the path of the CSV written.
    """
    out = csv_columns(sol)
    df = sol.table
    target = Path(path)
    side = sidecar_path(target)
    meta = {"mavpost": __version__, "solution": sol.name, "csv": target.name,
            "rows": len(df), "config": jsonable(sol.config, "solution config"),
            "columns": _column_docs(list(out))}
    text = json.dumps(meta, indent=1, allow_nan=False, ensure_ascii=False) + "\n"
    with atomic_output(target) as tmp, atomic_output(side) as tmp_side:
        with open(tmp, "wb") as f:
            write_csv_to(f, out)
        tmp_side.write_text(text, encoding="utf-8")
    return target


def sniff(path: Path, head: bytes) -> bool:
    """True for a mavpost solution CSV, or any CSV whose header line names the core columns."""
    text = head.decode("utf-8", errors="replace")
    lines = text.splitlines()
    if lines and lines[0].startswith("# mavpost ") and " solution " in lines[0]:
        return True
    for line in lines:
        if line.startswith("#"):
            continue
        cols = {c.strip() for c in line.split(",")}
        return all(c in cols for c in REQUIRED)
    return False


def _parse_header(path: Path, comments: list[str]) -> tuple[str, dict[str, Any]]:
    """Name and configuration from the comment line of files of mavpost 0.1.0."""
    name, config = Path(path).stem, {}
    for i, line in enumerate(comments):
        m = _HEADER_RE.match(line)
        if m:
            name = m.group(2)
            try:
                config = json.loads(m.group(3))
            except ValueError as err:
                raise FormatError(path, f"line {i + 1}", f"bad JSON config: {err}") from err
            if not isinstance(config, dict):
                raise FormatError(path, f"line {i + 1}", "the config is not a JSON object")
            break
    return name, config


def _read_sidecar(path: Path) -> tuple[str, dict[str, Any]] | None:
    """Name and configuration from the sidecar of ``path``; None when there is none or it
    belongs to another file (its ``"csv"`` names another file)."""
    side = sidecar_path(path)
    if not side.is_file() or side == path:
        return None
    try:
        doc = json.loads(side.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise FormatError(side, "", f"the sidecar of {path.name} is not valid JSON ({err}); "
                          "repair or delete it") from err
    if not isinstance(doc, dict) or doc.get("csv") != path.name:
        return None
    config = doc.get("config", {})
    if not isinstance(config, dict):
        raise FormatError(side, "", "the sidecar's config is not a JSON object; "
                          "repair or delete it")
    return str(doc.get("solution", path.stem)), config


def read_solution_csv(path: str | Path) -> NavSolution:
    """Read a solution CSV (this module's layout, or another tool's with the same columns).

    Returns:
        the NavSolution: SI/radian table columns, name and config from the sidecar
        (or the comment line of an older file; file stem and ``{}`` when neither).
    Raises:
        FormatError: unreadable file, missing core columns, a line with the wrong number
            of fields, or a non-number in a numeric column (file and line named).  A
            last line cut off (no line end or too few fields) is left out with a warning
            in ``config["warnings"]`` instead.
    """
    p = Path(path)
    try:
        text = open_bytes(p).decode("utf-8")
    except UnicodeDecodeError as err:
        raise FormatError(p, f"byte {err.start}", f"not UTF-8 text: {err.reason}") from err
    lines = text.splitlines()
    n_comment = 0
    while n_comment < len(lines) and lines[n_comment].startswith("#"):
        n_comment += 1
    name, config = _read_sidecar(p) or _parse_header(p, lines[:n_comment])
    if n_comment >= len(lines):
        raise FormatError(p, f"line {n_comment + 1}", "no column header line (empty file?)")
    header_no = n_comment + 1
    columns = [c.strip() for c in lines[n_comment].split(",")]
    missing = [c for c in REQUIRED if c not in columns]
    if missing:
        raise FormatError(p, f"line {header_no}",
                          f"not a solution CSV: missing columns {', '.join(missing)} "
                          f"(the header has {', '.join(columns[:12])}"
                          f"{' ...' if len(columns) > 12 else ''})")
    if len(set(columns)) != len(columns):
        dup = sorted({c for c in columns if columns.count(c) > 1})
        raise FormatError(p, f"line {header_no}", f"duplicate columns {', '.join(dup)}")
    n_sep = len(columns) - 1
    data_lines = lines[n_comment + 1:]
    while data_lines and not data_lines[-1].strip():
        data_lines = data_lines[:-1]
    warnings: list[str] = []
    if data_lines and (not text.endswith(("\n", "\r")) or data_lines[-1].count(",") != n_sep):
        # the last line cut off (a power loss or a stopped copy): read up to the line before
        warnings.append(cut_line_warning(p, header_no + len(data_lines), "CSV line"))
        data_lines = data_lines[:-1]
    for i, line in enumerate(data_lines):
        if line.count(",") != n_sep:
            raise FormatError(
                p, f"line {header_no + 1 + i}",
                f"{line.count(',') + 1} fields where the header has {len(columns)} "
                "(truncated or garbled line)")
    try:
        df = pd.read_csv(StringIO("\n".join(data_lines)), header=None, names=columns,
                         dtype=str, keep_default_na=False, skip_blank_lines=False)
    except (pd.errors.ParserError, ValueError) as err:  # e.g. an unclosed quote
        raise FormatError(p, f"line {header_no + 1}..", f"the CSV does not parse ({err}); "
                          "the file is garbled — re-export it") from err
    table: dict[str, Any] = {}
    for c in columns:
        raw = df[c].str.strip()
        num = pd.to_numeric(raw.replace({"": "nan"}), errors="coerce")
        bad = num.isna() & ~raw.str.lower().isin(["", "nan", "-nan", "+nan"])
        if c in REQUIRED or c in _SIGMA_CSV:
            if bad.any():
                i = int(np.flatnonzero(bad.to_numpy())[0])
                raise FormatError(p, f"line {header_no + 1 + i}",
                                  f"column {c}: {df[c].iloc[i]!r} is not a number")
            table[c] = num.to_numpy(np.float64)
        elif bad.any():
            table[c] = raw.to_numpy()  # a text column from another tool: kept as text
        else:
            table[c] = num.to_numpy()
    t = table["t_gps_s"]
    if np.isnan(t).any():
        i = int(np.flatnonzero(np.isnan(t))[0])
        raise FormatError(p, f"line {header_no + 1 + i}", "t_gps_s is empty or nan")
    out: dict[str, Any] = {"t_gps_s": t}
    for csv_v, csv_s, tab_v, tab_s, deg in _CORE:
        v = table[csv_v]
        out[tab_v] = np.radians(v) if deg else v
        if csv_s in table:
            s = table[csv_s]
            out[tab_s] = np.radians(s) if csv_s in _SIGMA_DEG else s
    for c in columns:
        if c not in REQUIRED and c not in _SIGMA_CSV and c not in _TIME_COLS:
            out[c] = table[c]
    order = ["t_gps_s", *[core[2] for core in _CORE],
             *[core[3] for core in _CORE if core[3] in out]]
    frame = pd.DataFrame({k: out[k] for k in order + [k for k in out if k not in order]})
    if warnings:
        config = {**config, "warnings": warnings}
    return NavSolution(frame, name=name, config=config)


def _meta(path: str | Path, sol: NavSolution) -> Metadata:
    return Metadata(sources=(str(path),),
                    extra={"warnings": list(sol.config.get("warnings", []))})


def read(path: str | Path) -> FlightLog:
    """A solution CSV opened as a log: the solution becomes the log's reference trajectory
    (the use: a reference navigation system exported as CSV)."""
    sol = read_solution_csv(path)
    return FlightLog(reference=sol, meta=_meta(path, sol))


def read_all(path: str | Path) -> tuple[FlightLog, dict[str, NavSolution]]:
    """The file as what it is, a solution: an empty log (sources only) and ``{name: sol}``."""
    sol = read_solution_csv(path)
    return FlightLog(meta=_meta(path, sol)), {sol.name: sol}
