"""u-blox UBX binary logs → :class:`~mavpost.log.FlightLog`.

Reads what a post-processor needs from a u-blox receiver log:

* UBX-RXM-RAWX (M8T/F9/X20 raw measurements) → ``gnss_obs`` (long form) and
  ``gnss_epochs``; the legacy UBX-RXM-RAW of u-blox 5/6 receivers too (GPS/SBAS L1).
* UBX-RXM-SFRBX (and the legacy UBX-RXM-SFRB) → broadcast GPS and QZSS LNAV
  ephemerides, the GPS Klobuchar parameters (subframe 4 page 18) and Galileo I/NAV
  ephemerides (word types 1–5) → ``ephemeris`` and ``iono``.  Other navigation
  messages (GPS CNAV, Galileo F/NAV and C/NAV, BeiDou D1/D2, GLONASS, SBAS) are
  counted in ``meta.extra['sfrbx_skipped']`` but not decoded.
* UBX-NAV-PVT → ``receiver_pvt``.
* UBX-NAV-PVAT (the sensor-fusion position, velocity and attitude of F9R-class
  receivers), else UBX-NAV-ATT (attitude, heading as yaw) → the log's ``reference``.
* UBX-ESF-MEAS (the sensor data of F9R/M8L/ADR receivers) → ``imu``: the gyro (types
  14, 13, 5: x, y, z, 2⁻¹² °/s) and accelerometer (16, 17, 18, 2⁻¹⁰ m/s²) messages,
  signed 24-bit; one row per gyro message, the accelerometer interpolated to its time
  tag, gyro temperature (type 12) as ``temp_degc``.  Time is the sensor time tag
  (``timeTag`` ms → s; ``meta.extra["time_base"] == "sensor"``): the file holds no link
  from it to GPS time.  Axes are the receiver's sensor axes as logged (no mounting is
  applied; a warning says so).  Runs of time tags split by a jump over 1 s (a restart)
  keep the longest.  A file that also holds GPS-timed messages (raw data, NAV-PVT,
  NAV-PVAT/ATT) keeps no ESF IMU (it could not be combined with them) and says so.
  ESF-RAW is listed, not read.
* ``meta.extra["contents"]``: every message type found with its count, which channel
  each used type feeds, and why the others are not used.

pyubx2 does the framing, the checksum and the field parsing; the rest is written
here because pyubx2 stops at the message fields: it does not map (gnssId, sigId) to
RINEX signal codes and carrier frequencies, derive loss-of-lock indicators from the
lock-time counter, or decode navigation subframes (that is :mod:`mavpost.formats.navmsg`).

Conventions and choices (u-blox F9/X20 interface descriptions, UBX-RXM-RAWX):

* Time: ``t_gps_s = week · 604800 + rcvTow``.  ``rcvTow`` is the receiver's local
  time tag, "approximately aligned" to GPS time; its offset is the receiver clock
  bias, which positioning estimates.  ``leapS`` (GPS − UTC) is not needed for GPS
  time; it is kept in ``meta.extra['leap_seconds']``.  Epochs with the ``clkReset``
  bit are listed in ``meta.extra['clock_reset_t_gps_s']`` and flagged in the epoch
  table column ``clk_reset``.
* Doppler: ``doMes`` is positive for approaching satellites (u-blox states this),
  the RINEX and :data:`~mavpost.log.GNSS_OBS` convention, so it is copied as is.
  ``cpMes`` has the RINEX sign (phase range grows with range).
* Validity: ``pr_m`` is NaN unless ``prValid``; ``cp_cyc`` is NaN unless
  ``cpValid``.  The standard deviations the receiver reports are kept as extra
  columns ``pr_std_m`` (0.01·2ⁿ m), ``cp_std_cyc`` (0.004·n cycles), ``dop_std_hz``
  (0.002·2ⁿ Hz), with the phase lock time ``locktime_ms`` (NaN for RXM-RAW).
* LLI: bit 1 (:data:`~mavpost.log.LLI_LOSS_OF_LOCK`) when the phase lock-time counter
  shows that lock started after the previous epoch in which this signal had a
  valid phase (``locktime`` below the previous value, or below the time since that
  epoch), or when the receiver's half-cycle correction (``subHalfCyc``) changed
  since then (the phase then jumped by half a cycle).  Bit 2
  (:data:`~mavpost.log.LLI_HALF_CYCLE`) while the half-cycle ambiguity is unresolved
  (``halfCyc`` clear).  The first phase of a signal in the file has no LLI.
  Legacy RXM-RAW carries its own RINEX-style LLI, used as is; phase is kept only when
  ``mesQI ≥ 5`` (u-blox: carrier phase valid) and pseudorange when ``mesQI ≥ 4``.
* GLONASS carrier frequency from ``freqId − 7`` (channel number k).

Damaged input: a frame whose checksum or length is wrong raises
:class:`~mavpost.errors.FormatError` with the byte offset of the frame.  A log cut
in the middle of its last frame (the normal end of a logging stream that was
stopped or copied while recording) is read up to the last complete frame, and the
cut is noted in ``meta.extra['warnings']`` with its byte offset.
"""

from __future__ import annotations

import io
import math
from collections import Counter
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import FormatError
from mavpost.formats._io import open_bytes
from mavpost.formats.navmsg import (
    NavDecoder,
    inav_word_from_page,
    lnav_subframe_from_data24,
    lnav_subframe_from_words30,
    nearest_time,
)
from mavpost.geo.rotations import angle_wrap
from mavpost.geo.time import SECONDS_PER_WEEK, gps_seconds, leap_seconds_at_utc
from mavpost.log import (
    EPOCHS,
    GNSS_OBS,
    IMU,
    IMU_ACC,
    IMU_GYRO,
    LLI_HALF_CYCLE,
    LLI_LOSS_OF_LOCK,
    NAV_SOLUTION,
    RECEIVER_PVT,
    FlightLog,
    Metadata,
    NavSolution,
)
from mavpost.signals import carrier_hz

_SYNC = b"\xb5\x62"

# u-blox gnssId → RINEX system letter
_SYS = {0: "G", 1: "S", 2: "E", 3: "C", 5: "J", 6: "R", 7: "I"}
_L1_HZ = carrier_hz("G", "1")

_SIGNAL_CODES: dict[tuple[int, int], str] = {
    (0, 0): "1C", (0, 3): "2L", (0, 4): "2S", (0, 6): "5I", (0, 7): "5Q",
    (1, 0): "1C",
    (2, 0): "1C", (2, 1): "1B", (2, 3): "5I", (2, 4): "5Q",
    (2, 5): "7I", (2, 6): "7Q", (2, 8): "6B", (2, 9): "6C",
    (3, 0): "2I", (3, 1): "2I", (3, 2): "7I", (3, 3): "7I",
    (3, 4): "6I", (3, 10): "6I", (3, 5): "1P", (3, 6): "1D", (3, 7): "5P", (3, 8): "5D",
    (5, 0): "1C", (5, 1): "1Z", (5, 4): "2S", (5, 5): "2L",
    (5, 8): "5I", (5, 9): "5Q", (5, 12): "1E",
    (6, 0): "1C", (6, 2): "2C",
    (7, 0): "5A",
}
SIGNALS: dict[tuple[int, int], tuple[str, float]] = {
    (g, sig): (code, carrier_hz(_SYS[g], code)) for (g, sig), code in _SIGNAL_CODES.items()
}
"""(u-blox gnssId, sigId) → (RINEX 3 signal code, carrier frequency Hz; NaN for GLONASS
FDMA, computed from the channel).  From the sigId table of the u-blox F9/X20
interface descriptions; BeiDou B1I is RINEX band 2, B3I band 6, B2I band 7.  The
frequencies are those of :mod:`mavpost.signals`."""


def sat_id(gnss_id: int, sv_id: int) -> str | None:
    """RINEX satellite id (``G05``, ``S33``, ``R07``, ...) of a u-blox gnssId/svId, or None
    when unknown (e.g. GLONASS slot 255)."""
    sys = _SYS.get(gnss_id)
    if sys is None:
        return None
    if sys == "S":
        prn = sv_id - 100 if sv_id >= 120 else sv_id
    elif sys == "R" and not 1 <= sv_id <= 32:
        return None
    elif sys == "J" and sv_id >= 193:
        prn = sv_id - 192
    else:
        prn = sv_id
    if not 1 <= prn <= 99:
        return None
    return f"{sys}{prn:02d}"


# --- sniffing -------------------------------------------------------------------------


def _checksum(frame_body: bytes) -> bytes:
    a = b = 0
    for x in frame_body:
        a = (a + x) & 0xFF
        b = (b + a) & 0xFF
    return bytes((a, b))


def sniff(path: Path, head: bytes) -> bool:
    """True when ``head`` (the first bytes of ``path``) holds a complete UBX frame with a
    valid checksum, or begins one that extends beyond ``head``."""
    i = head.find(_SYNC)
    while i >= 0:
        if len(head) < i + 6:
            return False
        length = int.from_bytes(head[i + 4:i + 6], "little")
        end = i + 8 + length
        if end > len(head):
            return head[i + 2] in (0x01, 0x02, 0x0A, 0x0D, 0x10, 0x13, 0x28) and i == 0
        if _checksum(head[i + 2:end - 2]) == head[end - 2:end]:
            return True
        i = head.find(_SYNC, i + 1)
    return False


# --- reading --------------------------------------------------------------------------


def _frames(path: Path, data: bytes, warnings: list[str]) -> Iterator[Any]:
    """Yield parsed UBX messages in file order; see the module docstring for errors."""
    from pyubx2 import UBXReader  # here: sniffing (every log's) must not import pyubx2
    from pyubx2.exceptions import UBXStreamError

    stream = io.BytesIO(data)
    reader = UBXReader(stream, protfilter=2, quitonerror=2, validate=1)
    end = 0  # end of the last complete frame
    while True:
        start = stream.tell()
        try:
            _, msg = reader.read()
        except UBXStreamError as err:
            if stream.tell() < len(data):
                bad = data.rfind(_SYNC, start, stream.tell())
                raise FormatError(path, f"byte {max(bad, start)}",
                                  f"UBX stream broken: {err}") from err
            msg = None
        except Exception as err:  # pyubx2/pynmeagps parse errors and decode errors
            bad = data.rfind(_SYNC, start, stream.tell())
            raise FormatError(path, f"byte {max(bad, start)}",
                              f"corrupt UBX frame ({err}); the file is damaged") from err
        if msg is None:
            cut = data.find(_SYNC, end)
            if cut >= 0:
                warnings.append(f"file ends inside a UBX frame that starts at byte {cut} "
                                f"({len(data) - cut} bytes); read up to the last complete frame")
            return
        end = stream.tell()
        yield msg


def read(path: str | Path) -> FlightLog:
    """Read a u-blox UBX log.

    Args:
        path: the ``.ubx`` file.
    Returns:
        a FlightLog with ``gnss_obs`` and ``gnss_epochs`` (when the log has RXM-RAWX or
        RXM-RAW), ``ephemeris`` and ``iono`` (from RXM-SFRBX/SFRB), ``receiver_pvt``
        (from NAV-PVT); channels the log lacks are None.
    Raises:
        FormatError: unreadable file or a damaged frame (byte offset given).
    """
    path = Path(path)
    data = open_bytes(path)  # decompressed, as the registry's sniffer saw it
    if not sniff(path, data[:65536]):
        raise FormatError(path, "byte 0", "no UBX frame found; is this a u-blox binary log?")
    return read_stream(path, data)


def read_stream(path: str | Path, data: bytes) -> FlightLog:
    """:func:`read` of UBX bytes that came from ``path`` in another container (e.g. the
    raw receiver stream an autopilot logged); byte offsets in errors are offsets in
    ``data``."""
    path = Path(path)

    warnings: list[str] = []
    counts: Counter[str] = Counter()
    obs: dict[str, list[Any]] = {k: [] for k in OBS_KEYS}
    epochs: list[tuple[float, int]] = []
    pvt: list[dict[str, Any]] = []
    pvat: list[dict[str, Any]] = []
    att: list[tuple[float, ...] | Any] = []
    esf_types: Counter[int] = Counter()
    esf_meas: list[tuple[float, dict[int, float]]] = []
    nav_msgs: list[tuple[str, Any, float | None]] = []  # (kind, message, t_last)
    skipped: Counter[str] = Counter()
    leap_s: int | None = None
    t_last: float | None = None

    for msg in _frames(path, data, warnings):
        ident = msg.identity
        counts[ident] += 1
        if ident == "RXM-RAWX":
            t = float(msg.week) * SECONDS_PER_WEEK + float(msg.rcvTow)
            t_last = t
            if msg.leapSec:
                leap_s = int(msg.leapS)
            epochs.append((t, int(msg.clkReset)))
            _add_rawx(msg, t, obs)
        elif ident == "RXM-RAW":
            t = float(msg.week) * SECONDS_PER_WEEK + msg.iTOW * 1e-3
            t_last = t
            epochs.append((t, 0))
            _add_raw(msg, t, obs)
        elif ident == "RXM-SFRBX":
            nav_msgs.append(("sfrbx", msg, t_last))
        elif ident == "RXM-SFRB":
            nav_msgs.append(("sfrb", msg, t_last))
        elif ident == "NAV-PVT":
            row = _pvt_row(msg, t_last)
            if row is not None:
                pvt.append(row)
                t_last = t_last if t_last is not None else row["t_gps_s"]
        elif ident == "NAV-PVAT":
            row = _pvat_row(msg)
            if row is not None:
                pvat.append(row)
                t_last = t_last if t_last is not None else row["t_gps_s"]
        elif ident == "NAV-ATT":
            att.append((msg.iTOW * 1e-3, float(msg.roll), float(msg.pitch), float(msg.heading),
                        float(msg.accRoll), float(msg.accPitch), float(msg.accHeading), t_last))
        elif ident in ("ESF-MEAS", "ESF-RAW"):
            _count_esf(msg, esf_types)
            if ident == "ESF-MEAS":
                esf_meas.append(_esf_meas_values(msg))

    nav = NavDecoder()
    t_first = epochs[0][0] if epochs else (pvt[0]["t_gps_s"] if pvt else None)
    for kind, msg, t_msg in nav_msgs:
        t_rx = t_msg if t_msg is not None else t_first
        if t_rx is None:
            skipped["no time reference"] += 1
            continue
        if kind == "sfrbx":
            _add_sfrbx(msg, t_rx, nav, skipped)
        else:
            _add_sfrb(msg, t_rx, nav, skipped)

    gnss_obs, gnss_epochs = obs_tables(obs, epochs)
    eph = nav.ephemeris()
    extra: dict[str, Any] = {
        "format": "ubx",
        "message_counts": dict(counts),
        "nav_decoded": dict(nav.counts),
        "sfrbx_skipped": dict(skipped),
        "warnings": warnings,
        "clock_reset_t_gps_s": [t for t, r in epochs if r],
    }
    if leap_s is not None:
        extra["leap_seconds"] = leap_s
    if nav.utc:
        extra["gps_utc"] = dict(nav.utc)
    receiver_pvt = RECEIVER_PVT.make(
        {k: [r[k] for r in pvt] for k in pvt[0]}) if pvt else None
    reference, ref_src = _reference(pvat, att, epochs, pvt)
    imu = _esf_imu(path, esf_meas, warnings)
    if imu is not None and (gnss_obs is not None or receiver_pvt is not None
                            or reference is not None):
        # GPS-timed channels beside an IMU on its own clock: combining them would be wrong
        warnings.append(f"{path}: the ESF-MEAS IMU is left out: its sensor time tags cannot "
                        "be matched to the GPS time of the other messages in this file")
        imu = None
    if imu is not None:
        extra["time_base"] = "sensor"
    extra["contents"] = _contents(counts, gnss_obs is not None, len(eph) > 0, receiver_pvt,
                                  ref_src, esf_types, imu is not None)
    return FlightLog(
        imu=imu,
        reference=reference,
        gnss_obs=gnss_obs,
        gnss_epochs=gnss_epochs,
        ephemeris=eph if len(eph) else None,
        iono=dict(nav.iono),
        receiver_pvt=receiver_pvt,
        meta=Metadata(receiver="u-blox", sources=(str(path),), extra=extra),
    )


def _add_rawx(msg: Any, t: float, obs: dict[str, list[Any]]) -> None:
    for i in range(1, int(msg.numMeas) + 1):
        g = getattr
        s = f"_{i:02d}"
        gnss, sv, sig = g(msg, "gnssId" + s), g(msg, "svId" + s), g(msg, "sigId" + s)
        sat = sat_id(gnss, sv)
        code = SIGNALS.get((gnss, sig))
        if sat is None or code is None:
            continue
        freq = code[1]
        if gnss == 6:
            freq = carrier_hz("R", code[0], int(g(msg, "freqId" + s)) - 7)
        pr_ok, cp_ok = g(msg, "prValid" + s), g(msg, "cpValid" + s)
        obs["t_gps_s"].append(t)
        obs["sat"].append(sat)
        obs["signal"].append(code[0])
        obs["pr_m"].append(g(msg, "prMes" + s) if pr_ok else np.nan)
        obs["cp_cyc"].append(g(msg, "cpMes" + s) if cp_ok else np.nan)
        obs["dop_hz"].append(g(msg, "doMes" + s))
        obs["cn0_dbhz"].append(float(g(msg, "cno" + s)))
        obs["freq_hz"].append(freq)
        obs["locktime_ms"].append(float(g(msg, "locktime" + s)))
        obs["half_valid"].append(bool(g(msg, "halfCyc" + s)))
        obs["sub_half"].append(bool(g(msg, "subHalfCyc" + s)))
        obs["pr_std_m"].append(0.01 * 2.0 ** g(msg, "prStd" + s))
        obs["cp_std_cyc"].append(0.004 * g(msg, "cpStd" + s))
        obs["dop_std_hz"].append(0.002 * 2.0 ** g(msg, "doStd" + s))
        obs["lli_rcv"].append(0)
        obs["legacy"].append(False)


def _add_raw(msg: Any, t: float, obs: dict[str, list[Any]]) -> None:
    for i in range(1, int(msg.numSV) + 1):
        s = f"_{i:02d}"
        sv = int(getattr(msg, "sv" + s))
        sat = sat_id(1, sv) if sv >= 120 else sat_id(0, sv)
        if sat is None:
            continue
        qi = int(getattr(msg, "mesQI" + s))
        obs["t_gps_s"].append(t)
        obs["sat"].append(sat)
        obs["signal"].append("1C")
        obs["pr_m"].append(getattr(msg, "prMes" + s) if qi >= 4 else np.nan)
        obs["cp_cyc"].append(getattr(msg, "cpMes" + s) if qi >= 5 else np.nan)
        obs["dop_hz"].append(getattr(msg, "doMes" + s) if qi >= 4 else np.nan)
        obs["cn0_dbhz"].append(float(getattr(msg, "cno" + s)))
        obs["freq_hz"].append(_L1_HZ)
        obs["locktime_ms"].append(np.nan)
        obs["half_valid"].append(True)
        obs["sub_half"].append(False)
        obs["pr_std_m"].append(np.nan)
        obs["cp_std_cyc"].append(np.nan)
        obs["dop_std_hz"].append(np.nan)
        obs["lli_rcv"].append(int(getattr(msg, "lli" + s)) & 3)
        obs["legacy"].append(True)


OBS_KEYS = ("t_gps_s", "sat", "signal", "pr_m", "cp_cyc", "dop_hz", "cn0_dbhz", "freq_hz",
            "locktime_ms", "half_valid", "sub_half", "pr_std_m", "cp_std_cyc", "dop_std_hz",
            "lli_rcv", "legacy")
"""The columns :func:`obs_tables` takes: the :data:`~mavpost.log.GNSS_OBS` ones plus the
RAWX lock time (ms), the half-cycle flags (``half_valid`` = halfCyc, ``sub_half`` =
subHalfCyc), the receiver's σ (m, cycles, Hz), a receiver LLI (``lli_rcv``) and
``legacy`` (True: RXM-RAW style, ``lli_rcv`` is used as is)."""


def obs_tables(obs: Mapping[str, Any], epochs: list[tuple[float, int]]
               ) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    """``(gnss_obs, gnss_epochs)`` from u-blox raw measurements, one entry per
    measurement in ``obs`` (keys :data:`OBS_KEYS`, equal lengths) and ``epochs`` as
    ``(t_gps_s, clock reset 0/1)``: LLI from the lock time (module docstring), the
    receiver's σ kept as extra columns.  Used for UBX files and for the u-blox raw data
    that autopilots log in their own formats."""
    if not epochs:
        return None, None
    df = pd.DataFrame(obs)
    df["lli"] = _lli_from_lock(df)
    out = GNSS_OBS.make({
        **{c: df[c].to_numpy() for c in GNSS_OBS.names if c in df.columns and c != "ssi"},
        "pr_std_m": df["pr_std_m"].to_numpy(),
        "cp_std_cyc": df["cp_std_cyc"].to_numpy(),
        "dop_std_hz": df["dop_std_hz"].to_numpy(),
        "locktime_ms": df["locktime_ms"].to_numpy(),
    })
    t_ep = np.array([t for t, _ in epochs])
    n_sat = out.groupby("t_gps_s")["sat"].nunique()
    ep = EPOCHS.make({
        "t_gps_s": t_ep,
        "flag": np.zeros(len(t_ep), dtype=np.uint8),
        "n_sat": n_sat.reindex(t_ep).fillna(0).to_numpy().astype(np.int32),
        "clk_reset": np.array([r for _, r in epochs], dtype=np.uint8),
    })
    return out, ep


def _lli_from_lock(df: pd.DataFrame) -> np.ndarray:
    """LLI bits from the RAWX lock-time counter and half-cycle flags (module docstring)."""
    lli = df["lli_rcv"].to_numpy().astype(np.uint8)
    has_cp = df["cp_cyc"].notna().to_numpy() & ~df["legacy"].to_numpy()
    sub = df.loc[has_cp, ["t_gps_s", "sat", "signal", "locktime_ms", "sub_half"]]
    if len(sub):
        sub = sub.sort_values(["sat", "signal", "t_gps_s"], kind="stable")
        grp = sub.groupby(["sat", "signal"], sort=False)
        prev_t = grp["t_gps_s"].shift(1).to_numpy()
        prev_lock = grp["locktime_ms"].shift(1).to_numpy()
        prev_sub = grp["sub_half"].shift(1).to_numpy()
        t = sub["t_gps_s"].to_numpy()
        lock = sub["locktime_ms"].to_numpy()
        has_prev = ~np.isnan(prev_t)
        dt_ms = np.where(has_prev, (t - np.nan_to_num(prev_t)) * 1e3, 0.0)
        # 10 ms allows for the rounding of rcvTow against the millisecond counter
        restarted = (lock < np.nan_to_num(prev_lock)) | (lock + 10.0 < dt_ms)
        half_jump = prev_sub.astype(object) != sub["sub_half"].to_numpy().astype(object)
        slip = has_prev & (restarted | half_jump)
        lli[sub.index.to_numpy()[slip]] |= LLI_LOSS_OF_LOCK
    half = has_cp & ~df["half_valid"].to_numpy()
    lli[half] |= LLI_HALF_CYCLE
    return lli


def _pvt_row(msg: Any, t_last: float | None) -> dict[str, Any] | None:
    tow = msg.iTOW * 1e-3
    if msg.validDate and msg.validTime:
        t_utc = gps_seconds(int(msg.year), int(msg.month), int(msg.day), int(msg.hour),
                            int(msg.min), float(msg.second))
        t_ref = t_utc + float(leap_seconds_at_utc(t_utc))
    elif t_last is not None:
        t_ref = t_last
    else:
        return None
    return {
        "t_gps_s": nearest_time(tow, t_ref),
        "lat_rad": np.radians(float(msg.lat)),
        "lon_rad": np.radians(float(msg.lon)),
        "h_m": msg.height * 1e-3,
        "vn_mps": msg.velN * 1e-3,
        "ve_mps": msg.velE * 1e-3,
        "vd_mps": msg.velD * 1e-3,
        "fix": int(msg.fixType),
        "n_sat": int(msg.numSV),
        "h_acc_m": msg.hAcc * 1e-3,
        "v_acc_m": msg.vAcc * 1e-3,
        "vel_acc_mps": msg.sAcc * 1e-3,
        "carr_soln": int(msg.carrSoln),
        "gnss_fix_ok": int(msg.gnssFixOk),
    }


def _dwords(msg: Any, n: int, conv: Callable[[Any], int] = int) -> list[int]:
    return [conv(getattr(msg, f"dwrd_{i:02d}")) for i in range(1, n + 1)]


def _add_sfrbx(msg: Any, t_rx: float, nav: NavDecoder, skipped: Counter[str]) -> None:
    gnss, sig, n = int(msg.gnssId), int(msg.sigId), int(msg.numWords)
    sat = sat_id(gnss, int(msg.svId))
    if sat is not None and gnss in (0, 5) and sig == 0 and n == 10:
        w = _dwords(msg, 10)
        # u-blox puts D29*, D30* of the preceding word in bits 31..30 of each dword;
        # fall back to the received chain when that does not check.
        sf = lnav_subframe_from_words30(w, [x >> 30 for x in w])
        if sf is None:
            sf = lnav_subframe_from_words30(w, [0] + [x & 3 for x in w[:-1]])
        if sf is None:
            skipped["lnav parity"] += 1
            return
        nav.add_lnav(sat, sf, t_rx)
    elif sat is not None and gnss == 2 and sig in (1, 5) and n == 8:
        w = _dwords(msg, 8)
        even = ((w[0] << 96) | (w[1] << 64) | (w[2] << 32) | w[3]) >> 8
        odd = ((w[4] << 96) | (w[5] << 64) | (w[6] << 32) | w[7]) >> 8
        word = inav_word_from_page(even, odd)
        if word is None:
            skipped["inav crc/alert/page"] += 1
            return
        nav.add_inav(sat, word, t_rx, data_source=1)
    else:
        skipped[f"gnss{gnss}_sig{sig}"] += 1


def _add_sfrb(msg: Any, t_rx: float, nav: NavDecoder, skipped: Counter[str]) -> None:
    sv = int(msg.svid)
    if not 1 <= sv <= 32:
        skipped["sfrb non-GPS"] += 1
        return
    w = _dwords(msg, 10, lambda b: int.from_bytes(b, "little"))
    sf = lnav_subframe_from_data24(w)
    if sf is None:
        skipped["sfrb preamble"] += 1
        return
    nav.add_lnav(f"G{sv:02d}", sf, t_rx)


# --- sensor fusion and attitude (F9R/M8L/ADR receivers) ------------------------------------

ESF_TYPES = {5: "gyro z", 12: "gyro temperature", 13: "gyro y", 14: "gyro x",
             16: "accelerometer x", 17: "accelerometer y", 18: "accelerometer z",
             6: "front-left wheel ticks", 7: "front-right wheel ticks",
             8: "rear-left wheel ticks", 9: "rear-right wheel ticks", 10: "single tick",
             11: "speed"}
"""u-blox ESF data types (interface descriptions, ESF-MEAS / ESF-RAW)."""
_IMU_TYPES = frozenset({5, 13, 14, 16, 17, 18})


def _count_esf(msg: Any, counter: Counter[int]) -> None:
    i = 1
    while hasattr(msg, f"dataType_{i:02d}"):
        counter[int(getattr(msg, f"dataType_{i:02d}"))] += 1
        i += 1


_ESF_SCALE = {14: math.radians(2.0 ** -12), 13: math.radians(2.0 ** -12),
              5: math.radians(2.0 ** -12), 16: 2.0 ** -10, 17: 2.0 ** -10, 18: 2.0 ** -10,
              12: 1e-2}
"""ESF data type → SI factor of its signed 24-bit field (gyro 2⁻¹² °/s → rad/s,
accelerometer 2⁻¹⁰ m/s², temperature 0.01 °C)."""
_ESF_GYRO, _ESF_ACC = (14, 13, 5), (16, 17, 18)


def _esf_meas_values(msg: Any) -> tuple[float, dict[int, float]]:
    """(time tag s, {data type: SI value}) of one ESF-MEAS message (IMU types only)."""
    out: dict[int, float] = {}
    for i in range(1, int(msg.numMeas) + 1):
        kind = int(getattr(msg, f"dataType_{i:02d}"))
        if kind in _ESF_SCALE:
            raw = int(getattr(msg, f"dataField_{i:02d}")) & 0xFFFFFF
            out[kind] = (raw - (1 << 24) if raw & 0x800000 else raw) * _ESF_SCALE[kind]
    return float(msg.timeTag) * 1e-3, out


def _esf_imu(path: Path, meas: list[tuple[float, dict[int, float]]],
             warnings: list[str]) -> pd.DataFrame | None:
    """The IMU table of ESF-MEAS gyro and accelerometer messages (module docstring)."""
    gyro = sorted((t, v) for t, v in meas if all(k in v for k in _ESF_GYRO))
    acc = sorted((t, v) for t, v in meas if all(k in v for k in _ESF_ACC))
    if len(gyro) < 2 or len(acc) < 2:
        return None
    tg = np.array([t for t, _ in gyro])
    # the longest run of sensor time tags without a gap over 1 s (a restart starts anew)
    cuts = np.flatnonzero(np.diff(tg) > 1.0) + 1
    runs = np.split(np.arange(tg.size), cuts)
    best = max(runs, key=len)
    if len(runs) > 1:
        warnings.append(f"{path}: the ESF-MEAS sensor time tags restart or jump "
                        f"{len(runs) - 1} time(s); the longest run ({best.size} gyro "
                        "messages) is read as the IMU")
    dt = float(np.median(np.diff(tg[best]))) if best.size > 1 else 0.0
    acc = [(t, v) for t, v in acc if tg[best[0]] - 1.0 <= t <= tg[best[-1]] + 1.0]
    if len(acc) < 2:
        return None
    ta = np.array([t for t, _ in acc])
    keep = best[(tg[best] >= ta[0] - dt / 2) & (tg[best] <= ta[-1] + dt / 2)]
    if keep.size < 2:
        return None
    t = tg[keep]
    cols: dict[str, Any] = {"t_gps_s": t}
    for name, kind in zip(IMU_GYRO, _ESF_GYRO, strict=True):
        cols[name] = np.array([gyro[i][1][kind] for i in keep])
    for name, kind in zip(IMU_ACC, _ESF_ACC, strict=True):
        cols[name] = np.interp(t, ta, [v[kind] for _, v in acc])
    cols["temp_degc"] = np.array([gyro[i][1].get(12, np.nan) for i in keep])
    warnings.append(f"{path}: the ESF-MEAS IMU is on the sensor's own time tag (seconds), "
                    "not GPS time (the file gives no link between them), and in the "
                    "receiver's sensor axes as logged: give the IMU mounting for a "
                    "body frame")
    return IMU.make(cols)


def _pvat_row(msg: Any) -> dict[str, Any] | None:
    """A reference row of UBX-NAV-PVAT (the fused position, velocity and attitude)."""
    if not (msg.validDate and msg.validTime):
        return None
    t_utc = gps_seconds(int(msg.year), int(msg.month), int(msg.day), int(msg.hour),
                        int(msg.min), float(msg.sec))
    t_ref = t_utc + float(leap_seconds_at_utc(t_utc))
    return {
        "t_gps_s": nearest_time(msg.iTOW * 1e-3, t_ref),
        "lat_rad": np.radians(float(msg.lat)), "lon_rad": np.radians(float(msg.lon)),
        "h_m": msg.height * 1e-3,
        "vn_mps": msg.velN * 1e-3, "ve_mps": msg.velE * 1e-3, "vd_mps": msg.velD * 1e-3,
        "roll_rad": np.radians(float(msg.vehRoll)) if msg.vehRollValid else np.nan,
        "pitch_rad": np.radians(float(msg.vehPitch)) if msg.vehPitchValid else np.nan,
        "yaw_rad": float(angle_wrap(np.radians(float(msg.vehHeading))))
        if msg.vehHeadingValid else np.nan,
        "roll_sigma_rad": np.radians(float(msg.accRoll)),
        "pitch_sigma_rad": np.radians(float(msg.accPitch)),
        "yaw_sigma_rad": np.radians(float(msg.accHeading)),
    }


def _reference(pvat: list[dict[str, Any]], att: list[Any], epochs: list[tuple[float, int]],
               pvt: list[dict[str, Any]]) -> tuple[NavSolution | None, str]:
    """The receiver's fused solution (NAV-PVAT), else its attitude (NAV-ATT, GPS week from
    the nearest full time before it), as a reference."""
    if pvat:
        tab = NAV_SOLUTION.make({k: [r[k] for r in pvat] for k in pvat[0]})
        return NavSolution(tab, "ublox_fusion", {"source": "UBX-NAV-PVAT",
                                                 "point": "receiver"}), "NAV-PVAT"
    t_any = (epochs[0][0] if epochs else pvt[0]["t_gps_s"]) if (epochs or pvt) else None
    rows = []
    for tow, roll, pitch, heading, a_r, a_p, a_h, t_ref in att:
        ref = t_ref if t_ref is not None else t_any
        if ref is None:
            continue
        rows.append((nearest_time(tow, ref), roll, pitch, heading, a_r, a_p, a_h))
    if not rows:
        return None, ""
    a = np.radians(np.asarray(rows, dtype=np.float64)[:, 1:])
    t = np.asarray([r[0] for r in rows])
    nan = np.full(len(rows), np.nan)
    tab = NAV_SOLUTION.make({"t_gps_s": t, "lat_rad": nan, "lon_rad": nan, "h_m": nan,
                             "vn_mps": nan, "ve_mps": nan, "vd_mps": nan,
                             "roll_rad": a[:, 0], "pitch_rad": a[:, 1],
                             "yaw_rad": angle_wrap(a[:, 2]), "roll_sigma_rad": a[:, 3],
                             "pitch_sigma_rad": a[:, 4], "yaw_sigma_rad": a[:, 5]})
    return NavSolution(tab, "ublox_attitude", {"source": "UBX-NAV-ATT",
                                               "point": "receiver"}), "NAV-ATT"


_USES = {"RXM-RAWX": "gnss_obs", "RXM-RAW": "gnss_obs", "RXM-SFRBX": "ephemeris",
         "RXM-SFRB": "ephemeris", "NAV-PVT": "receiver_pvt"}


def _contents(counts: Mapping[str, int], has_obs: bool, has_eph: bool,
              pvt: pd.DataFrame | None, ref_src: str, esf: Mapping[int, int],
              has_imu: bool = False) -> dict[str, Any]:
    """Message types found, what each channel comes from, and why the rest is not used."""
    used: dict[str, str] = {}
    for ident, channel in _USES.items():
        if ident not in counts:
            continue
        if (channel == "gnss_obs" and has_obs) or (channel == "ephemeris" and has_eph) or \
                (channel == "receiver_pvt" and pvt is not None):
            used[channel] = ident if channel not in used else f"{used[channel]} + {ident}"
    if ref_src:
        used["reference"] = ref_src
    if has_imu:
        used["imu"] = "ESF-MEAS"
    why: dict[str, str] = {}
    used_idents = {u for v in used.values() for u in v.split(" + ")}
    for ident in counts:
        if ident in used_idents:
            continue
        if ident in _USES:
            why[ident] = f"nothing usable decoded for {_USES[ident]}"
        elif ident in ("ESF-MEAS", "ESF-RAW"):
            kinds = ", ".join(ESF_TYPES.get(k, f"type {k}") for k in sorted(esf) if k) or "none"
            why[ident] = (f"sensor data ({kinds}): "
                          + ("ESF-RAW is not read as an IMU (ESF-MEAS is)"
                             if ident == "ESF-RAW" else
                             "its sensor time tags cannot be matched to GPS time"
                             if set(esf) >= _IMU_TYPES else
                             "not all three gyro and accelerometer axes are there"))
        elif ident == "NAV-ATT" and ref_src == "NAV-PVAT":
            why[ident] = "the attitude of NAV-PVAT is used"
        elif ident.startswith(("GP", "GN", "GL", "GA", "GB")):
            why[ident] = "NMEA sentence"
        else:
            why[ident] = "not needed for post-processing"
    return {"found": dict(counts), "used": used, "not_used": why}
