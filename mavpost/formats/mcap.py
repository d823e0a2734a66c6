"""MCAP, the project container: a whole :class:`~mavpost.log.FlightLog` plus solutions.

:func:`write_mcap` stores every channel of a log (and any number of named
:class:`~mavpost.log.NavSolution` s) in one MCAP file that `Foxglove
<https://foxglove.dev>`_ opens as it is; :func:`read_mcap` gives back the same tables.

Time convention
    Every message's ``log_time`` and ``publish_time`` and every ROS header ``stamp`` is
    **GPS time on the POSIX epoch without leap seconds**:
    ``ns = (t_gps_s + 315964800) · 1e9``, i.e. nanoseconds since 1970-01-01 counted on
    the GPS scale.  Foxglove therefore shows the GPS calendar time (what RINEX epoch
    lines show; 18 s ahead of UTC since 2017), and the conversion needs no leap-second
    table, so it is exact: the stamp is within 0.5 ns of ``t_gps_s``, and float64
    ``t_gps_s`` → integer ns → float64 comes back bit-identical for any time after
    1980-04-12 (t ≥ 2²³ s, where float64 spacing exceeds 1 ns; today's ~0.24 µs).  ROS stamps
    (``int32 sec``) overflow in January 2038.  JSON messages also carry the exact
    ``t_gps_s`` as a number.

Topics (schema name, encoding; CDR is little-endian XCDR1 as ROS 2 writes it)
    ============================== ===================================== ==========
    ``/imu``                       ``sensor_msgs/msg/Imu``               ros2msg/cdr
    ``/imu/temperature``           ``sensor_msgs/msg/Temperature``       ros2msg/cdr
    ``/imu/saturation``            ``mavpost.ImuSaturation``             jsonschema/json
    ``/imu/extra``                 ``mavpost.ImuExtra``                  jsonschema/json
    ``/baro``                      ``mavpost.Baro``                      jsonschema/json
    ``/airspeed``                  ``mavpost.Airspeed``                  jsonschema/json
    ``/gnss/obs``                  ``mavpost.GnssObsEpoch``              jsonschema/json
    ``/gnss/epochs``               ``mavpost.GnssEpoch``                 jsonschema/json
    ``/gnss/ephemeris``            ``mavpost.Ephemeris``                 jsonschema/json
    ``/gnss/glonass_ephemeris``    ``mavpost.GlonassEphemeris``          jsonschema/json
    ``/gnss/receiver_pvt``         ``mavpost.ReceiverPvt``               jsonschema/json
    ``/gnss/receiver_pvt/fix``     ``foxglove.LocationFix``              jsonschema/json
    ``/laser/scan``                ``sensor_msgs/msg/LaserScan``         ros2msg/cdr
    ``/laser/pose``                ``mavpost.LaserPose``                 jsonschema/json
    ``/reference``                 ``mavpost.NavSolution``               jsonschema/json
    ``/reference/fix``             ``foxglove.LocationFix``              jsonschema/json
    ``/solutions/<key>``           ``mavpost.NavSolution``               jsonschema/json
    ``/solutions/<key>/fix``       ``foxglove.LocationFix``              jsonschema/json
    ============================== ===================================== ==========

    * IMU vectors are in mavpost's body frame b (x forward, y right, z down; frame_id
      ``base_link_frd``), not ROS's FLU; mean rates over the interval ending at the
      stamp.  There is no orientation: ``orientation_covariance[0] = -1`` (the ROS
      convention) and the rate/acceleration covariances are 0 ("unknown").
    * Temperature, saturation and extra-column messages exist only for the IMU rows
      that have them (finite temperature, non-zero flags, extra columns present).
    * JSON schemas are generated from the table schemas in :mod:`mavpost.log`; each
      property's description gives the meaning and unit.  ``null`` stands for NaN
      (strict JSON has no NaN; ±inf are stored as ``null`` too).  Extra columns
      (estimated sensor states of a solution, say) are further properties.
    * GNSS observations: one message per receiver epoch, ``{"t_gps_s", "rows": [...]}``
      with one object per satellite and signal (Foxglove message paths such as
      ``/gnss/obs.rows[:]{sat=="G05"}.cn0_dbhz`` plot them).
    * Beam angles follow ROS and :class:`~mavpost.log.LaserScans` alike: from the laser's
      forward axis, positive to the left.
    * Laser scans: ``sensor_msgs/msg/LaserScan`` (CDR) rather than the JSON
      ``foxglove.LaserScan``: it is the ROS standard every tool reads, it is binary
      (a 91-beam scan is 424 bytes, not ~1.5 kB of JSON text), and it says what "no
      return" is (``range_max``), which foxglove.LaserScan cannot.  No return (NaN in
      :class:`~mavpost.log.LaserScans`) is written as ``+inf`` (REP 117); on reading, any
      non-finite range or one outside ``[range_min, range_max]`` is NaN again, so a
      range above ``max_range_m`` is a no-return both ways.  Ranges are float32 in the
      message (round trip to 6e-8 relative, < 3 µm at 40 m; exact for float32 values);
      the exact beam angles, ``max_range_m`` and ``range_sigma_m`` are in the metadata.
    * Message ``sequence`` is the row index in the table the topic belongs to, so side
      topics (temperature, saturation, fixes, laser poses) join their rows exactly.

Metadata record ``mavpost`` (string → JSON text)
    ``format`` ``"mavpost-mcap"``, ``format_version`` ``"1"``, ``mavpost_version``,
    ``time_convention``, ``meta`` (:class:`~mavpost.log.Metadata` as JSON: lever arms,
    boresight, sensor specs, sources, extra), ``iono``, and ``tables``: for each table
    its columns and dtypes (so the optional columns and dtypes come back as written),
    the laser beam layout, and for each solution its key, name and configuration.

Reading gives ``(log, solutions)``: the FlightLog (``log.reference`` is the reference
solution) and a dict of the other solutions by key.  ``log.meta.sources`` is the sources
stored in the file followed by the MCAP file itself.  Tuples inside ``meta.extra`` and
solution configs come back as lists and dataclasses as dicts (JSON).

Speed: the fixed-layout CDR messages (Imu, Temperature, LaserScan) are packed and
unpacked with numpy structured arrays, all messages of a topic at once: the pure-Python
CDR of ``mcap-ros2-support`` costs tens of µs per message, i.e. seconds for an
hour of 100 Hz IMU, against ~1 µs here.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import pandas as pd

from mavpost import __version__
from mavpost.errors import FormatError, SchemaError
from mavpost.fileio import atomic_output, jsonable
from mavpost.formats._io import compression_of, open_bytes
from mavpost.formats.csvtext import json_rows, template_rows
from mavpost.formats.notes import cut_warning
from mavpost.log import (
    AIRSPEED,
    BARO,
    EPHEMERIS,
    EPOCHS,
    GLONASS_EPHEMERIS,
    GNSS_OBS,
    IMU,
    IMU_ACC,
    IMU_GYRO,
    NAV_SOLUTION,
    RECEIVER_PVT,
    FlightLog,
    LaserScans,
    Metadata,
    NavSolution,
    Schema,
)

MAGIC = b"\x89MCAP0\r\n"
FORMAT_NAME = "mavpost-mcap"
FORMAT_VERSION = "1"
METADATA_NAME = "mavpost"
UNIX_MINUS_GPS_EPOCH_NS = 315_964_800 * 1_000_000_000
"""Nanoseconds from 1970-01-01 to 1980-01-06 (no leap seconds then)."""
TIME_CONVENTION = (
    "log_time, publish_time and header stamps are GPS time on the POSIX epoch without "
    "leap seconds: ns = (t_gps_s + 315964800) * 1e9; t_gps_s = continuous GPS seconds "
    "since 1980-01-06 00:00:00 GPST"
)
COMPRESSIONS = ("zstd", "lz4", None)

IMU_FRAME_ID = "base_link_frd"
LASER_FRAME_ID = "laser"
FIX_FRAME_ID = "wgs84"
_SCHEMA_URN = "urn:mavpost:schema:{}:v1"
_NS = 1_000_000_000


# --- time ------------------------------------------------------------------------------


def ns_from_gps(t_gps_s: Any) -> np.ndarray:
    """MCAP/ROS nanosecond stamps (int64, GPS time on the POSIX epoch) of ``t_gps_s`` (s).

    Within 0.5 ns: whole seconds and the fraction are converted separately (no float
    product of 1e18 magnitude, which would round to 256 ns).
    """
    t = np.atleast_1d(np.asarray(t_gps_s, dtype=np.float64))
    if not np.all(np.isfinite(t)):
        raise SchemaError("times must be finite to be stored in MCAP (found NaN or inf)")
    sec = np.floor(t)
    ns = sec.astype(np.int64) * _NS + np.rint((t - sec) * 1e9).astype(np.int64)
    ns = ns + UNIX_MINUS_GPS_EPOCH_NS
    if ns.size and ns.min() < 0:
        raise SchemaError("times before 1970 cannot be stored in MCAP")
    return ns


def gps_from_ns(ns: Any) -> np.ndarray:
    """``t_gps_s`` (float64) of MCAP/ROS nanosecond stamps; inverse of :func:`ns_from_gps`."""
    rel = np.atleast_1d(np.asarray(ns, dtype=np.int64)) - UNIX_MINUS_GPS_EPOCH_NS
    sec, frac = np.divmod(rel, _NS)
    return sec.astype(np.float64) + frac.astype(np.float64) / 1e9


# --- ROS 2 message definitions (ros2msg schema text) ------------------------------------

_SEP = "=" * 80
_DEF_TIME = "int32 sec\nuint32 nanosec\n"
_DEF_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_DEF_QUAT = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_DEF_VEC3 = "float64 x\nfloat64 y\nfloat64 z\n"


_STAMP_COMMENT = (
    "# mavpost: header.stamp is GPS time on the POSIX epoch without leap seconds,\n"
    "# sec + nanosec*1e-9 = t_gps_s + 315964800 (t_gps_s: GPS seconds since 1980-01-06).\n"
)


def _ros2msg(root: str, deps: Sequence[tuple[str, str]]) -> str:
    """ros2msg schema text: the root definition (after the time-stamp comment), then each
    dependency after a line of '=' and ``MSG: package/Name``."""
    parts = [_STAMP_COMMENT, root]
    for name, text in deps:
        parts.append(f"{_SEP}\nMSG: {name}\n{text}")
    return "".join(parts)


_HEADER_DEPS = [("std_msgs/Header", _DEF_HEADER), ("builtin_interfaces/Time", _DEF_TIME)]
ROS2_IMU = _ros2msg(
    "std_msgs/Header header\n"
    "geometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance\n"
    "geometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance\n"
    "geometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance\n",
    [*_HEADER_DEPS, ("geometry_msgs/Quaternion", _DEF_QUAT),
     ("geometry_msgs/Vector3", _DEF_VEC3)],
)
ROS2_TEMPERATURE = _ros2msg(
    "std_msgs/Header header\nfloat64 temperature\nfloat64 variance\n", _HEADER_DEPS
)
ROS2_LASER_SCAN = _ros2msg(
    "std_msgs/Header header\n"
    "float32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n"
    "float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n"
    "float32[] ranges\nfloat32[] intensities\n",
    _HEADER_DEPS,
)


# --- vectorised CDR for fixed-layout messages --------------------------------------------

_CDR_LE = b"\x00\x01\x00\x00"
_CDR_BE = b"\x00\x00\x00\x00"


def _cdr_dtype(frame_len: int, body: list[tuple[Any, ...]], align: int,
               endian: str = "<") -> np.dtype:
    """Packed dtype of a CDR message ``header`` + fixed ``body`` with a frame_id of
    ``frame_len`` bytes (terminating NUL included); alignment counts from after the
    4-byte encapsulation header."""
    fields: list[tuple[Any, ...]] = [
        ("encap", "V4"), ("sec", endian + "i4"), ("nanosec", endian + "u4"),
        ("strlen", endian + "u4"), ("frame_id", f"S{frame_len}"),
    ]
    pad = (-(12 + frame_len)) % align
    if pad:
        fields.append(("pad", f"V{pad}"))
    for f in body:
        fields.append((f[0], endian + f[1], *f[2:]))
    return np.dtype(fields)


def _imu_body() -> list[tuple[Any, ...]]:
    return [("orientation", "f8", (4,)), ("orientation_covariance", "f8", (9,)),
            ("angular_velocity", "f8", (3,)), ("angular_velocity_covariance", "f8", (9,)),
            ("linear_acceleration", "f8", (3,)),
            ("linear_acceleration_covariance", "f8", (9,))]


def _temp_body() -> list[tuple[Any, ...]]:
    return [("temperature", "f8"), ("variance", "f8")]


def _scan_body(n_beams: int) -> list[tuple[Any, ...]]:
    return [("angle_min", "f4"), ("angle_max", "f4"), ("angle_increment", "f4"),
            ("time_increment", "f4"), ("scan_time", "f4"), ("range_min", "f4"),
            ("range_max", "f4"), ("n_ranges", "u4"), ("ranges", "f4", (n_beams,)),
            ("n_intensities", "u4")]


def _cdr_new(ns: np.ndarray, frame_id: str, body: list[tuple[Any, ...]],
             align: int) -> np.ndarray:
    """Structured array of ``len(ns)`` CDR messages with the header filled in."""
    fid = frame_id.encode() + b"\x00"
    arr = np.zeros(len(ns), dtype=_cdr_dtype(len(fid), body, align))
    arr["encap"] = np.void(_CDR_LE)
    sec, nsec = np.divmod(ns, _NS)
    if sec.size and sec.max() > np.iinfo(np.int32).max:
        raise SchemaError("times after 2038-01-19 do not fit a ROS 2 stamp (int32 sec)")
    arr["sec"] = sec
    arr["nanosec"] = nsec
    arr["strlen"] = len(fid)
    arr["frame_id"] = fid
    return arr


def _cdr_payloads(arr: np.ndarray) -> list[bytes]:
    buf = arr.tobytes()
    size = arr.dtype.itemsize
    return [buf[i:i + size] for i in range(0, len(buf), size)]


class _CdrError(ValueError):
    pass


def _cdr_unpack(payloads: Sequence[bytes], body: Callable[[bytes], list[tuple[Any, ...]]],
                align: int) -> np.ndarray:
    """Decode CDR messages of one fixed-layout type into one structured array.

    ``body(payload)`` gives the body fields for a message (the LaserScan body depends on
    its beam count).  Fast path: all payloads share one layout; otherwise one at a time.
    """
    if not payloads:
        return np.zeros(0, dtype=_cdr_dtype(1, body(b""), align))

    def dtype_of(p: bytes) -> np.dtype:
        if len(p) < 16:
            raise _CdrError(f"CDR message of {len(p)} bytes is too short")
        enc = p[:4]
        if enc not in (_CDR_LE, _CDR_BE):
            raise _CdrError(f"unknown CDR encapsulation {enc!r}")
        endian = "<" if enc == _CDR_LE else ">"
        (strlen,) = struct.unpack(endian + "I", p[12:16])
        return _cdr_dtype(strlen, body(p), align, endian)

    first = dtype_of(payloads[0])
    size = first.itemsize
    if all(len(p) == size for p in payloads):
        arr = np.frombuffer(b"".join(payloads), dtype=first)
        if np.all(arr["strlen"] == arr["strlen"][0]) and np.all(arr["encap"] == arr["encap"][0]):
            return arr if payloads[0][:4] == _CDR_LE else arr.astype(first.newbyteorder("="))
    out = []
    common = _cdr_dtype(1, body(payloads[0]), align)
    names = [n for n in (common.names or ()) if n not in ("encap", "strlen", "frame_id", "pad")]
    for p in payloads:
        dt = dtype_of(p)
        if len(p) < dt.itemsize:
            raise _CdrError(f"CDR message of {len(p)} bytes, its layout needs {dt.itemsize}")
        one = np.frombuffer(p[:dt.itemsize], dtype=dt)
        rec = np.zeros(1, dtype=common)
        for n in names:
            rec[n] = one[n]
        out.append(rec)
    return np.concatenate(out)


# --- JSON schemas -------------------------------------------------------------------------

_UNITS = (
    ("_dbhz", "dB-Hz"), ("_mps2", "m/s²"), ("_sps2", "s/s²"), ("_sqrtm", "m^½"),
    ("_degc", "°C"), ("_mps", "m/s"), ("_rps", "rad/s"), ("_sps", "s/s"), ("_sow", "s of week"),
    ("_rad", "rad"), ("_deg", "degrees"), ("_cyc", "cycles"), ("_hz", "Hz"), ("_pa", "Pa"),
    ("_m", "m"), ("_s", "s"), ("_h", "h"),
)


def unit_of(column: str) -> str:
    """The unit a column name carries in its suffix (``""`` when it has none)."""
    for suffix, unit in _UNITS:
        if column.endswith(suffix):
            return unit
    return ""


def _kind(dtype: str) -> str:
    """numpy kind letter of a numpy or pandas dtype name ('O' for strings, categories)."""
    return str(pd.api.types.pandas_dtype(dtype).kind)


def _json_type(dtype: str) -> Any:
    kind = _kind(dtype)
    if kind == "f":
        return ["number", "null"]
    if kind in "iu":
        return "integer"
    if kind == "b":
        return "boolean"
    return "string"


def _column_props(schema: Schema | None, extra: Mapping[str, str] | None = None
                  ) -> dict[str, Any]:
    """JSON-schema properties of a table: the schema's columns, then ``extra`` (name → dtype)."""
    props: dict[str, Any] = {}
    cols = list(schema.columns) if schema is not None else []
    for c in cols:
        unit = unit_of(c.name)
        doc = c.doc + (f" [unit: {unit}]" if unit else "")
        if c.name == "t_gps_s":
            doc += "; continuous GPS seconds since 1980-01-06 00:00:00 GPST"
        props[c.name] = {"type": _json_type(c.dtype), "description": doc}
    for name, dtype in (extra or {}).items():
        if name not in props:
            unit = unit_of(name)
            props[name] = {"type": _json_type(dtype),
                           "description": f"extra column{f' [unit: {unit}]' if unit else ''}"}
    return props


def _json_schema(name: str, description: str, props: Mapping[str, Any],
                 required: Sequence[str] = ()) -> bytes:
    doc = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": _SCHEMA_URN.format(name),
        "title": name,
        "description": f"{description} Time stamps: {TIME_CONVENTION}. null means NaN.",
        "type": "object",
        "properties": dict(props),
        "required": list(required),
        "additionalProperties": True,
    }
    return json.dumps(doc, indent=1, ensure_ascii=False).encode()


_LOCATION_FIX = {
    "timestamp": {
        "type": "object", "title": "time",
        "description": "GPS time on the POSIX epoch (no leap seconds)",
        "properties": {"sec": {"type": "integer", "minimum": 0},
                       "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
    },
    "frame_id": {"type": "string", "description": "frame of the fix"},
    "latitude": {"type": ["number", "null"],
                 "description": "geodetic latitude, WGS84 [unit: degrees]"},
    "longitude": {"type": ["number", "null"], "description": "longitude [unit: degrees]"},
    "altitude": {"type": ["number", "null"],
                 "description": "height above the WGS84 ellipsoid [unit: m]"},
    "position_covariance": {
        "type": "array", "minItems": 9, "maxItems": 9, "items": {"type": ["number", "null"]},
        "description": "position covariance, east-north-up, row-major [unit: m²]",
    },
    "position_covariance_type": {
        "type": "integer", "enum": [0, 1, 2, 3],
        "description": "0 unknown, 1 approximated, 2 diagonal known, 3 known",
    },
}


def _location_fix_schema() -> bytes:
    return _json_schema("foxglove.LocationFix", "A navigation satellite fix (Foxglove schema).",
                        _LOCATION_FIX)


# --- per-table JSON topics ----------------------------------------------------------------


@dataclass(frozen=True)
class _Topic:
    """A log table stored as one JSON message per row."""

    attr: str
    topic: str
    schema_name: str
    schema: Schema
    time_column: str
    description: str


_ROW_TOPICS = (
    _Topic("baro", "/baro", "mavpost.Baro", BARO, "t_gps_s", "Barometer sample."),
    _Topic("airspeed", "/airspeed", "mavpost.Airspeed", AIRSPEED, "t_gps_s", "Airspeed sample."),
    _Topic("gnss_epochs", "/gnss/epochs", "mavpost.GnssEpoch", EPOCHS, "t_gps_s",
           "GNSS receiver epoch record."),
    _Topic("ephemeris", "/gnss/ephemeris", "mavpost.Ephemeris", EPHEMERIS, "t_toc_s",
           "Broadcast Keplerian ephemeris record (GPS, Galileo, BeiDou, QZSS), "
           "stamped with its time of clock."),
    _Topic("glonass_ephemeris", "/gnss/glonass_ephemeris", "mavpost.GlonassEphemeris",
           GLONASS_EPHEMERIS, "t_toc_s",
           "Broadcast GLONASS/SBAS state-vector ephemeris, stamped with its reference time."),
    _Topic("receiver_pvt", "/gnss/receiver_pvt", "mavpost.ReceiverPvt", RECEIVER_PVT,
           "t_gps_s", "Receiver-computed position/velocity solution."),
)
_SOLUTION_DESC = ("Navigation solution row: position of the body (IMU) point, velocity "
                  "v_eb_n, 3-2-1 Euler angles of C_nb, 1σ uncertainties and estimated "
                  "sensor states as extra properties.")


def _columns_as_lists(df: pd.DataFrame) -> list[list[Any]]:
    """Columns of ``df`` as Python lists with non-finite floats replaced by None."""
    out = []
    for c in df.columns:
        col = df[c]
        if col.dtype.kind == "f":
            arr = col.to_numpy(dtype=np.float64)
            lst: list[Any] = arr.tolist()
            for i in np.flatnonzero(~np.isfinite(arr)):
                lst[i] = None
        elif col.dtype.kind in "iub":
            lst = col.to_numpy().tolist()
        else:
            lst = [str(v) for v in col.tolist()]
        out.append(lst)
    return out


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False,
                      ensure_ascii=False).encode()


def _row_payloads(df: pd.DataFrame) -> list[bytes]:
    """One JSON object a row (what :func:`_dumps` gives for the row's dict of
    :func:`_columns_as_lists` values); numeric tables through the compiled writer."""
    cols = [str(c) for c in df.columns]
    if len(set(cols)) == len(cols) and all(
            isinstance(df[c].dtype, np.dtype) and df[c].dtype.kind in "fiub" for c in df.columns):
        return json_rows({str(c): df[c].to_numpy() for c in df.columns})
    return [_dumps(dict(zip(cols, vals, strict=True)))
            for vals in zip(*_columns_as_lists(df), strict=True)]


def _table_info(df: pd.DataFrame) -> dict[str, Any]:
    return {"columns": [str(c) for c in df.columns],
            "dtypes": [str(df[c].dtype) for c in df.columns]}


def _restore_table(rows: Sequence[Mapping[str, Any]] | pd.DataFrame,
                   info: Mapping[str, Any]) -> pd.DataFrame:
    """The table with the stored columns, in the stored order and dtypes (null → NaN)."""
    cols, dtypes = list(info["columns"]), list(info["dtypes"])
    df = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame.from_records(
        list(rows), columns=cols)
    out: dict[str, Any] = {}
    for c, dt in zip(cols, dtypes, strict=True):
        col = df[c] if c in df.columns else pd.Series([None] * len(df), dtype=object)
        if _kind(dt) == "f":
            col = pd.to_numeric(col, errors="coerce")
        out[c] = col.astype(pd.api.types.pandas_dtype(dt)).reset_index(drop=True)
    return pd.DataFrame(out, columns=cols)


def _fix_payloads(sol: pd.DataFrame, ns: np.ndarray, lat: str, lon: str,
                  sig: tuple[str, str, str] | None, known: int = 2) -> list[bytes]:
    """foxglove.LocationFix JSON messages; ``sig`` = (north, east, down) 1σ columns,
    ``known`` the covariance type where all three are finite (2 diagonal known,
    1 approximated)."""
    lat_deg = np.degrees(sol[lat].to_numpy(np.float64))
    lon_deg = np.degrees(sol[lon].to_numpy(np.float64))
    h = sol["h_m"].to_numpy(np.float64)
    n = len(sol)
    cov = np.zeros((n, 9))
    cov_type = np.zeros(n, dtype=int)
    if sig is not None and all(s in sol.columns for s in sig):
        sn, se, sd = (sol[s].to_numpy(np.float64) for s in sig)
        cov[:, 0], cov[:, 4], cov[:, 8] = se**2, sn**2, sd**2  # ENU
        cov_type = np.where(np.isfinite(sn) & np.isfinite(se) & np.isfinite(sd), known, 0)
        cov[cov_type == 0] = 0.0
    sec, nsec = np.divmod(np.asarray(ns, dtype=np.int64), _NS)
    # the JSON of {"timestamp": {"sec", "nsec"}, "frame_id", "latitude", "longitude",
    # "altitude", "position_covariance": [9], "position_covariance_type"}, compiled
    pieces = ['{"timestamp":{"sec":', ',"nsec":',
              '},"frame_id":' + json.dumps(FIX_FRAME_ID, ensure_ascii=False)
              + ',"latitude":', ',"longitude":', ',"altitude":', ',"position_covariance":[',
              *[","] * 8, '],"position_covariance_type":', "}"]
    return template_rows(pieces, [sec, nsec, lat_deg, lon_deg, h,
                                  *[cov[:, k] for k in range(9)],
                                  np.asarray(cov_type, dtype=np.int64)])


# --- writing ------------------------------------------------------------------------------


@dataclass
class _Stream:
    """Messages of one channel, in table order."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    ns: np.ndarray
    payloads: list[bytes]
    sequence: np.ndarray
    metadata: dict[str, str] = field(default_factory=dict)


def _json_stream(topic: str, name: str, schema: bytes, ns: np.ndarray, payloads: list[bytes],
                 seq: np.ndarray | None = None, metadata: dict[str, str] | None = None) -> _Stream:
    if seq is None:
        seq = np.arange(len(payloads))
    return _Stream(topic, name, "jsonschema", schema, "json", ns, payloads, seq,
                   metadata or {})


def _imu_streams(imu: pd.DataFrame) -> list[_Stream]:
    n = len(imu)
    ns = ns_from_gps(imu["t_gps_s"]) if n else np.zeros(0, np.int64)
    seq = np.arange(n)
    arr = _cdr_new(ns, IMU_FRAME_ID, _imu_body(), 8)
    arr["orientation"][:, 3] = 1.0
    arr["orientation_covariance"][:, 0] = -1.0
    arr["angular_velocity"] = imu[IMU_GYRO].to_numpy(np.float64)
    arr["linear_acceleration"] = imu[IMU_ACC].to_numpy(np.float64)
    out = [_Stream("/imu", "sensor_msgs/msg/Imu", "ros2msg", ROS2_IMU.encode(), "cdr",
                   ns, _cdr_payloads(arr), seq,
                   {"frame": "b: x forward, y right, z down", "time": TIME_CONVENTION})]
    if "temp_degc" in imu.columns:
        temp = imu["temp_degc"].to_numpy(np.float64)
        keep = np.isfinite(temp)
        tarr = _cdr_new(ns[keep], IMU_FRAME_ID, _temp_body(), 8)
        tarr["temperature"] = temp[keep]
        out.append(_Stream("/imu/temperature", "sensor_msgs/msg/Temperature", "ros2msg",
                           ROS2_TEMPERATURE.encode(), "cdr", ns[keep], _cdr_payloads(tarr),
                           seq[keep], {"time": TIME_CONVENTION}))
    if "sat_flags" in imu.columns:
        flags = imu["sat_flags"].to_numpy().astype(np.int64)
        keep = flags != 0
        props = {
            "t_gps_s": {"type": "number", "description": "IMU sample time [unit: s]"},
            "sat_flags": {"type": "integer", "description":
                          "saturation bits: 1,2,4 gyro x,y,z; 8,16,32 acc x,y,z"},
        }
        t = imu["t_gps_s"].to_numpy(np.float64)
        payloads = [_dumps({"t_gps_s": float(t[i]), "sat_flags": int(flags[i])})
                    for i in np.flatnonzero(keep)]
        out.append(_json_stream(
            "/imu/saturation", "mavpost.ImuSaturation",
            _json_schema("mavpost.ImuSaturation",
                         "Saturation flags of one IMU sample; only samples with a flag set "
                         "have a message (sequence = IMU row).", props,
                         ["t_gps_s", "sat_flags"]),
            ns[keep], payloads, seq[keep]))
    extra = [c for c in imu.columns if c not in IMU.names]
    if extra:
        sub = imu[["t_gps_s", *extra]]
        out.append(_json_stream(
            "/imu/extra", "mavpost.ImuExtra",
            _json_schema("mavpost.ImuExtra", "Extra columns of an IMU row (sequence = IMU row).",
                         _column_props(None, {"t_gps_s": "f8", **{c: str(imu[c].dtype)
                                                                  for c in extra}})),
            ns, _row_payloads(sub)))
    return out


def _scan_streams(laser: LaserScans) -> list[_Stream]:
    n, m = laser.ranges_m.shape
    ns = ns_from_gps(laser.t_gps_s) if n else np.zeros(0, np.int64)
    arr = _cdr_new(ns, LASER_FRAME_ID, _scan_body(m), 4)
    ang = np.asarray(laser.angles_rad, dtype=np.float64)
    if m:
        arr["angle_min"], arr["angle_max"] = ang[0], ang[-1]
        arr["angle_increment"] = (ang[-1] - ang[0]) / (m - 1) if m > 1 else 0.0
    dt = np.diff(np.asarray(laser.t_gps_s, dtype=np.float64))
    arr["scan_time"] = float(np.median(dt)) if dt.size else 0.0
    arr["range_min"] = 0.0
    rmax = np.float32(laser.max_range_m) if math.isfinite(laser.max_range_m) else np.float32(np.inf)
    arr["range_max"] = rmax
    arr["n_ranges"] = m
    r = np.asarray(laser.ranges_m, dtype=np.float64).astype(np.float32)
    r[~np.isfinite(r) | (r > rmax) | (r < 0)] = np.inf
    arr["ranges"] = r
    out = [_Stream("/laser/scan", "sensor_msgs/msg/LaserScan", "ros2msg",
                   ROS2_LASER_SCAN.encode(), "cdr", ns, _cdr_payloads(arr), np.arange(n),
                   {"time": TIME_CONVENTION, "no_return": "+inf (written); non-finite or "
                    "outside [range_min, range_max] (read)"})]
    if laser.poses is not None:
        p = np.asarray(laser.poses, dtype=np.float64)
        props = _column_props(None, {"t_gps_s": "f8", "x_m": "f8", "y_m": "f8", "yaw_rad": "f8"})
        df = pd.DataFrame({"t_gps_s": np.asarray(laser.t_gps_s, np.float64),
                           "x_m": p[:, 0], "y_m": p[:, 1], "yaw_rad": p[:, 2]})
        out.append(_json_stream(
            "/laser/pose", "mavpost.LaserPose",
            _json_schema("mavpost.LaserPose",
                         "Planar pose logged with a laser scan (e.g. CARMEN odometry): "
                         "x, y in the log's local frame, yaw about its vertical.", props),
            ns, _row_payloads(df)))
    return out


def _obs_stream(obs: pd.DataFrame) -> _Stream:
    t = obs["t_gps_s"].to_numpy(np.float64)
    starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]]) if len(t) else np.zeros(0, int)
    ends = np.r_[starts[1:], len(t)]
    cols = [str(c) for c in obs.columns]
    lists = _columns_as_lists(obs)
    rows = [dict(zip(cols, vals, strict=True)) for vals in zip(*lists, strict=True)]
    payloads = []
    for a, b in zip(starts, ends, strict=True):
        rr = rows[a:b]
        for r in rr:
            del r["t_gps_s"]
        payloads.append(_dumps({"t_gps_s": float(t[a]), "rows": rr}))
    row_props = _column_props(GNSS_OBS, {c: str(obs[c].dtype) for c in cols})
    row_props.pop("t_gps_s")
    props = {
        "t_gps_s": {"type": "number", "description":
                    "receiver epoch time tag [unit: s]; continuous GPS seconds since 1980-01-06"},
        "rows": {"type": "array", "items": {"type": "object", "properties": row_props},
                 "description": "one object per satellite and signal"},
    }
    schema = _json_schema("mavpost.GnssObsEpoch",
                          "GNSS observations of one receiver epoch, one row per satellite and "
                          "signal (RINEX signal codes, long form).", props, ["t_gps_s", "rows"])
    ns = ns_from_gps(t[starts]) if len(starts) else np.zeros(0, np.int64)
    return _json_stream("/gnss/obs", "mavpost.GnssObsEpoch", schema, ns, payloads)


def _solution_streams(topic: str, sol: NavSolution, key: str) -> list[_Stream]:
    df = sol.table
    ns = ns_from_gps(df["t_gps_s"]) if len(df) else np.zeros(0, np.int64)
    props = _column_props(NAV_SOLUTION, {str(c): str(df[c].dtype) for c in df.columns})
    meta = {"key": key, "name": sol.name, "config": json.dumps(jsonable(sol.config, "config"))}
    return [
        _json_stream(topic, "mavpost.NavSolution",
                     _json_schema("mavpost.NavSolution", _SOLUTION_DESC, props,
                                  NAV_SOLUTION.required),
                     ns, _row_payloads(df), metadata=meta),
        _json_stream(f"{topic}/fix", "foxglove.LocationFix", _location_fix_schema(), ns,
                     _fix_payloads(df, ns, "lat_rad", "lon_rad",
                                   ("pn_sigma_m", "pe_sigma_m", "pd_sigma_m"))),
    ]


def _meta_json(meta: Metadata) -> dict[str, Any]:
    return {
        "lever_arm_ba_b_m": jsonable(meta.lever_arm_ba_b_m),
        "C_br": jsonable(meta.C_br),
        "lever_arm_bl_b_m": jsonable(meta.lever_arm_bl_b_m),
        "C_bl": jsonable(meta.C_bl),
        "approx_r_e_m": jsonable(meta.approx_r_e_m),
        "marker": meta.marker,
        "receiver": meta.receiver,
        "sensor_specs": jsonable(meta.sensor_specs, "meta.sensor_specs"),
        "sources": list(meta.sources),
        "extra": jsonable(meta.extra, "meta.extra"),
    }


def _build_streams(log: FlightLog, solutions: Mapping[str, NavSolution]
                   ) -> tuple[list[_Stream], dict[str, Any]]:
    streams: list[_Stream] = []
    tables: dict[str, Any] = {}
    if log.imu is not None:
        streams += _imu_streams(log.imu)
        tables["imu"] = _table_info(log.imu)
    if log.gnss_obs is not None:
        streams.append(_obs_stream(log.gnss_obs))
        tables["gnss_obs"] = _table_info(log.gnss_obs)
    for tp in _ROW_TOPICS:
        df = getattr(log, tp.attr)
        if df is None:
            continue
        tables[tp.attr] = _table_info(df)
        ns = ns_from_gps(df[tp.time_column]) if len(df) else np.zeros(0, np.int64)
        props = _column_props(tp.schema, {str(c): str(df[c].dtype) for c in df.columns})
        streams.append(_json_stream(
            tp.topic, tp.schema_name,
            _json_schema(tp.schema_name, tp.description, props, tp.schema.required),
            ns, _row_payloads(df)))
        if tp.attr == "receiver_pvt":
            streams.append(_json_stream(
                "/gnss/receiver_pvt/fix", "foxglove.LocationFix", _location_fix_schema(), ns,
                _fix_payloads(df, ns, "lat_rad", "lon_rad",  # accuracies as per-axis 1σ
                              ("h_acc_m", "h_acc_m", "v_acc_m"), known=1)))
    if log.laser is not None:
        streams += _scan_streams(log.laser)
        tables["laser"] = {
            "angles_rad": jsonable(np.asarray(log.laser.angles_rad, dtype=np.float64)),
            "max_range_m": jsonable(float(log.laser.max_range_m)),
            "range_sigma_m": jsonable(float(log.laser.range_sigma_m)),
            "poses": log.laser.poses is not None,
        }
    if log.reference is not None:
        streams += _solution_streams("/reference", log.reference, "")
        tables["reference"] = {**_table_info(log.reference.table), "name": log.reference.name,
                               "config": jsonable(log.reference.config, "reference.config")}
    sol_info: dict[str, Any] = {}
    for key, sol in solutions.items():
        topic = f"/solutions/{key}"
        streams += _solution_streams(topic, sol, key)
        sol_info[key] = {**_table_info(sol.table), "topic": topic, "name": sol.name,
                         "config": jsonable(sol.config, f"solutions[{key!r}].config")}
    tables["solutions"] = sol_info
    return streams, tables


def write_mcap(path: str | Path, log: FlightLog,
               solutions: Mapping[str, NavSolution] | None = None, *,
               compression: str | None = "zstd") -> Path:
    """Write ``log`` and ``solutions`` to the MCAP file ``path`` (layout: module docstring).

    Args:
        path: the output file; written under a temporary name and renamed when complete.
        log: the flight log; every channel it holds is written.
        solutions: further solutions by key (topic ``/solutions/<key>``); the reference
            solution is ``log.reference``.
        compression: chunk compression, ``"zstd"``, ``"lz4"`` or None.
    Returns:
        the path written.
    """
    from mcap.writer import CompressionType, Writer

    kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
             None: CompressionType.NONE}
    if compression not in kinds:
        raise ValueError(f"compression must be one of {COMPRESSIONS}, not {compression!r}")
    solutions = dict(solutions or {})
    for key in solutions:
        if not key or "/" in key:
            raise SchemaError(f"solution key {key!r}: use a non-empty name without '/'")
    streams, tables = _build_streams(log, solutions)
    record = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "mavpost_version": __version__,
        "time_convention": TIME_CONVENTION,
        "meta": json.dumps(_meta_json(log.meta), allow_nan=False),
        "iono": json.dumps(jsonable(log.iono, "iono"), allow_nan=False),
        "tables": json.dumps(tables, allow_nan=False),
    }
    # all messages in log-time order (ties: channel order, then row order)
    all_ns = np.concatenate([s.ns for s in streams] + [np.zeros(0, np.int64)])
    chan = np.concatenate([np.full(len(s.ns), i) for i, s in enumerate(streams)]
                          + [np.zeros(0, int)])
    idx = np.concatenate([np.arange(len(s.ns)) for s in streams] + [np.zeros(0, int)])
    order = np.lexsort((idx, chan, all_ns))
    out = Path(path)
    with atomic_output(out) as tmp, open(tmp, "wb") as f:
        w = Writer(f, compression=kinds[compression], enable_data_crcs=True)
        w.start(profile="ros2", library=f"mavpost {__version__}")
        w.add_metadata(METADATA_NAME, record)
        schema_ids: dict[tuple[str, bytes], int] = {}
        chan_ids = []
        for s in streams:
            k = (s.schema_name, s.schema_data)
            if k not in schema_ids:
                schema_ids[k] = w.register_schema(s.schema_name, s.schema_encoding, s.schema_data)
            chan_ids.append(w.register_channel(s.topic, s.message_encoding, schema_ids[k],
                                               s.metadata))
        payloads = [p for s in streams for p in s.payloads]
        seqs = np.concatenate([s.sequence for s in streams] + [np.zeros(0, int)]).tolist()
        cids = np.asarray([*chan_ids, 0])[chan].tolist()
        add = w.add_message
        for k, t in zip(order.tolist(), all_ns[order].tolist(), strict=True):
            add(cids[k], t, payloads[k], t, seqs[k])
        w.finish()
    return out


# --- reading ------------------------------------------------------------------------------


def sniff(path: Path, head: bytes) -> bool:
    """True when ``head`` (the file's first bytes) starts with the MCAP magic."""
    return head.startswith(MAGIC)


@dataclass
class _Chan:
    topic: str
    schema_name: str
    metadata: dict[str, str]
    seq: list[int] = field(default_factory=list)
    ns: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)

    def ordered(self) -> tuple[np.ndarray, np.ndarray, list[bytes]]:
        seq = np.asarray(self.seq, dtype=np.int64)
        order = np.argsort(seq, kind="stable")
        return seq[order], np.asarray(self.ns, dtype=np.int64)[order], \
            [self.data[i] for i in order]


def _scan_fast(f: BinaryIO, drop: frozenset[str] = frozenset()
               ) -> tuple[dict[str, str], dict[int, _Chan]] | None:
    """The records of a complete, well-formed MCAP file, walked with ``struct`` over the
    bytes (zstd/lz4 chunks decompressed and CRC-checked); None at the first thing that
    is not plain — cut, damaged or unknown — so that the caller reads the file with the
    mcap library and reports it.  About 30× faster than the library's record stream,
    which builds a Python object per message.  The messages of the topics in ``drop``
    are walked over (checked) but not kept."""
    import zlib

    buf = f.read()
    if len(buf) < 2 * len(MAGIC) or buf[:len(MAGIC)] != MAGIC or buf[-len(MAGIC):] != MAGIC:
        return None
    schemas: dict[int, str] = {}
    chans: dict[int, _Chan] = {}
    meta: dict[str, str] = {}
    unpack = struct.unpack_from

    def string(b: bytes, o: int) -> tuple[str, int]:
        (k,) = unpack("<I", b, o)
        return b[o + 4:o + 4 + k].decode("utf-8"), o + 4 + k

    def str_map(b: bytes, o: int) -> tuple[dict[str, str], int]:
        (k,) = unpack("<I", b, o)
        end, o, out = o + 4 + k, o + 4, {}
        while o < end:
            key, o = string(b, o)
            out[key], o = string(b, o)
        return out, end

    record = struct.Struct("<BQ").unpack_from
    message = struct.Struct("<BQHIQ").unpack_from  # a record header and a message's
    adders: dict[int, tuple[Callable[[int], None], Callable[[int], None],
                            Callable[[bytes], None]]] = {}
    dropped: set[int] = set()

    def walk(b: bytes, o: int, end: int, top: bool) -> bool:
        while o < end:
            if o + 23 <= end:
                op, ln, cid, sq, lt = message(b, o)
            else:
                op, ln = record(b, o)
            o += 9
            c = o
            o += ln
            if o > end:
                return False
            if op == 0x05:  # Message
                if ln < 22:
                    return False
                add = adders.get(cid)
                if add is None:
                    if cid in dropped:
                        continue
                    return False
                add[0](sq)
                add[1](lt)
                add[2](b[c + 22:o])
            elif op == 0x04:  # Channel
                cid, sid = unpack("<HH", b, c)
                topic, c2 = string(b, c + 4)
                _, c2 = string(b, c2)
                md, _ = str_map(b, c2)
                if cid not in chans:
                    chans[cid] = ch = _Chan(topic, schemas.get(sid, ""), md)
                    if topic in drop:
                        dropped.add(cid)
                    else:
                        adders[cid] = (ch.seq.append, ch.ns.append, ch.data.append)
            elif op == 0x03:  # Schema
                (sid,) = unpack("<H", b, c)
                schemas[sid], _ = string(b, c + 2)
            elif op == 0x0C:  # Metadata
                name, c2 = string(b, c)
                md, _ = str_map(b, c2)
                if name == METADATA_NAME:
                    meta.clear()
                    meta.update(md)
            elif op == 0x06 and top:  # Chunk
                size, crc = unpack("<QI", b, c + 16)
                comp, c2 = string(b, c + 28)
                (k,) = unpack("<Q", b, c2)
                raw = b[c2 + 8:c2 + 8 + k]
                if comp == "zstd":
                    import zstandard

                    data = zstandard.decompress(raw, size)
                elif comp == "lz4":
                    import lz4.frame

                    data = lz4.frame.decompress(raw)
                elif comp == "":
                    data = raw
                else:
                    return False
                if len(data) != size or (crc != 0 and zlib.crc32(data) != crc):
                    return False
                if not walk(data, 0, len(data), False):
                    return False
            elif op == 0x0F and top:  # DataEnd: CRC of everything before it
                (dcrc,) = unpack("<I", b, c)
                if dcrc != 0 and zlib.crc32(memoryview(b)[:c - 9]) != dcrc:
                    return False
            elif op == 0x02:  # Footer: the end
                return top and o == end
            elif op > 0x0F or op == 0x00:
                return False
        return not top

    try:
        ok = walk(buf, len(MAGIC), len(buf) - len(MAGIC), True)
    except (struct.error, UnicodeDecodeError, ValueError, MemoryError):
        return None
    except Exception:  # zstd/lz4 raise their own error types on damaged frames
        return None
    return (meta, chans) if ok else None


def _scan_records(path: Path, f: BinaryIO, drop: frozenset[str] = frozenset()
                  ) -> tuple[dict[str, str], dict[str, _Chan], int | None]:
    """Every message of the file by topic, the mavpost metadata record, and the byte where
    the file ends inside a record (None when it is complete).  The messages of the topics
    in ``drop`` may be left out (their channels stay)."""
    from mcap.exceptions import EndOfFile
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    fast = _scan_fast(f, drop)
    if fast is not None:
        return fast[0], {c.topic: c for c in fast[1].values()}, None
    f.seek(0)
    schemas: dict[int, str] = {}
    chans: dict[int, _Chan] = {}
    meta: dict[str, str] = {}
    pos = 0  # start of the record being read: the end of the last one yielded
    try:
        for rec in StreamReader(f, validate_crcs=True).records:
            pos = f.tell()
            if isinstance(rec, Message):
                ch = chans.get(rec.channel_id)
                if ch is None:
                    raise FormatError(path, f"byte {pos}",
                                      f"message on unknown channel {rec.channel_id}; the file "
                                      "is garbled — re-write or re-copy it")
                ch.seq.append(rec.sequence)
                ch.ns.append(rec.log_time)
                ch.data.append(rec.data)
            elif isinstance(rec, Channel):
                if rec.id not in chans:
                    chans[rec.id] = _Chan(rec.topic, schemas.get(rec.schema_id, ""),
                                          dict(rec.metadata))
            elif isinstance(rec, Schema):
                schemas[rec.id] = rec.name
            elif isinstance(rec, Metadata) and rec.name == METADATA_NAME:
                meta = dict(rec.metadata)
    except FormatError:
        raise
    except (EndOfFile, struct.error):  # the file ends inside a record: cut off
        return meta, {c.topic: c for c in chans.values()}, pos
    except Exception as err:
        # a garbled file makes mcap raise many types (McapError, zstd, struct, CRC, ...)
        raise FormatError(path, f"byte {pos}",
                          f"corrupt MCAP record ({type(err).__name__}: {err}); "
                          "the file is garbled") from err
    return meta, {c.topic: c for c in chans.values()}, None


def _trim_to_complete_time(chans: Mapping[str, _Chan]) -> int | None:
    """Drop the messages of the last log time of a cut file (its ties may be partly cut);
    returns the last log time kept (ns), or None."""
    last = max((max(c.ns) for c in chans.values() if c.ns), default=None)
    if last is None:
        return None
    for c in chans.values():
        keep = [i for i, t in enumerate(c.ns) if t < last]
        c.seq = [c.seq[i] for i in keep]
        c.ns = [c.ns[i] for i in keep]
        c.data = [c.data[i] for i in keep]
    return max((max(c.ns) for c in chans.values() if c.ns), default=None)


_DECODE = json.JSONDecoder().raw_decode


def _json_messages(data: Sequence[bytes]) -> list[Any]:
    """``[json.loads(d) for d in data]``, faster: ASCII messages joined by line breaks are
    decoded in one text, each value required to end exactly where its message ends (so a
    message holds one JSON value and nothing else, as ``json.loads`` requires: a line
    break cannot be inside a JSON string); anything else (whitespace around a value,
    non-ASCII text, bad JSON) goes the plain way, which also raises the error."""
    joined = b"\n".join(data)
    if joined.isascii():
        text = joined.decode("ascii")
        out: list[Any] = []
        pos = 0
        try:
            for ln in map(len, data):
                obj, stop = _DECODE(text, pos)
                if stop != pos + ln:
                    break
                out.append(obj)
                pos = stop + 1
            else:
                return out
        except ValueError:
            pass
    return [json.loads(d) for d in data]


def _json_rows(path: Path, ch: _Chan) -> tuple[np.ndarray, list[dict[str, Any]]]:
    seq, _, data = ch.ordered()
    try:
        return seq, _json_messages(data)
    except (ValueError, UnicodeDecodeError) as err:
        raise FormatError(path, f"topic {ch.topic}", f"bad JSON message: {err}") from err


def _read_imu(path: Path, chans: dict[str, _Chan], info: Mapping[str, Any]) -> pd.DataFrame:
    imu_ch = chans.get("/imu")
    if imu_ch is None:
        raise FormatError(path, "topic /imu", "the metadata lists an IMU table but there is no "
                          "/imu channel")
    _, _, data = imu_ch.ordered()
    arr = _cdr_unpack(data, lambda p: _imu_body(), 8)
    ns = arr["sec"].astype(np.int64) * _NS + arr["nanosec"].astype(np.int64)
    n = len(arr)
    cols: dict[str, Any] = {"t_gps_s": gps_from_ns(ns) if n else np.zeros(0)}
    for i, c in enumerate(IMU_GYRO):
        cols[c] = arr["angular_velocity"][:, i].copy()
    for i, c in enumerate(IMU_ACC):
        cols[c] = arr["linear_acceleration"][:, i].copy()
    temp = np.full(n, np.nan)
    if "/imu/temperature" in chans:
        seq, _, tdata = chans["/imu/temperature"].ordered()
        tarr = _cdr_unpack(tdata, lambda p: _temp_body(), 8)
        _check_rows(path, "/imu/temperature", seq, n)
        temp[seq] = tarr["temperature"]
    cols["temp_degc"] = temp
    flags = np.zeros(n, dtype=np.uint8)
    if "/imu/saturation" in chans:
        seq, rows = _json_rows(path, chans["/imu/saturation"])
        _check_rows(path, "/imu/saturation", seq, n)
        flags[seq] = [int(r["sat_flags"]) for r in rows]
    cols["sat_flags"] = flags
    df = pd.DataFrame(cols)
    if "/imu/extra" in chans:
        seq, rows = _json_rows(path, chans["/imu/extra"])
        _check_rows(path, "/imu/extra", seq, n)
        extra = pd.DataFrame.from_records(rows)
        for c in extra.columns:
            if c != "t_gps_s":
                df[c] = extra[c].to_numpy()
    return _restore_table(df, info)


def _check_rows(path: Path, topic: str, seq: np.ndarray, n: int) -> None:
    if seq.size and (seq.min() < 0 or seq.max() >= n):
        raise FormatError(path, f"topic {topic}",
                          f"sequence numbers out of range of the {n} table rows")


def _read_laser(path: Path, chans: dict[str, _Chan], info: Mapping[str, Any]) -> LaserScans:
    angles = np.asarray(info["angles_rad"], dtype=np.float64)
    m = len(angles)
    ch = chans.get("/laser/scan")
    data = ch.ordered()[2] if ch is not None else []

    def body(p: bytes) -> list[tuple[Any, ...]]:
        if not p:
            return _scan_body(m)
        endian = "<" if p[:4] == _CDR_LE else ">"
        (strlen,) = struct.unpack(endian + "I", p[12:16])
        off = 4 + 12 + strlen
        off += (-(off - 4)) % 4 + 7 * 4
        if len(p) < off + 4:
            raise _CdrError("LaserScan message cut short")
        (count,) = struct.unpack(endian + "I", p[off:off + 4])
        return _scan_body(count)

    arr = _cdr_unpack(data, body, 4)
    if len(arr) and arr["ranges"].shape[1] != m:
        raise FormatError(path, "topic /laser/scan",
                          f"scans have {arr['ranges'].shape[1]} beams, the metadata {m}")
    r = arr["ranges"].astype(np.float64).reshape(len(arr), m)
    rmin = arr["range_min"][:, None]
    rmax = arr["range_max"][:, None]
    r32 = arr["ranges"].reshape(len(arr), m)
    r[~np.isfinite(r32) | (r32 > rmax) | (r32 < rmin)] = np.nan
    ns = arr["sec"].astype(np.int64) * _NS + arr["nanosec"].astype(np.int64)
    poses = None
    if info.get("poses"):
        pch = chans.get("/laser/pose")
        rows = _json_rows(path, pch)[1] if pch is not None else []
        if len(rows) != len(arr):
            raise FormatError(path, "topic /laser/pose",
                              f"{len(rows)} poses for {len(arr)} scans")
        poses = np.array([[_num(p["x_m"]), _num(p["y_m"]), _num(p["yaw_rad"])] for p in rows],
                         dtype=np.float64).reshape(len(rows), 3)
    return LaserScans(
        t_gps_s=gps_from_ns(ns) if len(arr) else np.zeros(0),
        angles_rad=angles,
        ranges_m=r,
        max_range_m=_num(info["max_range_m"]),
        range_sigma_m=_num(info["range_sigma_m"]),
        poses=poses,
    )


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def _read_obs(path: Path, chans: dict[str, _Chan], info: Mapping[str, Any]) -> pd.DataFrame:
    ch = chans.get("/gnss/obs")
    rows: list[dict[str, Any]] = []
    if ch is not None:
        for msg in _json_rows(path, ch)[1]:
            t = msg["t_gps_s"]
            for r in msg["rows"]:
                r["t_gps_s"] = t
                rows.append(r)
    return _restore_table(rows, info)


def _read_solution(path: Path, chans: dict[str, _Chan], topic: str,
                   info: Mapping[str, Any]) -> NavSolution:
    ch = chans.get(topic)
    rows = _json_rows(path, ch)[1] if ch is not None else []
    return NavSolution(table=_restore_table(rows, info), name=str(info["name"]),
                       config=dict(info.get("config") or {}))


def _tuple(v: Any, depth: int = 1) -> Any:
    if v is None:
        return None
    if depth == 2:
        return tuple(tuple(_num(x) for x in row) for row in v)
    return tuple(_num(x) for x in v)


def _meta_from_json(d: Mapping[str, Any], path: Path) -> Metadata:
    return Metadata(
        lever_arm_ba_b_m=_tuple(d.get("lever_arm_ba_b_m")),
        C_br=_tuple(d.get("C_br"), 2),
        lever_arm_bl_b_m=_tuple(d.get("lever_arm_bl_b_m")),
        C_bl=_tuple(d.get("C_bl"), 2),
        approx_r_e_m=_tuple(d.get("approx_r_e_m")),
        marker=str(d.get("marker", "")),
        receiver=str(d.get("receiver", "")),
        sensor_specs={str(k): _num(v) for k, v in (d.get("sensor_specs") or {}).items()},
        sources=(*[str(s) for s in d.get("sources", [])], str(path)),
        extra=dict(d.get("extra") or {}),
    )


_SKIP_TOPICS = {"reference": ("/reference", "/reference/fix"),
                "laser": ("/laser/scan", "/laser/pose")}
"""The topics of the tables read_mcap can skip."""


def read_mcap(path: str | Path, *, skip: Sequence[str] = ()
              ) -> tuple[FlightLog, dict[str, NavSolution]]:
    """Read an MCAP file written by :func:`write_mcap`.

    Args:
        path: the file.
        skip: tables of the log not to decode, left None: ``"reference"``, ``"laser"``
            (a caller that does not use them saves their decoding, the reference
            solution's JSON messages being a third of the sample flight's read time).
    Returns:
        ``(log, solutions)``: the FlightLog (reference solution in ``log.reference``)
        and the other solutions by the keys they were written with.
    Raises:
        FormatError: not an MCAP file, cut before its first chunk of messages, corrupt
            records (with the byte offset), or an MCAP file not written by mavpost.  A
            file cut later (a power loss) is read up to its last complete chunk, with a
            warning in ``meta.extra["warnings"]``.
    """
    p = Path(path)
    try:
        f: BinaryIO = open(p, "rb")  # noqa: SIM115 - closed below
        if compression_of(f.read(4)):  # e.g. .mcap.gz: decompress into memory
            f.close()
            f = io.BytesIO(open_bytes(p))
        f.seek(0)
    except OSError as err:
        raise FormatError(p, "", f"cannot open: {err.strerror}") from err
    with f:
        head = f.read(len(MAGIC))
        if head != MAGIC:
            raise FormatError(p, "byte 0", f"not an MCAP file (first bytes {head!r})")
        f.seek(0)
        meta, chans, cut = _scan_records(p, f, frozenset(
            t for name in skip for t in _SKIP_TOPICS.get(name, ())))
    warnings: list[str] = []
    if cut is not None:
        if not any(c.ns for c in chans.values()):
            raise FormatError(p, f"byte {cut}", "truncated MCAP: the file ends before its "
                              "first complete chunk of messages; nothing can be read")
        last_ns = _trim_to_complete_time(chans)
        warnings.append(cut_warning(p, cut, None, "an MCAP record",
                                    "read up to the last complete chunk",
                                    last_gps_s=None if last_ns is None
                                    else float(gps_from_ns(np.array([last_ns]))[0])))
    if meta.get("format") != FORMAT_NAME:
        raise FormatError(p, "metadata record", "MCAP file not written by mavpost (no "
                          "'mavpost' metadata record) and not a ROS 2 recording; mavpost "
                          "does not read it")
    if meta.get("format_version") != FORMAT_VERSION:
        raise FormatError(p, "metadata record", "mavpost MCAP format version "
                          f"{meta.get('format_version')!r}; "
                          f"this mavpost reads version {FORMAT_VERSION}")
    try:
        tables = json.loads(meta["tables"])
        meta_d = json.loads(meta["meta"])
        iono = {str(k): tuple(_num(x) for x in v) for k, v in json.loads(meta["iono"]).items()}
    except (KeyError, ValueError, TypeError, AttributeError) as err:
        raise FormatError(p, "metadata record", f"bad mavpost metadata: {err}; the file is "
                          "damaged — re-write it with write_mcap") from err
    try:
        fields: dict[str, Any] = {}
        if "imu" in tables:
            fields["imu"] = _read_imu(p, chans, tables["imu"])
        if "gnss_obs" in tables:
            fields["gnss_obs"] = _read_obs(p, chans, tables["gnss_obs"])
        for tp in _ROW_TOPICS:
            if tp.attr in tables:
                ch = chans.get(tp.topic)
                rows = _json_rows(p, ch)[1] if ch is not None else []
                fields[tp.attr] = _restore_table(rows, tables[tp.attr])
        if "laser" in tables and "laser" not in skip:
            fields["laser"] = _read_laser(p, chans, tables["laser"])
        if "reference" in tables and "reference" not in skip:
            fields["reference"] = _read_solution(p, chans, "/reference", tables["reference"])
        solutions = {key: _read_solution(p, chans, info["topic"], info)
                     for key, info in tables.get("solutions", {}).items()}
        meta_obj = _meta_from_json(meta_d, p)
        if warnings:
            meta_obj = dataclasses.replace(meta_obj, extra={
                **meta_obj.extra, "warnings": [*meta_obj.extra.get("warnings", ()), *warnings]})
        log = FlightLog(**fields, iono=iono, meta=meta_obj)
    except (_CdrError, KeyError, ValueError, TypeError) as err:
        raise FormatError(p, "messages", f"inconsistent mavpost MCAP content "
                          f"({type(err).__name__}: {err}); the file is damaged — "
                          "re-write it with write_mcap") from err
    return log, solutions


def read(path: str | Path, *, skip: Sequence[str] = ()) -> FlightLog:
    """The FlightLog of a mavpost MCAP file (further solutions dropped; ``skip``: see
    :func:`read_mcap`)."""
    unknown = set(skip) - {"reference", "laser"}
    if unknown:
        raise ValueError(f"read: cannot skip {sorted(unknown)}")
    return read_mcap(path, skip=skip)[0]
