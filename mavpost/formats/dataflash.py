"""ArduPilot DataFlash logs (``.bin``) → :class:`~mavpost.log.FlightLog`, with pymavlink.

pymavlink's ``DFReader_binary`` reads the self-describing ``FMT`` records and indexes
every message (type → byte offsets, its fast scan); the messages of the types used
here are then decoded all at once with numpy from those offsets and pymavlink's
struct layouts and multipliers, instead of one Python object per message (about 50×
faster; the values are the same, see the tests).  ArduPilot logs in the body frame FRD
and NED like mavpost.

* ``IMU`` (first instance) → ``imu`` (GyrX/Y/Z rad/s, AccX/Y/Z m/s²).
* ``GPS`` → ``receiver_pvt``: Lat/Lng, ``Alt`` (above mean sea level: ArduPilot logs no
  ellipsoidal height; a warning says so), NED velocity from ground speed, course and
  ``VZ``, ``Status`` as fix, ``NSats``; accuracies (1σ) ``GPA`` HAcc/VAcc/SAcc where
  logged, else the old u-blox driver's ``UBX3`` hAcc/vAcc/sAcc written just before each ``GPS``.
  ``t_gps_s`` is the receiver's GPS week/ms of the solution.
* raw GNSS, where the u-blox driver logged it (``GPS_RAW_DATA``): ``GRXH`` (one per
  RXM-RAWX epoch: rcvTime, week) with the ``GRXS`` rows written after it → ``gnss_obs``
  and ``gnss_epochs``, decoded as :mod:`mavpost.formats.ubx` decodes RXM-RAWX (time
  ``week · 604800 + rcvTime``, validity from ``trk``, σ from prD/cpD/doD, LLI from the
  lock time, GLONASS channel from ``freq − 7``).  GRXS carries no signal id: the signal
  is taken as the single-band one (GPS/QZSS/SBAS L1 C/A, Galileo E1, BeiDou B1I,
  GLONASS L1), and satellites logged twice in one epoch (a multi-band receiver) are
  left out with a warning.  Else the legacy RXM-RAW copy ``GRAW`` (GPS/SBAS L1).
  Neither shared log has them; the tests build such logs from the documented layouts.
* ``BARO`` → ``baro``; ``ARSP`` → ``airspeed``.
* the reference: ``XKF1`` (EKF3), else ``NKF1`` (EKF2), else ``EKF1`` (old EKF)
  attitude and NED velocity, with the position of ``POS`` (else ``AHR2``) interpolated
  to its times (its ``config`` says which).  ``AHR2`` (the DCM backup) and ``ATT`` (the
  attitude the autopilot flew on) are extra solutions ``"ahr2"`` and ``"att"``.
* ``PARM`` → ``meta.extra["parameters"]``; the lever arm ``GPS_POS1_* − INS_POS1_*``
  → ``meta.lever_arm_ba_b_m`` where the parameters exist.

Time: boot time (``TimeUS`` µs, or ``TimeMS`` ms in old logs) is mapped to GPS time by
the GPS messages' week and ms of week (``GWk``/``GMS``, old ``Week``/``TimeMS`` with the
boot stamp ``T``) on the line through their earliest receptions
(:func:`mavpost.formats.timefit.fit_logger_clock`: offset and rate; a boot clock off by
more than 0.1 % is reported — the two shared logs run 8.3 % slow).  A log without a GPS
week keeps boot seconds in ``t_gps_s`` with a warning.

Damage: a file cut by a power loss is read up to its last complete message (warning with
byte and time); bytes that are not messages (pymavlink skips them) are counted in a
warning with the first offset; a file without a readable FMT record is refused.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import FormatError
from mavpost.formats.notes import captured_output, cut_warning
from mavpost.formats.timefit import fit_logger_clock
from mavpost.formats.ubx import SIGNALS, obs_tables, sat_id
from mavpost.geo.rotations import angle_wrap
from mavpost.geo.time import SECONDS_PER_WEEK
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
from mavpost.signals import carrier_hz

HEAD = b"\xa3\x95"
FMT_HEAD = b"\xa3\x95\x80"
CLOCK_WARN_RATE = 1e-3
"""A boot clock off GPS time by more than this (1000 ppm) is reported."""
_REFERENCES = ("XKF1", "NKF1", "EKF1")
_STRUCT_NP = {"b": "i1", "B": "u1", "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4",
              "q": "<i8", "Q": "<u8", "f": "<f4", "d": "<f8", "c": "S1"}


def sniff(path: Path, head: bytes) -> bool:
    """True for a DataFlash log: it starts with an FMT record (``A3 95 80``)."""
    return head.startswith(FMT_HEAD)


def _dtype(msg_struct: str) -> np.dtype:
    """numpy dtype of a little-endian struct layout such as ``<QffB16s32h``."""
    fields: list[tuple[Any, ...]] = []
    for k, (count, code) in enumerate(re.findall(r"(\d*)([a-zA-Z])", msg_struct.lstrip("<"))):
        n = int(count) if count else 1
        if code == "s":
            fields.append((f"f{k}", f"S{n}"))
        else:
            base = _STRUCT_NP[code]
            fields.append((f"f{k}", base) if n == 1 else (f"f{k}", base, (n,)))
    return np.dtype(fields)


class _Log:
    """A DataFlash log indexed by pymavlink, with vectorised decoding of one type."""

    def __init__(self, path: Path) -> None:
        from pymavlink import DFReader

        self.path = path
        try:
            self.data = path.read_bytes()
        except OSError as err:
            raise FormatError(path, "", f"cannot read the file ({err.strerror})") from err
        if not self.data.startswith(FMT_HEAD):
            raise FormatError(path, "byte 0", "not an ArduPilot DataFlash log (no FMT record "
                              "at the start)")
        try:
            with captured_output() as noise:
                self.r = DFReader.DFReader_binary(str(path), zero_time_base=False)
        except Exception as err:  # pymavlink raises struct/Index/Key/Value/Unicode errors
            raise FormatError(path, "byte 0", f"the DataFlash format records are damaged "
                              f"({type(err).__name__}: {err}); mavpost cannot read this file"
                              ) from err
        self.buf = np.frombuffer(self.data, np.uint8)
        self.noise = [ln for ln in noise if ln.strip()]
        self.last_complete = 0

    def counts(self) -> dict[str, int]:
        return {self.r.id_to_name[i]: int(c) for i, c in enumerate(self.r.counts)
                if c and i in self.r.id_to_name}

    def table(self, name: str) -> dict[str, np.ndarray] | None:
        """Every complete message of type ``name`` as arrays by column (multipliers
        applied), or None when the log has none."""
        mid = self.r.name_to_id.get(name)
        if mid is None or not self.r.offsets[mid]:
            return None
        fmt = self.r.formats[mid]
        offs = np.asarray(self.r.offsets[mid], dtype=np.int64)
        offs = offs[offs + fmt.len <= len(self.data)]
        if offs.size == 0:
            return None
        self.last_complete = max(self.last_complete, int(offs[-1]) + fmt.len)
        dt = _dtype(fmt.msg_struct)
        if dt.itemsize != fmt.len - 3:
            raise FormatError(self.path, f"byte {int(offs[0])}", f"the FMT record of {name} "
                              f"says {fmt.len} bytes but its fields take {dt.itemsize + 3}")
        idx = offs[:, None] + 3 + np.arange(dt.itemsize)[None, :]
        rec = self.buf[idx].copy().view(dt).reshape(-1)
        out: dict[str, np.ndarray] = {}
        for k, col in enumerate(fmt.columns):
            v = rec[f"f{k}"]
            mult = fmt.msg_mults[k] if k < len(fmt.msg_mults) else None
            if v.dtype.kind in "iuf" and v.ndim == 1:
                v = v.astype(np.float64) * (mult if mult else 1.0)
            out[col] = v
        out["_offset"] = offs
        return out


def _boot_s(d: Mapping[str, np.ndarray]) -> np.ndarray:
    if "TimeUS" in d:
        return np.asarray(d["TimeUS"], dtype=np.float64) * 1e-6
    return np.asarray(d["TimeMS"], dtype=np.float64) * 1e-3


def _gps_times(g: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(boot s, GPS s) of GPS messages; GPS NaN where the week is unknown."""
    if "GWk" in g:
        week, ms, boot = g["GWk"], g["GMS"], _boot_s(g)
    else:  # old logs: TimeMS is the GPS ms of week, T the boot ms
        week, ms = g["Week"], g["TimeMS"]
        boot = np.asarray(g["T"], dtype=np.float64) * 1e-3
    t = np.where(np.asarray(week) > 0, np.asarray(week, dtype=np.float64) * SECONDS_PER_WEEK
                 + np.asarray(ms, dtype=np.float64) * 1e-3, np.nan)
    return boot, t


def _time_base(path: Path, g: Mapping[str, np.ndarray] | None, warnings: list[str]
               ) -> tuple[Any, dict[str, Any]]:
    if g is not None:
        boot, t = _gps_times(g)
        ok = np.isfinite(t)
        if ok.any():
            fit = fit_logger_clock(boot[ok], t[ok])
            if abs(fit.b) > CLOCK_WARN_RATE:
                warnings.append(f"{path}: the autopilot's boot clock runs "
                                f"{abs(fit.b) * 100:.2f} % {'slow' if fit.b > 0 else 'fast'} "
                                "against GPS time; times are mapped with the fitted rate "
                                "(sensor rates in GPS time differ from the nominal ones)")
            return fit, {"time_base": "gps", "time_from": f"GPS week/ms ({fit.n} messages, "
                         f"{fit.how})", "boot_rate_error_ppm": fit.b * 1e6,
                         "median_gps_delay_s": fit.median_delay_s}
    warnings.append(f"{path}: no GPS week in the log (no GPS fix): times are seconds since "
                    "boot, not GPS time, so this log cannot be matched by time with other files")

    def boot_clock(s: np.ndarray) -> np.ndarray:
        return np.asarray(s, dtype=np.float64)

    return boot_clock, {"time_base": "boot", "time_from": "boot clock (no GPS time)"}


def _imu(d: Mapping[str, np.ndarray], to_gps: Any) -> pd.DataFrame:
    return IMU.make({"t_gps_s": to_gps(_boot_s(d)),
                     "gyro_x_rps": d["GyrX"], "gyro_y_rps": d["GyrY"], "gyro_z_rps": d["GyrZ"],
                     "acc_x_mps2": d["AccX"], "acc_y_mps2": d["AccY"], "acc_z_mps2": d["AccZ"]})


def _first_instance(d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Rows of the first sensor instance (``I`` or ``Instance`` column) when there is one."""
    for key in ("I", "Instance"):
        if key in d:
            keep = np.asarray(d[key]) == np.min(d[key])
            return {k: v[keep] for k, v in d.items()}
    return d


def _accuracies(g: Mapping[str, np.ndarray], gpa: Mapping[str, np.ndarray] | None,
                ubx3: Mapping[str, np.ndarray] | None) -> tuple[np.ndarray, ...]:
    """(h_acc_m, v_acc_m, vel_acc_mps) of the GPS rows: ``GPA`` HAcc/VAcc/SAcc (one row
    per GPS row), else the old u-blox ``UBX3`` hAcc/vAcc/sAcc written last before the GPS
    message (and within 0.1 s of its boot time); NaN where neither is logged."""
    n = len(g["Lat"])
    nan = np.full(n, np.nan)
    if gpa is not None and len(gpa.get("HAcc", ())) == n:
        return (np.asarray(gpa["HAcc"]), np.asarray(gpa["VAcc"]),
                np.asarray(gpa["SAcc"]) if "SAcc" in gpa else nan)
    if ubx3 is None or not len(ubx3.get("hAcc", ())) or n == 0:
        return nan, nan, nan
    tg, tu = _gps_times(g)[0], _boot_s(ubx3)
    # the driver writes UBX3 just before the GPS message of the same solution
    i = np.clip(np.searchsorted(ubx3["_offset"], g["_offset"]) - 1, 0, len(tu) - 1)
    ok = np.abs(tu[i] - tg) <= 0.1
    return tuple(np.where(ok, np.asarray(ubx3[k], dtype=np.float64)[i], np.nan)
                 for k in ("hAcc", "vAcc", "sAcc"))


def _gps(path: Path, g: Mapping[str, np.ndarray], acc: tuple[np.ndarray, ...],
         to_gps: Any, warnings: list[str]) -> pd.DataFrame:
    boot, t_msg = _gps_times(g)
    t = np.where(np.isfinite(t_msg), t_msg, to_gps(boot))
    spd, crs = np.asarray(g["Spd"]), np.radians(np.asarray(g["GCrs"]))
    n = len(t)
    warnings.append(f"{path}: ArduPilot logs GPS height above mean sea level; h_m of the "
                    "receiver solution is that height, not the ellipsoidal one")
    return RECEIVER_PVT.make({
        "t_gps_s": t, "lat_rad": np.radians(g["Lat"]), "lon_rad": np.radians(g["Lng"]),
        "h_m": g["Alt"], "vn_mps": spd * np.cos(crs), "ve_mps": spd * np.sin(crs),
        "vd_mps": g.get("VZ", np.full(n, np.nan)), "fix": np.asarray(g["Status"]).astype(int),
        "n_sat": np.asarray(g["NSats"]).astype(int), "h_acc_m": acc[0], "v_acc_m": acc[1],
        "vel_acc_mps": acc[2]})


def _raw_rawx(path: Path, h: Mapping[str, np.ndarray], r: Mapping[str, np.ndarray],
              warnings: list[str]) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    """``gnss_obs``/``gnss_epochs`` from the u-blox RXM-RAWX copy: ``GRXH`` (one per epoch:
    rcvTime s of week, week, numMeas) and the ``GRXS`` rows written after it."""
    t_ep = np.asarray(h["week"], dtype=np.float64) * SECONDS_PER_WEEK + np.asarray(
        h["rcvTime"], dtype=np.float64)
    k = np.searchsorted(h["_offset"], r["_offset"]) - 1  # the GRXH before each GRXS
    keep = k >= 0
    if not keep.all():
        warnings.append(f"{path}: {int((~keep).sum())} GRXS measurement(s) before the first "
                        "GRXH epoch header were left out (their time is unknown)")
    r = {c: v[keep] for c, v in r.items()}
    k = k[keep]
    n_meas = np.asarray(h["numMeas"]).astype(np.int64)
    got = np.bincount(k, minlength=len(t_ep))
    short = np.flatnonzero(got != n_meas)
    if short.size:
        warnings.append(f"{path}: {short.size} GRXH epoch(s) are not followed by the number of "
                        f"GRXS measurements they announce (the first at byte "
                        f"{int(h['_offset'][short[0]])}); the measurements logged are used")
    gnss, sv = np.asarray(r["gnss"]).astype(int), np.asarray(r["sv"]).astype(int)
    t = t_ep[k]
    # GRXS has no signal id: ArduPilot logs the single-frequency (M8) signals; a satellite
    # logged twice in one epoch (a multi-band receiver) cannot be told apart and is left out
    key = pd.MultiIndex.from_arrays([k, gnss, sv])
    dup = key.duplicated(keep=False)
    if dup.any():
        warnings.append(f"{path}: {int(dup.sum())} GRXS measurements of satellites logged "
                        "more than once in an epoch were left out (GRXS has no signal id, so "
                        "the bands of a multi-band receiver cannot be told apart)")
    sats = [sat_id(g, v) for g, v in zip(gnss, sv, strict=True)]
    codes = [SIGNALS.get((g, 0)) for g in gnss]
    ok = ~dup & np.array([a is not None and c is not None for a, c in zip(sats, codes,
                                                                         strict=True)], bool)
    trk = np.asarray(r["trk"]).astype(int)
    freq = np.array([c[1] if c else np.nan for c in codes])
    glo = gnss == 6
    if glo.any():
        freq[glo] = [carrier_hz("R", "1", int(f) - 7) for f in np.asarray(r["freq"])[glo]]
    sel = np.flatnonzero(ok)
    obs = {
        "t_gps_s": t[sel], "sat": [sats[i] for i in sel],
        "signal": [c[0] if (c := codes[i]) else "" for i in sel],
        "pr_m": np.where(trk & 1, r["prMes"], np.nan)[sel],
        "cp_cyc": np.where(trk & 2, r["cpMes"], np.nan)[sel],
        "dop_hz": np.asarray(r["doMes"], dtype=np.float64)[sel],
        "cn0_dbhz": np.asarray(r["cno"], dtype=np.float64)[sel], "freq_hz": freq[sel],
        "locktime_ms": np.asarray(r["lock"], dtype=np.float64)[sel],
        "half_valid": (trk & 4).astype(bool)[sel], "sub_half": (trk & 8).astype(bool)[sel],
        "pr_std_m": 0.01 * 2.0 ** (np.asarray(r["prD"]).astype(int) & 15)[sel],
        "cp_std_cyc": 0.004 * (np.asarray(r["cpD"]).astype(int) & 15)[sel],
        "dop_std_hz": 0.002 * 2.0 ** (np.asarray(r["doD"]).astype(int) & 15)[sel],
        "lli_rcv": np.zeros(sel.size, np.uint8), "legacy": np.zeros(sel.size, bool)}
    order = np.argsort(t_ep, kind="stable")
    return obs_tables(obs, [(float(t_ep[i]), 0) for i in order])


def _raw_raw(path: Path, g: Mapping[str, np.ndarray]
             ) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    """``gnss_obs``/``gnss_epochs`` from the u-blox RXM-RAW copy ``GRAW`` (one row per
    satellite: WkMS, Week, sv, prMes, cpMes, doMes, mesQI, cno, lli; GPS/SBAS L1)."""
    t = np.asarray(g["Week"], dtype=np.float64) * SECONDS_PER_WEEK + np.asarray(
        g["WkMS"], dtype=np.float64) * 1e-3
    sv = np.asarray(g["sv"]).astype(int)
    sats = [sat_id(1, v) if v >= 120 else sat_id(0, v) for v in sv]
    sel = np.flatnonzero([s is not None for s in sats])
    qi = np.asarray(g["mesQI"]).astype(int)
    n = sel.size
    obs = {
        "t_gps_s": t[sel], "sat": [sats[i] for i in sel], "signal": ["1C"] * n,
        "pr_m": np.where(qi >= 4, g["prMes"], np.nan)[sel],
        "cp_cyc": np.where(qi >= 5, g["cpMes"], np.nan)[sel],
        "dop_hz": np.where(qi >= 4, g["doMes"], np.nan)[sel],
        "cn0_dbhz": np.asarray(g["cno"], dtype=np.float64)[sel],
        "freq_hz": np.full(n, SIGNALS[(0, 0)][1]), "locktime_ms": np.full(n, np.nan),
        "half_valid": np.ones(n, bool), "sub_half": np.zeros(n, bool),
        "pr_std_m": np.full(n, np.nan), "cp_std_cyc": np.full(n, np.nan),
        "dop_std_hz": np.full(n, np.nan),
        "lli_rcv": (np.asarray(g["lli"]).astype(int) & 3).astype(np.uint8)[sel],
        "legacy": np.ones(n, bool)}
    return obs_tables(obs, [(float(x), 0) for x in np.unique(t[sel])])


def _raw_gnss(path: Path, lg: _Log, warnings: list[str]) -> tuple[dict[str, Any], str | None]:
    """The raw GNSS fields of the log (GRXH/GRXS, else GRAW) and what they came from."""
    h, r = lg.table("GRXH"), lg.table("GRXS")
    if h is not None and r is not None:
        obs, ep = _raw_rawx(path, _first_instance(h), r, warnings)
        src = "GRXH + GRXS"
    elif (g := lg.table("GRAW")) is not None:
        obs, ep = _raw_raw(path, g)
        src = "GRAW"
    else:
        return {}, None
    if obs is None or not len(obs):
        return {}, None
    return {"gnss_obs": obs, "gnss_epochs": ep}, src


def _interp(t: np.ndarray, ts: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.interp(t, ts, v) if ts.size else np.full(t.size, np.nan)
    if ts.size:
        out[(t < ts[0]) | (t > ts[-1])] = np.nan
    return out


def _attitude(d: Mapping[str, np.ndarray], to_gps: Any, name: str, source: str,
              pos: Mapping[str, np.ndarray] | None, pos_name: str | None) -> NavSolution:
    t = to_gps(_boot_s(d))
    n = t.size
    nan = np.full(n, np.nan)
    cols: dict[str, Any] = {"t_gps_s": t, "roll_rad": np.radians(d["Roll"]),
                            "pitch_rad": np.radians(d["Pitch"]),
                            "yaw_rad": angle_wrap(np.radians(d["Yaw"])),
                            "vn_mps": d.get("VN", nan), "ve_mps": d.get("VE", nan),
                            "vd_mps": d.get("VD", nan)}
    src = [source]
    if pos is not None and pos_name is not None:
        tp = to_gps(_boot_s(pos))
        good = (np.asarray(pos["Lat"]) != 0) | (np.asarray(pos["Lng"]) != 0)
        cols["lat_rad"] = _interp(t, tp[good], np.radians(pos["Lat"][good]))
        cols["lon_rad"] = _interp(t, tp[good], np.radians(pos["Lng"][good]))
        cols["h_m"] = _interp(t, tp[good], np.asarray(pos["Alt"])[good])
        src.append(f"{pos_name} position (height above mean sea level)")
    else:
        cols.update(lat_rad=nan, lon_rad=nan, h_m=nan)
    return NavSolution(NAV_SOLUTION.make(cols), name, {"source": " + ".join(src),
                                                       "point": "imu"})


def read_all(path: str | Path) -> tuple[FlightLog, dict[str, NavSolution]]:
    """Read an ArduPilot DataFlash ``.bin`` log: the log (module docstring) and the extra
    attitude solutions ``"ahr2"`` and ``"att"``.

    Raises:
        FormatError: not a DataFlash log, or format records pymavlink cannot read.
    """
    p = Path(path)
    lg = _Log(p)
    try:
        return _read(p, lg)
    except KeyError as err:  # a message type whose FMT record lacks a column it must have
        raise FormatError(p, "FMT records", f"a message lacks the column {err}; its format "
                          "record is damaged or of an ArduPilot version mavpost does not know"
                          ) from err


def _read(p: Path, lg: _Log) -> tuple[FlightLog, dict[str, NavSolution]]:
    warnings: list[str] = []
    used: dict[str, str] = {}
    g = lg.table("GPS")
    if g is not None:
        g = _first_instance(g)
    to_gps, tinfo = _time_base(p, g, warnings)
    fields: dict[str, Any] = {}
    imu = lg.table("IMU")
    if imu is not None:
        fields["imu"], used["imu"] = _imu(_first_instance(imu), to_gps), "IMU"
    if g is not None:
        fix = np.asarray(g["Status"]) >= 2
        gsel = {k: v[fix] for k, v in g.items()}
        if fix.any():
            gpa, ubx3 = lg.table("GPA"), lg.table("UBX3")
            acc = _accuracies(gsel, _first_instance(gpa) if gpa else None,
                              _first_instance(ubx3) if ubx3 else None)
            fields["receiver_pvt"] = _gps(p, gsel, acc, to_gps, warnings)
            used["receiver_pvt"] = "GPS (fix ≥ 2D)" + (
                " + GPA" if gpa else (" + UBX3" if ubx3 else ""))
    raw, raw_src = _raw_gnss(p, lg, warnings)
    if raw_src:
        fields.update(raw)
        used["gnss_obs"] = raw_src
    baro = lg.table("BARO")
    if baro is not None:
        b = _first_instance(baro)
        fields["baro"] = BARO.make({"t_gps_s": to_gps(_boot_s(b)), "pressure_pa": b["Press"],
                                    "temp_degc": b.get("Temp"), "alt_m": b.get("Alt")})
        used["baro"] = "BARO"
    arsp = lg.table("ARSP")
    if arsp is not None:
        a = _first_instance(arsp)
        fields["airspeed"] = AIRSPEED.make({"t_gps_s": to_gps(_boot_s(a)),
                                            "ias_mps": a["Airspeed"],
                                            "dp_pa": a.get("DiffPress")})
        used["airspeed"] = "ARSP"
    pos_name = "POS" if lg.table("POS") is not None else ("AHR2" if lg.table("AHR2") is not None
                                                          else None)
    pos = lg.table(pos_name) if pos_name else None
    for name in _REFERENCES:
        d = lg.table(name)
        if d is not None:
            if "C" in d:  # EKF2/EKF3 log one row per core: the first core
                d = {k: v[np.asarray(d["C"]) == np.min(d["C"])] for k, v in d.items()}
            fields["reference"] = _attitude(d, to_gps, "ardupilot_ekf", name, pos, pos_name)
            used["reference"] = name + (f" + {pos_name}" if pos_name else "")
            break
    sols: dict[str, NavSolution] = {}
    ahr2 = lg.table("AHR2")
    if ahr2 is not None:
        sols["ahr2"] = _attitude(ahr2, to_gps, "ahr2", "AHR2", ahr2, "AHR2")
        used["solution ahr2"] = "AHR2"
    att = lg.table("ATT")
    if att is not None:
        sols["att"] = _attitude(att, to_gps, "att", "ATT", None, None)
        used["solution att"] = "ATT"
    params: dict[str, float] = {}
    parm = lg.table("PARM")
    if parm is not None:
        for name_b, val in zip(parm["Name"], parm["Value"], strict=True):
            params.setdefault(name_b.split(b"\0")[0].decode("ascii", "replace"), float(val))
    lever: tuple[float, float, float] | None = None
    if all(f"{w}_POS1_{ax}" in params for w in ("GPS", "INS") for ax in "XYZ"):
        dx, dy, dz = (params[f"GPS_POS1_{ax}"] - params[f"INS_POS1_{ax}"] for ax in "XYZ")
        lever = (dx, dy, dz)
    counts = lg.counts()
    # a message cut by the end of the file: its offset is indexed but its body is missing
    cut_at = [int(lg.r.offsets[i][-1]) for i in range(256) if lg.r.offsets[i]
              and i in lg.r.formats and lg.r.offsets[i][-1] + lg.r.formats[i].len > len(lg.data)]
    if cut_at:
        t_last = float(fields["imu"]["t_gps_s"].iloc[-1]) if "imu" in fields else None
        warnings.append(cut_warning(p, min(cut_at), None, "a DataFlash message",
                                    "read up to the last complete message",
                                    last_gps_s=t_last if tinfo["time_base"] == "gps" else None))
    bad = [ln for ln in lg.noise if ln.startswith(("bad header", "unknown msg type"))]
    # the compiled indexer prints one line a byte: count stretches of consecutive offsets
    offs = [int(m.group(1)) for ln in bad if (m := re.search(r"at (\d+)", ln))]
    stretches = 1 + sum(1 for a, b in itertools.pairwise(offs) if b != a + 1) \
        if offs else len(bad)
    if bad:
        first = re.search(r"at (\d+)", bad[0])
        warnings.append(f"{p}: {stretches} stretch(es) of bytes that are not DataFlash "
                        f"messages ({len(bad)} bytes) were skipped (the first at byte "
                        f"{first.group(1) if first else '?'}); the file is damaged there")
    used_types = {u.split(" ")[0] for v in used.values() for u in v.split(" + ")}
    extra: dict[str, Any] = {
        "format": "dataflash", **tinfo,
        "contents": {"found": counts, "used": used,
                     "not_used": sorted(k for k in counts if k not in used_types
                                        and k not in ("FMT", "PARM", "FMTU", "UNIT", "MULT"))},
        "parameters": params, "warnings": warnings,
    }
    meta = Metadata(lever_arm_ba_b_m=lever, sources=(str(p),), extra=extra)
    return FlightLog(meta=meta, **fields), sols


def read(path: str | Path) -> FlightLog:
    """The FlightLog of a DataFlash log (see :func:`read_all`)."""
    return read_all(path)[0]
