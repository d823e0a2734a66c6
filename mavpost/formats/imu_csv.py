"""IMU samples in a delimited text file (CSV), timed by a column or by an RTKLIB ``.tag`` file.

Many small loggers write IMU samples as text lines with the sensor's own tick counter
and let RTKLIB's stream server (``str2str``, RTKNAVI) record, beside the file, a
*time-tag* file (``<file>.tag``) that says when each write arrived on the GPS time
scale.  This reader maps such a file into the :data:`~mavpost.log.IMU` table with a
documented **column mapping** (:class:`ImuCsvMapping`), given in a small TOML file or
on the command line:

.. code-block:: toml

    [imu_csv]
    columns = ["acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "tick"]
    acc_unit = "g"            # g | mps2
    gyro_unit = "dps"         # dps (°/s) | rps (rad/s)
    time = "tick"             # tick (+ .tag) | gps_s | gpst_posix_s | unix_utc_s
    tick_unit = "ms"          # ms | us | s  (only for time = "tick")
    mount_rpy_deg = [180, 0, -90]   # or: axes = ["-y", "-x", "-z"]
    # delimiter = ","  header_lines = 0  g_mps2 = 9.80665  tag = "other.tag"
    # time_offset_s = -0.045  (added to every sample time: a latency the time tags miss)

* ``columns`` names every field of a line in file order: ``acc_x``/``acc_y``/``acc_z``
  (specific force, sensor axes), ``gyro_x``/``gyro_y``/``gyro_z`` (angular rate),
  ``temp_degc``, the time column (``tick`` or ``time``) and ``skip`` for anything else.
* Time kinds: ``gps_s`` continuous GPS seconds; ``gpst_posix_s`` GPS time counted as
  POSIX seconds (RTKLIB's ``gtime_t`` style: 1980-01-06 is 315964800); ``unix_utc_s``
  POSIX UTC (leap seconds added); ``tick`` a free-running counter, mapped to GPS time
  through the ``.tag`` file (below).
* Mounting: ``mount_rpy_deg`` are the 3-2-1 Euler angles (roll, pitch, yaw, degrees) of
  ``C_bs``, the rotation from the sensor axes s to the body axes b (x forward, y right,
  z down): ``f_b = C_bs f_s``.  ``axes`` gives the same as signed sensor axes along
  body x, y, z (``["-y", "-x", "-z"]`` is rpy (180, 0, -90)).  Without either the
  sensor axes are taken as body axes and a warning says so.

Line rules: the first and the last line may be partial (a stream opened or cut in the
middle of a line); they are skipped when their field count or numbers are wrong, and a
cut last line is reported in ``meta.extra["warnings"]`` with its byte offset.  A bad
line elsewhere is a :class:`~mavpost.errors.FormatError` naming the line.

The ``.tag`` time mapping (RTKLIB's time-tag file: a 60-byte text header ``TIMETAG
RTKLIB ...``, uint32 ``tick_f`` ms, uint32 GPST seconds (POSIX style) and float64
fraction of the start, then pairs of uint32 ``(ms since start, file size after the
write)``): each complete line's arrival time is that of the first write after which
the file held the whole line.  Arrival times lag the samples by a transport delay
that is never negative, so the sample clock is fitted to the *lower envelope* of the
arrival times, ``t_gps = a + b·tick`` (a linear programme: the line below every point
with the least mean distance).  The fitted scale ``b`` (the tick's rate error) and the
median lag above the envelope go into ``meta.extra["imu_csv"]``.  The remaining
constant (the smallest transport delay, and the sensor's own filter delay) is not
observable from the file; where it has been measured against the GNSS (e.g. by
``benchmarks/bench_walk_time_offset.py``) ``time_offset_s`` adds it to every sample time
(negative: the samples are older than their arrival says).

Written by hand: the parsing is pandas' CSV reader; no library reads RTKLIB time tags
or applies a sensor mounting.
"""

from __future__ import annotations

import dataclasses
import io
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import ConfigError, FormatError
from mavpost.formats.notes import cut_warning
from mavpost.formats.timefit import lower_envelope_fit
from mavpost.geo.rotations import C_from_euler
from mavpost.geo.time import UNIX_MINUS_GPS_EPOCH_S, gps_from_unix
from mavpost.log import IMU, FlightLog, Metadata

TAG_MAGIC = b"TIMETAG RTKLIB"
TAG_HEADER_BYTES = 60
"""Text header of an RTKLIB time-tag file; tick_f, start seconds and fraction follow."""
_TAG_START_BYTES = TAG_HEADER_BYTES + 16

G0_MPS2 = 9.80665
"""Standard gravity, the unit "g" of accelerometer logs."""

_QUANTITIES = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")
_COLUMN_NAMES = frozenset((*_QUANTITIES, "temp_degc", "tick", "time", "skip"))
_TIME_KINDS = ("tick", "gps_s", "gpst_posix_s", "unix_utc_s")
_TICK_S = {"ms": 1e-3, "us": 1e-6, "s": 1.0}
_ACC_UNITS = {"g": None, "mps2": 1.0}
_GYRO_UNITS = {"dps": math.pi / 180.0, "rps": 1.0}
_AXES = {"x": 0, "y": 1, "z": 2}
MAX_TICK_RATE_ERROR = 1e-3
"""A fitted tick scale further than this from 1 means the tick unit or the tag is wrong."""


@dataclass(frozen=True)
class ImuCsvMapping:
    """How the fields of an IMU CSV line map into the IMU table (module docstring).

    Attributes:
        columns: the name of every field in file order.
        acc_unit: ``"g"`` or ``"mps2"``.
        gyro_unit: ``"dps"`` or ``"rps"``.
        time: ``"tick"``, ``"gps_s"``, ``"gpst_posix_s"`` or ``"unix_utc_s"``.
        tick_unit: ``"ms"``, ``"us"`` or ``"s"`` (``time == "tick"``).
        C_bs: (3, 3) rotation sensor → body, row-major.
        mount_given: False when the mounting was not stated (identity assumed).
        delimiter: field separator.
        header_lines: lines to skip at the top (column titles).
        g_mps2: the value of one g.
        tag: the time-tag file; None means ``<file>.tag``.
        time_offset_s: added to every sample's time (a latency measured elsewhere).
    """

    columns: tuple[str, ...] = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "tick")
    acc_unit: str = "g"
    gyro_unit: str = "dps"
    time: str = "tick"
    tick_unit: str = "ms"
    C_bs: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    mount_given: bool = False
    delimiter: str = ","
    header_lines: int = 0
    g_mps2: float = G0_MPS2
    tag: str | None = None
    time_offset_s: float = 0.0
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        cols = list(self.columns)
        bad = [c for c in cols if c not in _COLUMN_NAMES]
        if bad:
            raise ConfigError(f"IMU CSV columns: unknown names {bad}; use "
                              f"{', '.join(sorted(_COLUMN_NAMES))}")
        missing = [q for q in _QUANTITIES if q not in cols]
        if missing:
            raise ConfigError(f"IMU CSV columns: {missing} missing; all six of "
                              f"{', '.join(_QUANTITIES)} are needed")
        dup = sorted({c for c in cols if c != "skip" and cols.count(c) > 1})
        if dup:
            raise ConfigError(f"IMU CSV columns: {dup} named more than once")
        if self.time not in _TIME_KINDS:
            raise ConfigError(f"IMU CSV time = {self.time!r}: use one of {', '.join(_TIME_KINDS)}")
        if self.time_column not in cols:
            raise ConfigError(f"IMU CSV columns: no '{self.time_column}' column for "
                              f"time = {self.time!r}")
        if self.acc_unit not in _ACC_UNITS:
            raise ConfigError(f"IMU CSV acc_unit = {self.acc_unit!r}: use g or mps2")
        if self.gyro_unit not in _GYRO_UNITS:
            raise ConfigError(f"IMU CSV gyro_unit = {self.gyro_unit!r}: use dps or rps")
        if not math.isfinite(self.time_offset_s) or abs(self.time_offset_s) > 10.0:
            raise ConfigError(f"IMU CSV time_offset_s = {self.time_offset_s}: give a latency "
                              "in seconds (within ±10 s)")
        if self.tick_unit not in _TICK_S:
            raise ConfigError(f"IMU CSV tick_unit = {self.tick_unit!r}: use ms, us or s")
        C = np.asarray(self.C_bs, dtype=float)
        if C.shape != (3, 3) or not np.allclose(C @ C.T, np.eye(3), atol=1e-9) \
                or np.linalg.det(C) < 0:
            raise ConfigError("IMU CSV mounting: not a rotation (a mirrored axis set "
                              "cannot be a sensor mounting; check the signs)")

    @property
    def time_column(self) -> str:
        """The name of the column that holds time: ``tick`` or ``time``."""
        return "tick" if self.time == "tick" else "time"

    def describe(self) -> dict[str, Any]:
        """The mapping as plain values, for metadata and ``inspect``."""
        d = asdict(self)
        d["columns"] = list(self.columns)
        d["C_bs"] = [list(r) for r in self.C_bs]
        return d


DEFAULT_MAPPING = ImuCsvMapping()
"""The layout the registry recognises: ``ax,ay,az`` (g), ``gx,gy,gz`` (°/s), ``tick`` (ms)
with an RTKLIB ``.tag`` file beside it (the layout of rtklibexplorer's GNSS_IMU logger)."""


def C_bs_from_axes(axes: Sequence[str]) -> np.ndarray:
    """(3, 3) ``C_bs`` from signed sensor axes along body x, y, z, e.g. ``["-y", "-x", "-z"]``."""
    if len(axes) != 3:
        raise ConfigError(f"IMU axes {list(axes)}: give three, e.g. -y,-x,-z")
    C = np.zeros((3, 3))
    for i, a in enumerate(axes):
        s = a.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        name = s.lstrip("+-")
        if name not in _AXES:
            raise ConfigError(f"IMU axes: {a!r} is not one of x, y, z, -x, -y, -z")
        C[i, _AXES[name]] = sign
    if sorted(np.flatnonzero(C.any(axis=0)).tolist()) != [0, 1, 2]:
        raise ConfigError(f"IMU axes {list(axes)}: each sensor axis must appear once")
    return C


def mapping_from_dict(d: Mapping[str, Any], where: str = "IMU CSV mapping") -> ImuCsvMapping:
    """An :class:`ImuCsvMapping` from plain values (a TOML table; keys as in the module
    docstring, missing keys take :data:`DEFAULT_MAPPING`'s values)."""
    known = {"columns", "acc_unit", "gyro_unit", "time", "tick_unit", "mount_rpy_deg", "axes",
             "delimiter", "header_lines", "g_mps2", "tag", "time_offset_s"}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown}; known: {', '.join(sorted(known))}")
    kw: dict[str, Any] = {}
    for k in ("acc_unit", "gyro_unit", "time", "tick_unit", "delimiter", "tag"):
        if k in d:
            kw[k] = str(d[k])
    if "columns" in d:
        cols = d["columns"]
        kw["columns"] = tuple(str(c).strip() for c in
                              (cols.split(",") if isinstance(cols, str) else cols))
    try:
        if "header_lines" in d:
            kw["header_lines"] = int(d["header_lines"])
        if "g_mps2" in d:
            kw["g_mps2"] = float(d["g_mps2"])
        if "time_offset_s" in d:
            kw["time_offset_s"] = float(d["time_offset_s"])
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{where}: {err}") from err
    if "mount_rpy_deg" in d and "axes" in d:
        raise ConfigError(f"{where}: give mount_rpy_deg or axes, not both")
    if "mount_rpy_deg" in d:
        rpy = d["mount_rpy_deg"]
        if isinstance(rpy, str):
            rpy = rpy.split(",")
        try:
            r, p, y = (math.radians(float(v)) for v in rpy)
        except (TypeError, ValueError) as err:
            raise ConfigError(f"{where}: mount_rpy_deg needs three numbers (roll, pitch, "
                              f"yaw in degrees), got {rpy!r}") from err
        C = np.asarray(C_from_euler(r, p, y))
        C[np.abs(C) < 1e-15] = 0.0
        kw["C_bs"], kw["mount_given"] = tuple(tuple(float(v) for v in row) for row in C), True
    elif "axes" in d:
        ax = d["axes"]
        C = C_bs_from_axes(ax.split(",") if isinstance(ax, str) else ax)
        kw["C_bs"], kw["mount_given"] = tuple(tuple(float(v) for v in row) for row in C), True
    return ImuCsvMapping(**kw)


def with_mounting(mapping: ImuCsvMapping, *, axes: str | Sequence[str] | None = None,
                  rpy_deg: str | Sequence[float] | None = None) -> ImuCsvMapping:
    """``mapping`` with its mounting replaced (``axes`` like ``"-y,-x,-z"`` or ``rpy_deg``
    like ``"180,0,-90"``, as in the TOML keys)."""
    d: dict[str, Any] = {"axes": axes} if axes is not None else {"mount_rpy_deg": rpy_deg}
    mount = mapping_from_dict(d, "IMU mounting")
    return dataclasses.replace(mapping, C_bs=mount.C_bs, mount_given=True)


def load_mapping(path: str | Path) -> ImuCsvMapping:
    """Read an :class:`ImuCsvMapping` from a TOML file (an ``[imu_csv]`` table, or the keys
    at the top level)."""
    p = Path(path)
    try:
        d = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError(f"{p}: cannot read the IMU CSV mapping ({err.strerror})") from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: not valid TOML ({err})") from err
    table = d.get("imu_csv", d)
    if not isinstance(table, Mapping):
        raise ConfigError(f"{p}: [imu_csv] must be a table")
    return mapping_from_dict(table, str(p))


def sidecar_mapping(path: Path) -> Path | None:
    """The mapping file that belongs to ``path`` when one lies beside it:
    ``<file>.toml``, else ``imu_csv.toml`` in the same folder."""
    for cand in (path.with_name(path.name + ".toml"), path.with_name("imu_csv.toml")):
        if cand.is_file():
            return cand
    return None


# --- time tags ------------------------------------------------------------------------


@dataclass(frozen=True)
class TimeTag:
    """An RTKLIB time-tag file.

    Attributes:
        t0_gps_s: GPS time of tick 0 (the start of the recording).
        tick_ms: (K,) ms since the start of each write.
        size_bytes: (K,) size of the tagged file after each write.
    """

    t0_gps_s: float
    tick_ms: np.ndarray
    size_bytes: np.ndarray


def read_tag(path: str | Path) -> tuple[TimeTag, list[str]]:
    """Read an RTKLIB time-tag file; returns it and warnings (a cut last record).

    Raises:
        FormatError: not a time-tag file, or sizes that go backwards.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise FormatError(p, "", f"cannot read the time-tag file ({err.strerror})") from err
    if not raw.startswith(TAG_MAGIC) or len(raw) < _TAG_START_BYTES:
        raise FormatError(p, "byte 0", "not an RTKLIB time-tag file (no 'TIMETAG RTKLIB' "
                          "header); give the file's time another way (IMU CSV time =)")
    sec = int.from_bytes(raw[TAG_HEADER_BYTES + 4:TAG_HEADER_BYTES + 8], "little")
    frac = float(np.frombuffer(raw, "<f8", 1, TAG_HEADER_BYTES + 8)[0])
    if not (0.0 <= frac < 1.0) or sec < UNIX_MINUS_GPS_EPOCH_S:
        raise FormatError(p, f"byte {TAG_HEADER_BYTES + 4}",
                          f"start time {sec} + {frac} is not a GPS time; the tag file is damaged")
    body = raw[_TAG_START_BYTES:]
    n = len(body) // 8
    warnings = []
    if len(body) % 8:
        warnings.append(f"{p}: the time-tag file ends inside a record at byte "
                        f"{_TAG_START_BYTES + 8 * n}; read up to the last complete record")
    pairs = np.frombuffer(body, "<u4", 2 * n).reshape(n, 2).astype(np.int64)
    tick, size = pairs[:, 0], pairs[:, 1]
    back = np.flatnonzero(np.diff(size) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise FormatError(p, f"byte {_TAG_START_BYTES + 8 * k}",
                          "file sizes in the time tags go backwards; the tag file is damaged")
    t0 = float(sec - UNIX_MINUS_GPS_EPOCH_S) + frac
    return TimeTag(t0, tick, size), warnings


# --- reading --------------------------------------------------------------------------


def _line_bounds(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive, after the newline) byte offsets of every line."""
    buf = np.frombuffer(data, np.uint8)
    nl = np.flatnonzero(buf == 0x0A)
    ends = nl + 1
    if len(data) and (nl.size == 0 or nl[-1] != len(data) - 1):
        ends = np.append(ends, len(data))
    starts = np.concatenate([[0], ends[:-1]]).astype(np.int64)
    return starts, ends.astype(np.int64)


def _parse_line(text: bytes, n_fields: int, delimiter: str) -> bool:
    parts = text.strip().decode("ascii", "replace").split(delimiter)
    if len(parts) != n_fields:
        return False
    try:
        vals = [float(v) for v in parts]
    except ValueError:
        return False
    return all(math.isfinite(v) for v in vals)


def read_imu_csv(path: str | Path, mapping: ImuCsvMapping | None = None) -> FlightLog:
    """Read IMU samples from a CSV file with its column mapping.

    Args:
        path: the CSV file.
        mapping: how to read it; None takes the sidecar TOML (:func:`sidecar_mapping`)
            or :data:`DEFAULT_MAPPING`.
    Returns:
        a FlightLog with ``imu`` (body frame, SI units, GPS time); ``meta.extra["imu_csv"]``
        holds the mapping, the line counts and the tick fit; ``meta.extra["warnings"]``
        what the reader had to skip or assume.
    Raises:
        FormatError: an unreadable file, a bad line in the middle, a missing or damaged
            time-tag file.
        ConfigError: a bad mapping.
    """
    p = Path(path)
    warnings: list[str] = []
    if mapping is None:
        side = sidecar_mapping(p)
        mapping = load_mapping(side) if side is not None else DEFAULT_MAPPING
    if not mapping.mount_given:
        warnings.append(f"{p}: the IMU mounting is not given; the sensor axes are taken as "
                        "the body axes (x forward, y right, z down). State it with "
                        "mount_rpy_deg or axes in the IMU CSV mapping")
    try:
        data = p.read_bytes()
    except OSError as err:
        raise FormatError(p, "", f"cannot read the file ({err.strerror})") from err
    if not data.strip():
        raise FormatError(p, "byte 0", "the file is empty")
    starts, ends = _line_bounds(data)
    first = mapping.header_lines
    if starts.size <= first:
        raise FormatError(p, "line 1", "no IMU sample lines in the file")
    ncol = len(mapping.columns)
    lo, hi = first, int(starts.size)
    skipped_first = skipped_last = False
    if not _parse_line(data[starts[lo]:ends[lo]], ncol, mapping.delimiter):
        lo += 1
        skipped_first = True
    if hi > lo and not _parse_line(data[starts[hi - 1]:ends[hi - 1]], ncol, mapping.delimiter):
        hi -= 1
        skipped_last = True
    if hi <= lo:
        raise FormatError(p, f"line {first + 1}", f"no complete IMU sample line of {ncol} "
                          f"fields ({', '.join(mapping.columns)}); check the column mapping")
    body = data[starts[lo]:ends[hi - 1]]
    try:
        df = pd.read_csv(io.BytesIO(body), sep=mapping.delimiter, header=None,
                         names=list(range(ncol)), dtype=np.float64, engine="c")
    except (ValueError, pd.errors.ParserError) as err:
        bad = next((k for k in range(lo, hi) if not _parse_line(
            data[starts[k]:ends[k]], ncol, mapping.delimiter)), lo)
        raise FormatError(p, f"line {bad + 1}", f"not {ncol} numbers "
                          f"({', '.join(mapping.columns)}): {err}; fix or cut the line") from err
    vals = df.to_numpy(np.float64)
    if vals.shape[0] != hi - lo or not np.isfinite(vals).all():
        bad_rows = np.flatnonzero(~np.isfinite(vals).all(axis=1))
        k = lo + (int(bad_rows[0]) if bad_rows.size else 0)
        raise FormatError(p, f"line {k + 1}", f"not {ncol} numbers "
                          f"({', '.join(mapping.columns)}); fix or cut the line")
    col = {name: vals[:, i] for i, name in enumerate(mapping.columns) if name != "skip"}

    stamp = col[mapping.time_column]
    extra: dict[str, Any] = {"mapping": mapping.describe(), "lines_read": hi - lo,
                             "first_line": lo + 1, "last_line": hi}
    if mapping.time == "tick":
        t, fit = _tick_times(p, mapping, stamp, ends[lo:hi], lo, b"\r" in data, warnings)
        extra["tick_fit"] = fit
    elif mapping.time == "gps_s":
        t = stamp
    elif mapping.time == "gpst_posix_s":
        t = stamp - UNIX_MINUS_GPS_EPOCH_S
    else:
        t = np.asarray(gps_from_unix(stamp), dtype=np.float64)
    if mapping.time_offset_s:
        t = t + mapping.time_offset_s
        extra["time_offset_s"] = mapping.time_offset_s
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = lo + int(back[0]) + 1
        raise FormatError(p, f"line {k + 1}", "time goes backwards (a counter reset or "
                          "lines out of order); split the file at that line")
    if skipped_first and lo > first:
        extra["skipped_first_line"] = True
    if skipped_last:
        warnings.append(cut_warning(p, int(starts[hi]), None, "a line",
                                    "read up to the last complete line", last_gps_s=float(t[-1])))

    acc_scale = mapping.g_mps2 if mapping.acc_unit == "g" else 1.0
    gyro_scale = _GYRO_UNITS[mapping.gyro_unit]
    C = np.asarray(mapping.C_bs, dtype=np.float64)
    f_s = np.column_stack([col["acc_x"], col["acc_y"], col["acc_z"]]) * acc_scale
    w_s = np.column_stack([col["gyro_x"], col["gyro_y"], col["gyro_z"]]) * gyro_scale
    f_b, w_b = f_s @ C.T, w_s @ C.T
    table: dict[str, Any] = {"t_gps_s": t,
                             "gyro_x_rps": w_b[:, 0], "gyro_y_rps": w_b[:, 1],
                             "gyro_z_rps": w_b[:, 2],
                             "acc_x_mps2": f_b[:, 0], "acc_y_mps2": f_b[:, 1],
                             "acc_z_mps2": f_b[:, 2]}
    if "temp_degc" in col:
        table["temp_degc"] = col["temp_degc"]
    meta = Metadata(sources=(str(p),), extra={"format": "imu_csv", "imu_csv": extra,
                                              "warnings": warnings})
    return FlightLog(imu=IMU.make(table), meta=meta)


def _tick_times(p: Path, mapping: ImuCsvMapping, tick: np.ndarray, line_ends: np.ndarray,
                first_line_index: int, has_cr: bool, warnings: list[str]
                ) -> tuple[np.ndarray, dict[str, Any]]:
    """GPS times of samples from their tick and the time-tag file (module docstring)."""
    tag_path = Path(mapping.tag) if mapping.tag else p.with_name(p.name + ".tag")
    if not tag_path.is_absolute() and mapping.tag:
        tag_path = p.parent / tag_path
    if not tag_path.is_file():
        raise FormatError(p, "", f"time = tick needs the RTKLIB time-tag file {tag_path.name} "
                          "beside it (or tag = in the mapping, or another time column)")
    tag, tag_warn = read_tag(tag_path)
    warnings += tag_warn
    x_all = tick * _TICK_S[mapping.tick_unit]
    if np.ptp(x_all) <= 0:
        raise FormatError(p, "tick column", "the tick does not advance; check the column "
                          "mapping")
    best = _tag_fit(tag, x_all, line_ends)
    crlf = False
    if not has_cr:
        # A recording made with CRLF line ends and copied with LF ends (git, FTP text mode)
        # has every tagged size one byte per line larger: try that too, keep the tighter fit.
        alt = _tag_fit(tag, x_all, line_ends + first_line_index + np.arange(1, line_ends.size + 1))
        # the right sizes give a tick rate near the GPS clock's (the wrong ones are off by
        # the share of the line ends in the bytes, here 2 %)
        if alt is not None and (best is None or abs(alt[1] - 1.0) < abs(best[1] - 1.0)):
            best, crlf = alt, True
    if best is None:
        raise FormatError(tag_path, "byte 76", f"the time tags do not cover two lines of "
                          f"{p.name}; "
                          "is it the tag file of this CSV?")
    a, b, seen, _, lag = best
    if abs(b - 1.0) > MAX_TICK_RATE_ERROR:
        raise FormatError(p, "tick column", f"the tick runs at {b:.6f}× the GPS clock of "
                          "the time tags; "
                          f"the tick unit ({mapping.tick_unit}) or the tag file is wrong")
    t = a + b * x_all
    if not seen.all():
        warnings.append(f"{p}: {int((~seen).sum())} lines after the last time tag are timed "
                        "by extrapolating the tick fit")
    fit = {"tag_file": str(tag_path), "scale": b, "rate_error_ppm": (b - 1.0) * 1e6,
           "offset_gps_s": a, "median_lag_s": float(np.median(lag)),
           "max_lag_s": float(np.max(lag)), "tag_start_gps_s": tag.t0_gps_s,
           "crlf_corrected": crlf}
    return t, fit


def _tag_fit(tag: TimeTag, x: np.ndarray, line_ends: np.ndarray
             ) -> tuple[float, float, np.ndarray, float, np.ndarray] | None:
    """Lower-envelope fit of arrival times against the sample clock ``x`` (s):
    ``(a, b, lines covered by the tags, mean lag s, lags s)``, or None for < 2 lines."""
    j = np.searchsorted(tag.size_bytes, line_ends, side="left")
    seen = j < tag.size_bytes.size
    xs = x[seen]
    if xs.size < 2 or np.ptp(xs) <= 0:
        return None
    t_arr = tag.t0_gps_s + tag.tick_ms[j[seen]] * 1e-3
    a, b = lower_envelope_fit(xs, t_arr)
    lag = t_arr - (a + b * xs)
    return a, b, seen, float(np.mean(lag)), lag


# --- registry hooks -------------------------------------------------------------------


def _looks_like_layout(head: bytes, mapping: ImuCsvMapping) -> bool:
    lines = head.split(b"\n")[mapping.header_lines:-1]  # the last may be cut by the head
    if len(lines) < 3:
        return False
    body = lines[1:]  # the first may be partial
    good = sum(_parse_line(ln, len(mapping.columns), mapping.delimiter) for ln in body)
    return good >= max(2, int(0.9 * len(body)))


def sniff(path: Path, head: bytes) -> bool:
    """True for a CSV of IMU samples that mavpost can time: a sidecar mapping TOML beside
    it, or the default layout (7 numbers a line) with an RTKLIB ``.tag`` file beside it."""
    side = sidecar_mapping(path)
    if side is not None:
        try:
            mapping = load_mapping(side)
        except ConfigError:
            return False
        return _looks_like_layout(head, mapping)
    tag = path.with_name(path.name + ".tag")
    if not tag.is_file():
        return False
    try:
        with tag.open("rb") as f:
            if f.read(len(TAG_MAGIC)) != TAG_MAGIC:
                return False
    except OSError:
        return False
    return _looks_like_layout(head, DEFAULT_MAPPING)


def read(path: str | Path, mapping: ImuCsvMapping | None = None) -> FlightLog:
    """Registry entry: :func:`read_imu_csv`."""
    return read_imu_csv(path, mapping)


def sniff_with(path: Path, head: bytes, options: Mapping[str, Any]) -> bool:
    """Registry hook with reader options: a ``mapping`` given there is matched against the
    file's lines (no tag file needed unless the mapping times by tick)."""
    mapping = options.get("mapping")
    if not isinstance(mapping, ImuCsvMapping):
        return sniff(path, head)
    return _looks_like_layout(head, mapping)
