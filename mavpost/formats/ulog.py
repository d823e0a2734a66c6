"""PX4 ULog (``.ulg``) → :class:`~mavpost.log.FlightLog`, with pyulog.

What is read (PX4 uses the body frame FRD and NED like mavpost, so vectors are copied
without a rotation):

* ``sensor_combined`` → ``imu`` (``gyro_rad``, ``accelerometer_m_s2``; accelerometer
  clipping bits → ``sat_flags``), at the rate it was logged; without it ``vehicle_imu``
  (instance 0: delta angle / delta velocity over their intervals, at
  ``timestamp_sample``).  The logged rate of every instance of ``sensor_combined``,
  ``vehicle_imu``, ``sensor_accel`` and ``sensor_gyro`` is in
  ``meta.extra["imu_topic_rates_hz"]`` (the shared logs keep the per-sensor topics at
  about 1–2 Hz only, the logger's profile, so they are listed, not used).
* ``vehicle_gps_position`` (else ``sensor_gps``) → ``receiver_pvt``: latitude/longitude
  (1e-7° integers, or ``latitude_deg`` in newer PX4), ellipsoidal height
  (``alt_ellipsoid``, mm; AMSL ``alt`` only when the log has no ellipsoidal height, said
  in a warning), NED velocity, ``fix_type``, satellites, ``eph``/``epv`` as 1σ and
  ``s_variance_m_s`` (PX4's name; it is the receiver's speed accuracy, 1σ m/s) as
  ``vel_acc_mps``.  ``t_gps_s`` is the receiver's own time of the solution
  (``time_utc_usec`` + leap seconds), else the mapped boot stamp.
* ``vehicle_air_data`` (else ``sensor_baro``) → ``baro``; ``airspeed`` (else
  ``airspeed_validated``) → ``airspeed``.
* the onboard estimator as the log's ``reference``: ``vehicle_attitude`` (``q`` is
  q_nb, Hamilton, body FRD → NED) with ``vehicle_local_position`` velocity and
  ``vehicle_global_position`` (else the local position about its reference point)
  interpolated to the attitude times.  A SITL log's ``*_groundtruth`` topics become
  the extra solution ``"groundtruth"`` (see :func:`read_all`).
* ``gps_dump`` (the raw receiver stream, ``GPS_DUMP_COMM``), where present: the bytes
  from receiver 0 joined and read as u-blox UBX (:func:`mavpost.formats.ubx.read_stream`)
  → ``gnss_obs``, ``gnss_epochs``, ``ephemeris``, ``iono`` (GPS time from the receiver).
  No shared log has it; the tests build the messages from the documented layout.
* parameters: all initial parameters in ``meta.extra["parameters"]``; the IMU-to-GNSS
  lever arm ``EKF2_GPS_POS_* − EKF2_IMU_POS_*`` (body FRD) → ``meta.lever_arm_ba_b_m``.

Time: ULog stamps are µs since boot.  The GPS messages carry the receiver's UTC time
(``time_utc_usec``) and their boot-time stamp (taken on reception, so later by the
transport delay); boot time is mapped to GPS time by the line through the earliest
receptions (:func:`mavpost.formats.timefit.fit_logger_clock`: offset, and rate over
a minute or more).  A log without GPS time keeps seconds
since boot in ``t_gps_s`` and says so in a warning (``meta.extra["time_base"] ==
"boot"``): it cannot be combined with other files by time.

A file cut by a power loss is read up to its last complete message (a walk over the
ULog message headers finds it; pyulog would drop the rest silently) with a warning
naming the byte and time; a header that is not ULog is a :class:`~mavpost.errors.FormatError`.
"""

from __future__ import annotations

import io
import math
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import FormatError
from mavpost.formats._io import open_bytes
from mavpost.formats.notes import captured_output, cut_warning
from mavpost.formats.timefit import fit_logger_clock
from mavpost.geo.frames import ecef_from_lla, ecef_from_ned, lla_from_ecef
from mavpost.geo.rotations import euler_from_quat
from mavpost.geo.time import gps_from_unix
from mavpost.log import (
    AIRSPEED,
    BARO,
    IMU,
    NAV_SOLUTION,
    RECEIVER_PVT,
    FlightLog,
    Metadata,
    NavSolution,
)

MAGIC = b"ULog\x01\x12\x35"
HEADER_BYTES = 16
_MSG_TYPES = frozenset(b"BFIMPQADLCRSO")
CLOCK_WARN_RATE = 1e-3
"""A boot clock off GPS time by more than this (1000 ppm) is reported."""

_GPS_TOPICS = ("vehicle_gps_position", "sensor_gps")


def sniff(path: Path, head: bytes) -> bool:
    """True for a PX4 ULog file (its magic bytes)."""
    return head.startswith(MAGIC)


def walk_messages(data: bytes) -> tuple[int, int | None]:
    """``(end of the last complete message, byte of the first bad or cut message or None)``
    of ULog ``data``: a walk over the (size u16, type u8) message headers."""
    pos, n = HEADER_BYTES, len(data)
    unpack = struct.Struct("<HB").unpack_from
    while pos + 3 <= n:
        size, kind = unpack(data, pos)
        if kind not in _MSG_TYPES or pos + 3 + size > n:
            return pos, pos
        pos += 3 + size
    return pos, (pos if pos < n else None)


def _is_cut(data: bytes, pos: int) -> bool:
    """True when the message at ``pos`` is a known type that runs past the end."""
    if pos + 3 > len(data):
        return True
    size, kind = struct.unpack_from("<HB", data, pos)
    return kind in _MSG_TYPES and pos + 3 + size > len(data)


class _Topics:
    """The datasets of a ULog by name and instance."""

    def __init__(self, ulog: Any) -> None:
        self.sets: dict[tuple[str, int], dict[str, np.ndarray]] = {
            (d.name, int(d.multi_id)): d.data for d in ulog.data_list}

    def get(self, name: str, instance: int = 0) -> dict[str, np.ndarray] | None:
        d = self.sets.get((name, instance))
        return d if d is not None and len(d.get("timestamp", ())) else None

    def found(self) -> dict[str, int]:
        return {(n if i == 0 else f"{n}[{i}]"): len(d["timestamp"])
                for (n, i), d in sorted(self.sets.items())}


def _f(d: Mapping[str, np.ndarray], key: str, n: int) -> np.ndarray:
    v = d.get(key)
    return np.asarray(v, dtype=np.float64) if v is not None else np.full(n, np.nan)


def _vec(d: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    return np.column_stack([np.asarray(d[f"{key}[{i}]"], dtype=np.float64) for i in range(3)])


def _time_base(path: Path, topics: _Topics, warnings: list[str]
               ) -> tuple[Any, dict[str, Any]]:
    """A function boot µs → GPS seconds and what it is based on."""
    for name in _GPS_TOPICS:
        d = topics.get(name)
        if d is None or "time_utc_usec" not in d:
            continue
        utc = np.asarray(d["time_utc_usec"], dtype=np.float64)
        boot = np.asarray(d["timestamp"], dtype=np.float64)
        ok = utc > 0
        if not ok.any():
            continue
        fit = fit_logger_clock(boot[ok] * 1e-6, utc[ok] * 1e-6)  # UTC seconds
        if abs(fit.b) > CLOCK_WARN_RATE:
            warnings.append(f"{path}: the boot clock runs {abs(fit.b) * 100:.2f} % "
                            f"{'slow' if fit.b > 0 else 'fast'} against GPS time; times are "
                            "mapped with the fitted rate")
        info = {"time_base": "gps", "time_from": f"{name}.time_utc_usec ({fit.n} messages, "
                f"{fit.how})", "boot_rate_error_ppm": fit.b * 1e6,
                "median_gps_delay_s": fit.median_delay_s}

        def to_gps(ts_us: np.ndarray, fit: Any = fit) -> np.ndarray:
            return np.asarray(gps_from_unix(fit(np.asarray(ts_us, dtype=np.float64) * 1e-6)),
                              dtype=np.float64)

        return to_gps, info
    warnings.append(f"{path}: no GPS time in the log (no GPS message with UTC time): times "
                    "are seconds since boot, not GPS time, so this log cannot be matched by "
                    "time with other files")

    def boot_s(ts_us: np.ndarray) -> np.ndarray:
        return np.asarray(ts_us, dtype=np.float64) * 1e-6

    return boot_s, {"time_base": "boot", "time_from": "boot clock (no GPS time)"}


def _imu(d: Mapping[str, np.ndarray], t: np.ndarray) -> pd.DataFrame:
    w, f = _vec(d, "gyro_rad"), _vec(d, "accelerometer_m_s2")
    flags = np.zeros(len(t), dtype=np.uint8)
    if "accelerometer_clipping" in d:
        clip = np.asarray(d["accelerometer_clipping"], dtype=np.uint8) & 0x07
        flags = (clip << 3).astype(np.uint8)  # acc x, y, z → bits 8, 16, 32
    return IMU.make({"t_gps_s": t, "gyro_x_rps": w[:, 0], "gyro_y_rps": w[:, 1],
                     "gyro_z_rps": w[:, 2], "acc_x_mps2": f[:, 0], "acc_y_mps2": f[:, 1],
                     "acc_z_mps2": f[:, 2], "sat_flags": flags})


_IMU_TOPICS = ("sensor_combined", "vehicle_imu", "sensor_accel", "sensor_gyro")


def imu_topic_rates(topics: _Topics) -> dict[str, float]:
    """The logged rate (Hz, from the median spacing of ``timestamp``) of every instance of
    the IMU topics in the log, e.g. ``{"sensor_combined": 250.0, "vehicle_imu[1]": 1.8}``.
    PX4's logger thins topics to its profile's rates, so these are the rates in the file,
    not the sensors' own."""
    out: dict[str, float] = {}
    for (name, inst), d in sorted(topics.sets.items()):
        ts = np.asarray(d.get("timestamp", ()), dtype=np.float64)
        if name in _IMU_TOPICS and ts.size > 1:
            dt = float(np.median(np.diff(ts))) * 1e-6
            out[name if inst == 0 else f"{name}[{inst}]"] = 1.0 / dt if dt > 0 else math.nan
    return out


def imu_from_vehicle_imu(d: Mapping[str, np.ndarray], to_gps: Any) -> pd.DataFrame:
    """The IMU table of ``vehicle_imu`` (instance 0): mean rates = delta angle / delta
    velocity over their integration intervals (µs), at ``timestamp_sample``."""
    ts = d["timestamp_sample"] if "timestamp_sample" in d else d["timestamp"]
    da, dv = _vec(d, "delta_angle"), _vec(d, "delta_velocity")
    n = len(ts)
    dta = _f(d, "delta_angle_dt", n)[:, None] * 1e-6
    dtv = _f(d, "delta_velocity_dt", n)[:, None] * 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        w, f = np.where(dta > 0, da / dta, np.nan), np.where(dtv > 0, dv / dtv, np.nan)
    flags = np.zeros(n, dtype=np.uint8)
    if "delta_velocity_clipping" in d:
        flags = ((np.asarray(d["delta_velocity_clipping"], dtype=np.uint8) & 0x07) << 3
                 ).astype(np.uint8)
    return IMU.make({"t_gps_s": to_gps(ts), "gyro_x_rps": w[:, 0], "gyro_y_rps": w[:, 1],
                     "gyro_z_rps": w[:, 2], "acc_x_mps2": f[:, 0], "acc_y_mps2": f[:, 1],
                     "acc_z_mps2": f[:, 2], "sat_flags": flags})


def ubx_from_gps_dump(d: Mapping[str, np.ndarray], instance: int = 0) -> bytes:
    """The bytes the receiver ``instance`` sent, from ``gps_dump`` messages (``len`` with
    its top bit clear: from the receiver; set: to it, left out; ``data[0..78]``)."""
    n = np.asarray(d["len"]).astype(np.int64)
    keep = ((n & 0x80) == 0) & (n > 0)
    if "instance" in d:
        keep &= np.asarray(d["instance"]).astype(np.int64) == instance
    cols = sorted((k for k in d if k.startswith("data[")), key=lambda k: int(k[5:-1]))
    block = np.column_stack([np.asarray(d[k], dtype=np.uint8) for k in cols])[keep]
    ln = np.minimum(n[keep], block.shape[1])
    return b"".join(row[:k].tobytes() for row, k in zip(block, ln, strict=True))


def _gps_dump(p: Path, topics: _Topics, warnings: list[str]) -> tuple[dict[str, Any], str]:
    """The raw u-blox fields (observations, ephemerides) of a log's ``gps_dump``."""
    from mavpost.formats.ubx import read_stream

    d = topics.get("gps_dump")
    if d is None or "len" not in d:
        return {}, ""
    raw = ubx_from_gps_dump(d)
    if raw.find(b"\xb5\x62") < 0:
        warnings.append(f"{p}: gps_dump holds no u-blox UBX frames (another receiver "
                        "protocol); its raw data are not read")
        return {}, ""
    try:
        sub = read_stream(p, raw[raw.find(b"\xb5\x62"):])
    except FormatError as err:
        warnings.append(f"{p}: the u-blox stream in gps_dump is damaged ({err.what} at "
                        f"{err.where} of the stream); its raw data are not read")
        return {}, ""
    out = {k: getattr(sub, k) for k in ("gnss_obs", "gnss_epochs", "ephemeris")
           if getattr(sub, k) is not None}
    if sub.iono:
        out["iono"] = dict(sub.iono)
    warnings.extend(f"{p}: gps_dump: {w}" for w in sub.meta.extra.get("warnings", []))
    return out, "gps_dump (u-blox " + ", ".join(
        sorted(sub.meta.extra.get("message_counts", {}))) + ")"


def _latlon_deg(d: Mapping[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    if "latitude_deg" in d:
        return _f(d, "latitude_deg", n), _f(d, "longitude_deg", n)
    return _f(d, "lat", n) * 1e-7, _f(d, "lon", n) * 1e-7


def _gps(path: Path, d: Mapping[str, np.ndarray], to_gps: Any, warnings: list[str]
         ) -> pd.DataFrame:
    n = len(d["timestamp"])
    lat, lon = _latlon_deg(d, n)
    if "altitude_ellipsoid_m" in d:
        h = _f(d, "altitude_ellipsoid_m", n)
    elif "alt_ellipsoid" in d and np.any(np.asarray(d["alt_ellipsoid"]) != 0):
        h = _f(d, "alt_ellipsoid", n) * 1e-3
    else:
        h = _f(d, "altitude_msl_m", n) if "altitude_msl_m" in d else _f(d, "alt", n) * 1e-3
        warnings.append(f"{path}: the GPS messages hold no ellipsoidal height; h_m is the "
                        "height above mean sea level")
    utc = _f(d, "time_utc_usec", n)
    t = np.where(utc > 0, np.asarray(gps_from_unix(utc * 1e-6), dtype=np.float64),
                 to_gps(d["timestamp"]))
    return RECEIVER_PVT.make({
        "t_gps_s": t, "lat_rad": np.radians(lat), "lon_rad": np.radians(lon), "h_m": h,
        "vn_mps": _f(d, "vel_n_m_s", n), "ve_mps": _f(d, "vel_e_m_s", n),
        "vd_mps": _f(d, "vel_d_m_s", n), "fix": _f(d, "fix_type", n).astype(np.int32),
        "n_sat": _f(d, "satellites_used", n).astype(np.int32),
        "h_acc_m": _f(d, "eph", n), "v_acc_m": _f(d, "epv", n),
        "vel_acc_mps": _f(d, "s_variance_m_s", n)})


def _baro(topics: _Topics, to_gps: Any) -> tuple[pd.DataFrame | None, str | None]:
    d = topics.get("vehicle_air_data")
    if d is not None:
        n = len(d["timestamp"])
        return BARO.make({"t_gps_s": to_gps(d["timestamp"]),
                          "pressure_pa": _f(d, "baro_pressure_pa", n),
                          "temp_degc": _f(d, "baro_temp_celcius", n),
                          "alt_m": _f(d, "baro_alt_meter", n)}), "vehicle_air_data"
    d = topics.get("sensor_baro")
    if d is not None:
        n = len(d["timestamp"])
        p = _f(d, "pressure", n)
        if np.nanmedian(p) < 2000.0:  # older PX4 logs pressure in mbar
            p = p * 100.0
        return BARO.make({"t_gps_s": to_gps(d["timestamp"]), "pressure_pa": p,
                          "temp_degc": _f(d, "temperature", n)}), "sensor_baro"
    return None, None


def _airspeed(topics: _Topics, to_gps: Any) -> tuple[pd.DataFrame | None, str | None]:
    for name, ias, tas in (("airspeed", "indicated_airspeed_m_s", "true_airspeed_m_s"),
                           ("airspeed_validated", "indicated_airspeed_m_s",
                            "true_airspeed_m_s")):
        d = topics.get(name)
        if d is not None:
            n = len(d["timestamp"])
            return AIRSPEED.make({"t_gps_s": to_gps(d["timestamp"]), "ias_mps": _f(d, ias, n),
                                  "tas_mps": _f(d, tas, n)}), name
    return None, None


def _interp(t: np.ndarray, ts: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Linear interpolation of v(ts) at t; NaN outside [ts0, ts1]."""
    if ts.size == 0:
        return np.full(t.size, np.nan)
    out = np.interp(t, ts, v)
    out[(t < ts[0]) | (t > ts[-1])] = np.nan
    return out


def _solution(topics: _Topics, to_gps: Any, att: str, glob: str, loc: str, name: str
              ) -> tuple[NavSolution | None, list[str]]:
    """A NavSolution from an attitude topic with position/velocity topics (module doc)."""
    d = topics.get(att)
    if d is None:
        return None, []
    used = [att]
    q = np.column_stack([np.asarray(d[f"q[{i}]"], dtype=np.float64) for i in range(4)])
    roll, pitch, yaw = euler_from_quat(q)
    t = to_gps(d["timestamp"])
    n = t.size
    cols: dict[str, Any] = {"t_gps_s": t, "roll_rad": roll, "pitch_rad": pitch, "yaw_rad": yaw}
    for k in ("lat_rad", "lon_rad", "h_m", "vn_mps", "ve_mps", "vd_mps"):
        cols[k] = np.full(n, np.nan)
    lp = topics.get(loc)
    if lp is not None:
        used.append(loc)
        tl = to_gps(lp["timestamp"])
        m = len(tl)
        vok = np.asarray(lp.get("v_xy_valid", np.ones(m)), dtype=bool)
        for k, c in (("vn_mps", "vx"), ("ve_mps", "vy"), ("vd_mps", "vz")):
            cols[k] = _interp(t, tl[vok], _f(lp, c, m)[vok])
    gp = topics.get(glob)
    if gp is not None:
        used.append(glob)
        tg = to_gps(gp["timestamp"])
        m = len(tg)
        lat, lon = _f(gp, "lat", m), _f(gp, "lon", m)
        if gp["lat"].dtype.kind in "iu":  # 1e-7 degree integers (older topics)
            lat, lon = lat * 1e-7, lon * 1e-7
        h = _f(gp, "alt_ellipsoid", m) if "alt_ellipsoid" in gp else _f(gp, "alt", m)
        cols["lat_rad"] = _interp(t, tg, np.radians(lat))
        cols["lon_rad"] = _interp(t, tg, np.radians(lon))
        cols["h_m"] = _interp(t, tg, h)
    elif lp is not None and "ref_lat" in lp:
        m = len(lp["timestamp"])
        okg = np.asarray(lp.get("xy_global", np.zeros(m)), dtype=bool) & \
            np.asarray(lp.get("xy_valid", np.zeros(m)), dtype=bool)
        if okg.any():
            k0 = int(np.flatnonzero(okg)[0])
            r0 = np.asarray(ecef_from_lla(math.radians(float(lp["ref_lat"][k0])),
                                          math.radians(float(lp["ref_lon"][k0])),
                                          float(lp["ref_alt"][k0])))
            ned = np.column_stack([_f(lp, "x", m), _f(lp, "y", m), _f(lp, "z", m)])[okg]
            la, lo, hh = lla_from_ecef(np.asarray(ecef_from_ned(ned, r0)).reshape(-1, 3))
            tl = to_gps(lp["timestamp"])[okg]
            cols["lat_rad"], cols["lon_rad"] = _interp(t, tl, la), _interp(t, tl, lo)
            cols["h_m"] = _interp(t, tl, hh)
    table = NAV_SOLUTION.make(cols)
    return NavSolution(table, name, {"source": " + ".join(used), "point": "imu"}), used


def read_all(path: str | Path) -> tuple[FlightLog, dict[str, NavSolution]]:
    """Read a PX4 ULog file: the log (module docstring) and ``{"groundtruth": ...}`` for
    a simulated (SITL) log that carries ground truth.

    Raises:
        FormatError: not ULog, or damaged so that pyulog cannot read it (byte named).
    """
    from pyulog import ULog

    p = Path(path)
    data = open_bytes(p)
    if not data.startswith(MAGIC) or len(data) < HEADER_BYTES:
        raise FormatError(p, "byte 0", "not a PX4 ULog file (no ULog header)")
    warnings: list[str] = []
    end, bad = walk_messages(data)
    full = data
    cut_note = None
    if bad is not None:
        data = data[:end]
        cut_note = bad
    try:
        with captured_output() as chatter:
            ulog = ULog(io.BytesIO(data), disable_str_exceptions=True)
    except Exception as err:  # pyulog raises ULogException, struct/Index/Unicode errors
        raise FormatError(p, f"byte {HEADER_BYTES}", f"the ULog definitions are damaged "
                          f"({type(err).__name__}: {err}); mavpost cannot read this file"
                          ) from err
    topics = _Topics(ulog)
    to_gps, tinfo = _time_base(p, topics, warnings)
    if cut_note is not None:
        t_last = float(to_gps(np.array([ulog.last_timestamp]))[0])
        unit = "a ULog message" if _is_cut(full, cut_note) \
            else "a damaged ULog message (unknown type)"
        warnings.append(cut_warning(p, cut_note, None, unit,
                                    "read up to the last complete message",
                                    last_gps_s=t_last if tinfo["time_base"] == "gps" else None))
    fields: dict[str, Any] = {}
    used: dict[str, str] = {}
    sc = topics.get("sensor_combined")
    rates = imu_topic_rates(topics)
    if sc is not None:
        fields["imu"], used["imu"] = _imu(sc, to_gps(sc["timestamp"])), "sensor_combined"
    elif (vi := topics.get("vehicle_imu")) is not None and len(vi["timestamp"]) > 1:
        fields["imu"], used["imu"] = imu_from_vehicle_imu(vi, to_gps), "vehicle_imu"
    for name in _GPS_TOPICS:
        d = topics.get(name)
        if d is not None:
            fields["receiver_pvt"], used["receiver_pvt"] = _gps(p, d, to_gps, warnings), name
            break
    raw, raw_src = _gps_dump(p, topics, warnings)
    if raw_src:
        fields.update(raw)
        used["gnss_obs"] = raw_src
    fields["baro"], b = _baro(topics, to_gps)
    if b:
        used["baro"] = b
    fields["airspeed"], a = _airspeed(topics, to_gps)
    if a:
        used["airspeed"] = a
    ref, ref_used = _solution(topics, to_gps, "vehicle_attitude", "vehicle_global_position",
                              "vehicle_local_position", "px4_estimator")
    if ref is not None:
        fields["reference"], used["reference"] = ref, " + ".join(ref_used)
    sols: dict[str, NavSolution] = {}
    gt, gt_used = _solution(topics, to_gps, "vehicle_attitude_groundtruth",
                            "vehicle_global_position_groundtruth",
                            "vehicle_local_position_groundtruth", "groundtruth")
    if gt is not None:
        sols["groundtruth"] = gt
        used["groundtruth"] = " + ".join(gt_used)
    if any("corruption" in ln.lower() for ln in chatter) or ulog.file_corruption:
        warnings.append(f"{p}: pyulog found damaged messages and skipped them (the file is "
                        "damaged; values near the damage may be wrong)")
    params = {str(k): v for k, v in ulog.initial_parameters.items()
              if isinstance(v, int | float) and not isinstance(v, bool)}
    lever: tuple[float, float, float] | None = None
    keys = [f"EKF2_{w}_POS_{ax}" for w in ("GPS", "IMU") for ax in "XYZ"]
    if all(k in params for k in keys):
        dx, dy, dz = (float(params[f"EKF2_GPS_POS_{ax}"]) - float(params[f"EKF2_IMU_POS_{ax}"])
                      for ax in "XYZ")
        lever = (dx, dy, dz)
    found = topics.found()
    used_topics = {t.strip().split(" (")[0] for v in used.values() for t in v.split("+")}
    info = {str(k): str(v) for k, v in ulog.msg_info_dict.items()}
    extra: dict[str, Any] = {
        "format": "ulog", **tinfo,
        "contents": {"found": found, "used": used,
                     "not_used": sorted(k for k in found if k.split("[")[0] not in used_topics)},
        "imu_topic_rates_hz": rates,
        "parameters": params, "info": info,
        "parameters_changed": len(ulog.changed_parameters),
        "warnings": warnings,
    }
    meta = Metadata(lever_arm_ba_b_m=lever, marker=info.get("sys_name", ""),
                    receiver="", sources=(str(p),), extra=extra)
    return FlightLog(meta=meta, **{k: v for k, v in fields.items() if v is not None}), sols


def read(path: str | Path) -> FlightLog:
    """The FlightLog of a PX4 ULog file (see :func:`read_all`)."""
    return read_all(path)[0]
