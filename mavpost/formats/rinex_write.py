"""RINEX 3.05 writers: observation files from GNSS_OBS, navigation files from EPHEMERIS.

Both write to a temporary name beside the target and rename it when complete
(:func:`mavpost.fileio.atomic_output`), so no half-written file is ever seen.
All times are written in GPS time (TIME OF FIRST OBS "GPS"); broadcast records in
their system's time (BDT for BeiDou, UTC for GLONASS), as RINEX requires.

What the tables do not hold is written as "unknown" the way RINEX says: blank fields,
0.9999E+09 for an unknown transmission time or GLONASS L1/L2 delay.  Reading a written
file gives back the table (observations exactly; broadcast values to the 12 decimal
digits of D19.12).
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost import __version__
from mavpost.errors import DataError
from mavpost.fileio import atomic_output
from mavpost.formats.rinex_common import calendar_from_gps
from mavpost.geo.time import SECONDS_PER_WEEK, calendar, gps_from_bdt, utc_from_gps
from mavpost.log import EPHEMERIS, EPOCHS, GLONASS_EPHEMERIS, GNSS_OBS, FlightLog, Metadata
from mavpost.log import require_columns as _require
from mavpost.signals import SYSTEMS, glonass_channel

_KINDS = "CLDS"
_SYS_ORDER = "GRECJSI"
_TX_UNKNOWN = 0.9999e9


def _hline(content: str, label: str) -> str:
    return f"{content[:60]:<60}{label}\n"


def _creation_line(program: str, run_by: str) -> str:
    now = _dt.datetime.now(_dt.UTC).strftime("%Y%m%d %H%M%S UTC")
    return _hline(f"{program[:20]:<20}{run_by[:20]:<20}{now}", "PGM / RUN BY / DATE")


def _comment_lines(comments: Iterable[str]) -> list[str]:
    out: list[str] = []
    for c in comments:
        for part in str(c).splitlines() or [""]:
            while True:
                out.append(_hline(part[:60], "COMMENT"))
                part = part[60:]
                if not part:
                    break
    return out


# --- observations -------------------------------------------------------------------------


def _epoch_calendar(t_gps_s: np.ndarray) -> list[tuple[int, int, int, int, int, float]]:
    """Calendar fields of GPS times with seconds rounded to 0.1 µs (F11.7), carry-safe.

    The whole seconds and the fraction are split first (``t - floor(t)`` is exact), so a
    time read from ``ss.sssssss`` is written back with the same digits and reads back
    to the same float.
    """
    t = np.asarray(t_gps_s, dtype=np.float64)
    whole = np.floor(t)
    ticks = np.round((t - whole) * 1e7).astype(np.int64)  # 0 .. 1e7
    whole_i = whole.astype(np.int64) + ticks // 10_000_000
    ticks = ticks % 10_000_000
    days = whole_i // 86400
    sod = whole_i - days * 86400
    y, mo, d, _, _, _ = calendar(days.astype(np.float64) * 86400.0)
    h = sod // 3600
    mi = (sod - h * 3600) // 60
    s = (sod - h * 3600 - mi * 60) + ticks / 1e7
    return list(zip(np.atleast_1d(y).tolist(), np.atleast_1d(mo).tolist(),
                    np.atleast_1d(d).tolist(), h.tolist(), mi.tolist(), s.tolist(), strict=True))


def _f143(v: float, what: str) -> str:
    if math.isnan(v):
        return " " * 14
    s = f"{v:14.3f}"
    if len(s) != 14:
        raise DataError(f"{what}: {v} does not fit the RINEX F14.3 field")
    return s


def write_obs(
    path: str | Path,
    data: FlightLog | pd.DataFrame,
    epochs: pd.DataFrame | None = None,
    *,
    meta: Metadata | None = None,
    marker: str | None = None,
    marker_number: str | None = None,
    marker_type: str | None = None,
    observer: str = "",
    agency: str = "",
    receiver: str | None = None,
    receiver_number: str | None = None,
    receiver_version: str | None = None,
    antenna: str | None = None,
    antenna_number: str | None = None,
    approx_r_e_m: Sequence[float] | None = None,
    antenna_delta_hen_m: Sequence[float] | None = None,
    interval_s: float | None = None,
    glonass_slots: Mapping[str, int] | None = None,
    leap_seconds: int | None = None,
    program: str = f"mavpost {__version__}",
    run_by: str = "",
    comments: Sequence[str] = (),
) -> Path:
    """Write a RINEX 3.05 observation file.

    Args:
        path: the file to write (replaced atomically).
        data: a :class:`FlightLog` (its ``gnss_obs``, ``gnss_epochs`` and ``meta`` are
            used) or a :data:`mavpost.log.GNSS_OBS` table.
        epochs: optional :data:`mavpost.log.EPOCHS` table: epoch flags and receiver clock
            offsets (matched to the observation times within 1 µs); epochs without
            observations are written with no satellites.
        meta: metadata giving the defaults of the header fields below (marker,
            receiver, approx position; ``extra["rinex_obs_header"]`` or ``extra``
            keys ``antenna``, ``antenna_delta_hen_m``, ``interval_s``, ``glonass_slots``).
        marker ... antenna_number: header fields (strings as RINEX columns allow).
        approx_r_e_m: APPROX POSITION XYZ, ECEF m (omitted when unknown).
        antenna_delta_hen_m: ANTENNA: DELTA H/E/N, m (default 0, 0, 0).
        interval_s: INTERVAL, s; the median epoch spacing when None.
        glonass_slots: GLONASS frequency channel by satellite; derived from the
            ``freq_hz`` of GLONASS FDMA rows when None.
        leap_seconds: LEAP SECONDS (GPS − UTC at the first epoch); omitted when None.
        program, run_by: PGM / RUN BY / DATE.
        comments: COMMENT lines for the header.
    Returns:
        The path written.
    Raises:
        SchemaError: the table lacks a GNSS_OBS column.
        DataError: a value that does not fit its RINEX field, or duplicate rows.

    Observation types per system: the signals in the order they first appear, each
    with the kinds (C, L, D, S) it has values for.  LLI is written on the phase
    field, SSI on every field of the signal that holds a value.
    """
    if isinstance(data, FlightLog):
        if data.gnss_obs is None:
            raise DataError("write_obs: the log has no GNSS observations")
        obs = data.gnss_obs
        epochs = data.gnss_epochs if epochs is None else epochs
        meta = data.meta if meta is None else meta
    else:
        obs = data
    _require(obs, GNSS_OBS, "write_obs")
    if epochs is not None:
        _require(epochs, EPOCHS, "write_obs epochs")
    m = meta or Metadata()
    hdr = m.extra.get("rinex_obs_header") if m.extra else None
    ex = m.extra or {}

    def pick(value: Any, attr: str, default: Any) -> Any:
        if value is not None:
            return value
        if hdr is not None and getattr(hdr, attr, None) not in (None, ""):
            return getattr(hdr, attr)
        return ex.get(attr, default)

    marker = marker if marker is not None else (m.marker or pick(None, "marker", ""))
    receiver = receiver if receiver is not None else (m.receiver or pick(None, "receiver", ""))
    approx = approx_r_e_m if approx_r_e_m is not None else m.approx_r_e_m
    delta = pick(antenna_delta_hen_m, "antenna_delta_hen_m", (0.0, 0.0, 0.0))

    t = obs["t_gps_s"].to_numpy(dtype=np.float64)
    sat = obs["sat"].to_numpy().astype("U3")
    sig = obs["signal"].to_numpy().astype("U2")
    n = len(t)
    vals = np.stack([obs[c].to_numpy(dtype=np.float64)
                     for c in ("pr_m", "cp_cyc", "dop_hz", "cn0_dbhz")], axis=1)
    lli = obs["lli"].to_numpy().astype(np.int64)
    ssi = (obs["ssi"].to_numpy().astype(np.int64) if "ssi" in obs
           else np.zeros(n, dtype=np.int64))
    freq = obs["freq_hz"].to_numpy(dtype=np.float64)
    if ((lli < 0) | (lli > 9)).any() or ((ssi < 0) | (ssi > 9)).any():
        raise DataError("write_obs: LLI and SSI must be single digits 0..9")

    # Epochs: the observation times, plus those of the epoch table (1 µs tolerance).
    t_all = t
    if epochs is not None and len(epochs):
        t_all = np.concatenate([t, epochs["t_gps_s"].to_numpy(dtype=np.float64)])
    ep_t = np.unique(t_all)
    if len(ep_t) > 1:
        keep = np.concatenate([[True], np.diff(ep_t) > 1e-6])
        ep_t = ep_t[keep]
    ep_of_row = np.clip(np.searchsorted(ep_t, t - 1e-6), 0, max(len(ep_t) - 1, 0))
    flags = np.zeros(len(ep_t), dtype=np.int64)
    clock = np.full(len(ep_t), np.nan)
    if epochs is not None and len(epochs):
        te = epochs["t_gps_s"].to_numpy(dtype=np.float64)
        ie = np.clip(np.searchsorted(ep_t, te - 1e-6), 0, len(ep_t) - 1)
        flags[ie] = epochs["flag"].to_numpy().astype(np.int64)
        if "rcv_clock_s" in epochs:
            clock[ie] = epochs["rcv_clock_s"].to_numpy(dtype=np.float64)
    if ((flags < 0) | (flags > 1)).any():
        raise DataError("write_obs: only epoch flags 0 and 1 can be written with observations")

    # Observation types per system: signals in order of appearance, kinds with values.
    sys_of = np.array([s[:1] for s in sat], dtype="U1") if n else np.empty(0, "U1")
    if n and not np.isin(sys_of, list(SYSTEMS)).all():
        bad = sat[~np.isin(sys_of, list(SYSTEMS))][0]
        raise DataError(f"write_obs: unknown satellite system in {bad!r}")
    types: dict[str, list[str]] = {}
    code_col: dict[tuple[str, str], list[int]] = {}  # (sys, signal) -> column of each kind
    for s in [c for c in _SYS_ORDER if (sys_of == c).any()]:
        rows = sys_of == s
        sigs_s, first = np.unique(sig[rows], return_index=True)
        codes: list[str] = []
        for sg in sigs_s[np.argsort(first)].tolist():
            r = rows & (sig == sg)
            cols = [-1, -1, -1, -1]
            for k, kind in enumerate(_KINDS):
                has = ~np.isnan(vals[r, k])
                if kind == "L":
                    has = has | (lli[r] != 0)
                if has.any():
                    cols[k] = len(codes)
                    codes.append(kind + sg)
            code_col[(s, sg)] = cols
        types[s] = codes

    # One wide row per (epoch, satellite) in order of appearance within the epoch.
    sat_u, sat_idx = np.unique(sat, return_inverse=True)
    key = ep_of_row.astype(np.int64) * max(len(sat_u), 1) + sat_idx
    uk, first_row, inv = np.unique(key, return_index=True, return_inverse=True)
    order = np.lexsort((first_row, ep_of_row[first_row]))  # by epoch, then appearance
    rank = np.empty(len(uk), dtype=np.int64)
    rank[order] = np.arange(len(uk))
    line_of_row = rank[inv]
    line_sat = sat[first_row[order]]
    line_ep = ep_of_row[first_row[order]]
    sig_u, sig_idx = np.unique(sig, return_inverse=True)
    pair = line_of_row * max(len(sig_u), 1) + sig_idx
    pu, pcount = np.unique(pair, return_counts=True)
    if (pcount > 1).any():
        i = int(np.flatnonzero(pair == pu[np.argmax(pcount > 1)])[0])
        raise DataError(f"write_obs: duplicate rows for {sat[i]} {sig[i]} at t={t[i]:.3f}")
    width = max((len(c) for c in types.values()), default=0)
    wide = np.full((len(uk), width), np.nan)
    wlli = np.zeros((len(uk), width), dtype=np.int64)
    wssi = np.zeros((len(uk), width), dtype=np.int64)
    for (s, sg), cols in code_col.items():
        r = np.flatnonzero((sys_of == s) & (sig == sg))
        ln = line_of_row[r]
        for k in range(4):
            c = cols[k]
            if c < 0:
                continue
            wide[ln, c] = vals[r, k]
            present = ~np.isnan(vals[r, k])
            if k == 1:
                wlli[ln, c] = lli[r]
                present = present | (lli[r] != 0)
            wssi[ln, c] = np.where(present, ssi[r], 0)

    slots = dict(glonass_slots) if glonass_slots is not None else dict(
        pick(None, "glonass_slots", {}) or {})
    if glonass_slots is None:
        glo_fdma = (sys_of == "R") & np.isin(np.char.ljust(sig, 1), ["1", "2"])
        for i in np.flatnonzero(glo_fdma).tolist():
            ch = glonass_channel(sig[i][:1], float(freq[i]))
            if ch is not None:
                slots.setdefault(str(sat[i]), ch)

    if interval_s is None:
        iv = pick(None, "interval_s", float("nan"))
        if (iv is None or not np.isfinite(iv)) and len(ep_t) > 1:
            iv = float(np.median(np.diff(ep_t)))
        interval_s = iv

    lines: list[str] = []
    sys_letter = next(iter(types)) if len(types) == 1 else "M"
    lines.append(_hline(f"{3.05:9.2f}{'':11}{'OBSERVATION DATA':<20}{sys_letter:<20}",
                        "RINEX VERSION / TYPE"))
    lines.append(_creation_line(program, run_by))
    lines += _comment_lines(comments)
    lines.append(_hline(str(marker)[:60], "MARKER NAME"))
    mn = pick(marker_number, "marker_number", "")
    if mn:
        lines.append(_hline(str(mn)[:20], "MARKER NUMBER"))
    if marker_type:
        lines.append(_hline(marker_type[:20], "MARKER TYPE"))
    lines.append(_hline(f"{observer[:20]:<20}{agency[:40]:<40}", "OBSERVER / AGENCY"))
    rn = str(pick(receiver_number, "receiver_number", ""))
    rv = str(pick(receiver_version, "receiver_version", ""))
    lines.append(_hline(f"{rn[:20]:<20}{str(receiver)[:20]:<20}{rv[:20]:<20}",
                        "REC # / TYPE / VERS"))
    an = str(pick(antenna_number, "antenna_number", ""))
    at = str(pick(antenna, "antenna", ""))
    lines.append(_hline(f"{an[:20]:<20}{at[:20]:<20}", "ANT # / TYPE"))
    if approx is not None:
        ap = [float(x) for x in approx]
        lines.append(_hline(f"{ap[0]:14.4f}{ap[1]:14.4f}{ap[2]:14.4f}", "APPROX POSITION XYZ"))
    dl = [float(x) for x in delta]
    lines.append(_hline(f"{dl[0]:14.4f}{dl[1]:14.4f}{dl[2]:14.4f}", "ANTENNA: DELTA H/E/N"))
    for s, codes in types.items():
        for j in range(0, max(len(codes), 1), 13):
            chunk = "".join(f" {c}" for c in codes[j:j + 13])
            head = f"{s}  {len(codes):3d}" if j == 0 else " " * 6
            lines.append(_hline(head + chunk, "SYS / # / OBS TYPES"))
    lines.append(_hline("DBHZ", "SIGNAL STRENGTH UNIT"))
    if interval_s is not None and np.isfinite(interval_s):
        lines.append(_hline(f"{interval_s:10.3f}", "INTERVAL"))
    cal = _epoch_calendar(ep_t)
    if cal:
        for cl, lab in ((cal[0], "TIME OF FIRST OBS"), (cal[-1], "TIME OF LAST OBS")):
            lines.append(_hline(f"{cl[0]:6d}{cl[1]:6d}{cl[2]:6d}{cl[3]:6d}{cl[4]:6d}"
                                f"{cl[5]:13.7f}     GPS", lab))
    if leap_seconds is not None:
        lines.append(_hline(f"{int(leap_seconds):6d}", "LEAP SECONDS"))
    for sy, codes in types.items():
        for code in codes:
            if code[0] == "L":
                lines.append(_hline(f"{sy} {code}", "SYS / PHASE SHIFT"))
    if "R" in types:
        items = sorted(slots.items())
        for j in range(0, max(len(items), 1), 8):
            chunk = "".join(f"{sv} {kv:2d} " for sv, kv in items[j:j + 8])
            head = f"{len(items):3d} " if j == 0 else " " * 4
            lines.append(_hline(head + chunk, "GLONASS SLOT / FRQ #"))
        lines.append(_hline("", "GLONASS COD/PHS/BIS"))
    lines.append(_hline("", "END OF HEADER"))

    sys_line = np.array([s[:1] for s in line_sat], dtype="U1") if len(line_sat) else line_sat
    # Format the fields column by column (fast), then join per line.
    texts = np.full((len(uk), width), " " * 16, dtype="U16")
    for c in range(width):
        col = wide[:, c]
        has = ~np.isnan(col) | (wlli[:, c] != 0) | (wssi[:, c] != 0)
        for i in np.flatnonzero(has).tolist():
            lch = str(wlli[i, c]) if wlli[i, c] else " "
            sch = str(wssi[i, c]) if wssi[i, c] else " "
            texts[i, c] = _f143(float(col[i]), f"{line_sat[i]} obs {c + 1}") + lch + sch
    ncodes = {sy: len(c) for sy, c in types.items()}
    sat_lines = ["".join(texts[i, :ncodes[str(sys_line[i])]].tolist()).rstrip()
                 for i in range(len(uk))]
    bounds = np.searchsorted(line_ep, np.arange(len(ep_t) + 1))
    for e, cl in enumerate(cal):
        a, b = int(bounds[e]), int(bounds[e + 1])
        ck = clock[e]
        cks = f"{'':6}{ck:15.12f}" if np.isfinite(ck) else ""
        lines.append(f"> {cl[0]:4d} {cl[1]:02d} {cl[2]:02d} {cl[3]:02d} {cl[4]:02d}"
                     f"{cl[5]:11.7f}  {flags[e]:1d}{b - a:3d}{cks}\n")
        lines.extend(f"{line_sat[i]}{sat_lines[i]}\n" for i in range(a, b))
    p = Path(path)
    with atomic_output(p) as tmp:
        tmp.write_text("".join(lines), encoding="ascii", newline="\n")
    return p


# --- navigation -----------------------------------------------------------------------------


def _d19(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return " " * 19
    s = f"{float(v):19.12E}"
    if len(s) != 19:
        raise DataError(f"write_nav: {v} does not fit the RINEX D19.12 field")
    return s


def _nav_epoch(sat: str, t_cal_s: float) -> str:
    ts = round(t_cal_s)
    if abs(ts - t_cal_s) > 1e-3:
        raise DataError(f"write_nav: {sat} time of clock is not a whole second ({t_cal_s})")
    y, mo, d, h, mi, s = calendar(float(ts))
    return f"{sat} {y:4d} {mo:02d} {d:02d} {h:02d} {mi:02d} {round(s):02d}"


def _lines(first: str, values: Sequence[float]) -> list[str]:
    out = [first + "".join(_d19(v) for v in values[:3])]
    rest = values[3:]
    for j in range(0, len(rest), 4):
        out.append("    " + "".join(_d19(v) for v in rest[j:j + 4]))
    return [ln.rstrip() + "\n" for ln in out]


def _kepler_record(row: Mapping[str, Any]) -> list[str]:
    sat = str(row["sat"])
    sys = sat[0]
    nan = math.nan
    week = int(row["week"])
    toe = float(row["toe_sow"])
    t_tx = float(row.get("t_tx_s", nan))
    if sys == "C":
        t_cal = float(calendar_from_gps(row["t_toc_s"], "BDT"))
        tx = t_tx - float(gps_from_bdt(week, 0.0)) if np.isfinite(t_tx) else _TX_UNKNOWN
    else:
        t_cal = float(row["t_toc_s"])
        full = round((float(row["t_toe_s"]) - toe) / SECONDS_PER_WEEK)
        tx = t_tx - full * SECONDS_PER_WEEK if np.isfinite(t_tx) else _TX_UNKNOWN
    fit = float(row.get("fit_h", nan))
    if sys == "J":
        fit = 0.0 if fit == 2.0 else fit
    iodc = float(row.get("iodc", -1))
    ds = float(row.get("data_source", 0))
    tgd2 = float(row.get("tgd2_s", nan))
    l2_codes = float(row.get("l2_codes", nan))
    l2p_flag = float(row.get("l2p_flag", nan))
    line5_2 = {"E": ds, "G": l2_codes, "J": l2_codes}.get(sys, nan)
    line5_4 = {"G": l2p_flag, "J": l2p_flag}.get(sys, nan)
    line6_4 = {"G": iodc, "J": iodc, "E": tgd2, "C": tgd2}.get(sys, nan)
    line7_2 = {"G": fit, "J": fit, "C": iodc}.get(sys, nan)
    v = [row["af0_s"], row["af1_sps"], row["af2_sps2"],
         row["iode"], row["crs_m"], row["delta_n_rps"], row["m0_rad"],
         row["cuc_rad"], row["ecc"], row["cus_rad"], row["sqrt_a_sqrtm"],
         toe, row["cic_rad"], row["omega0_rad"], row["cis_rad"],
         row["i0_rad"], row["crc_m"], row["omega_rad"], row["omega_dot_rps"],
         row["idot_rps"], line5_2, week, line5_4,
         row["accuracy_m"], row["health"], row["tgd_s"], line6_4,
         tx, line7_2]
    return _lines(_nav_epoch(sat, t_cal), [float(x) for x in v])


def _state_record(row: Mapping[str, Any]) -> list[str]:
    sat = str(row["sat"])
    nan = math.nan
    t_tx = float(row.get("t_tx_s", nan))
    if sat[0] == "R":
        t_cal = float(calendar_from_gps(row["t_toc_s"], "UTC"))
        tk = nan
        if np.isfinite(t_tx):
            week_start = math.floor(t_cal / SECONDS_PER_WEEK) * SECONDS_PER_WEEK
            tk = float(utc_from_gps(t_tx)) - week_start
        last = [row["freq_num"], nan]
        tail = [nan, _TX_UNKNOWN, nan, nan]  # RINEX 3.05 line 4: status, Δτ, URAI, health
    else:
        t_cal = float(row["t_toc_s"])
        week_start = math.floor(t_cal / SECONDS_PER_WEEK) * SECONDS_PER_WEEK
        tk = t_tx - week_start if np.isfinite(t_tx) else nan
        last = [nan, nan]
        tail = []
    v = [row["tau_n_s"], row["gamma_n"], tk,
         row["x_m"] / 1e3, row["vx_mps"] / 1e3, row["ax_mps2"] / 1e3, row["health"],
         row["y_m"] / 1e3, row["vy_mps"] / 1e3, row["ay_mps2"] / 1e3, last[0],
         row["z_m"] / 1e3, row["vz_mps"] / 1e3, row["az_mps2"] / 1e3, last[1], *tail]
    return _lines(_nav_epoch(sat, t_cal), [float(x) for x in v])


_IONO_TYPES = (("gps_alpha", "GPSA"), ("gps_beta", "GPSB"), ("gal_ai", "GAL"),
               ("bds_alpha", "BDSA"), ("bds_beta", "BDSB"), ("qzs_alpha", "QZSA"),
               ("qzs_beta", "QZSB"), ("irn_alpha", "IRNA"), ("irn_beta", "IRNB"))


def write_nav(
    path: str | Path,
    ephemeris: pd.DataFrame | FlightLog | None,
    iono: Mapping[str, Sequence[float]] | None = None,
    *,
    glonass_ephemeris: pd.DataFrame | None = None,
    leap_seconds: int | None = None,
    time_system_corr: Mapping[str, Mapping[str, Any]] | None = None,
    program: str = f"mavpost {__version__}",
    run_by: str = "",
    comments: Sequence[str] = (),
) -> Path:
    """Write a RINEX 3.05 navigation file (mixed when it holds several systems).

    Args:
        path: the file to write (replaced atomically).
        ephemeris: :data:`mavpost.log.EPHEMERIS` rows (GPS, Galileo, BeiDou, QZSS,
            NavIC), or a :class:`FlightLog` whose ephemeris, GLONASS ephemeris, iono and
            ``meta.extra`` (leap seconds, time system corrections) are used.
        iono: broadcast ionosphere coefficients by ``FlightLog.iono`` key, written as
            IONOSPHERIC CORR lines.
        glonass_ephemeris: :data:`mavpost.log.GLONASS_EPHEMERIS` rows (GLONASS and SBAS);
            an optional ``t_tx_s`` column gives the message frame / transmission time.
        leap_seconds: LEAP SECONDS (GPS − UTC).
        time_system_corr: TIME SYSTEM CORR by type (``"GPUT"`` ...), each with ``a0_s``,
            ``a1_sps``, ``t_ref_s``, ``week`` and optional ``source``, ``utc_id``.
        program, run_by, comments: header text.
    Returns:
        The path written.  Records are written in table order.
    """
    eph: pd.DataFrame | None
    if isinstance(ephemeris, FlightLog):
        log = ephemeris
        eph = log.ephemeris
        glonass_ephemeris = log.glonass_ephemeris if glonass_ephemeris is None else (
            glonass_ephemeris)
        iono = log.iono if iono is None else iono
        ex = log.meta.extra or {}
        leap_seconds = ex.get("leap_seconds") if leap_seconds is None else leap_seconds
        time_system_corr = (ex.get("time_system_corr") if time_system_corr is None
                            else time_system_corr)
    else:
        eph = ephemeris
    if eph is not None:
        _require(eph, EPHEMERIS, "write_nav")
    if glonass_ephemeris is not None:
        _require(glonass_ephemeris, GLONASS_EPHEMERIS, "write_nav glonass")
    systems: set[str] = set()
    recs: list[str] = []
    for table, fn in ((eph, _kepler_record), (glonass_ephemeris, _state_record)):
        if table is None:
            continue
        for rec in table.to_dict("records"):
            row = {str(k): v for k, v in rec.items()}
            sat = str(row["sat"])
            if not (len(sat) == 3 and sat[0] in SYSTEMS and sat[1:].isdigit()):
                raise DataError(f"write_nav: bad satellite id {sat!r}")
            if fn is _kepler_record and sat[0] not in "GEJCI":
                raise DataError(f"write_nav: {sat} is not a Keplerian (GPS/GAL/BDS/QZSS/NavIC) "
                                "record; GLONASS and SBAS go in glonass_ephemeris")
            systems.add(sat[0])
            recs.extend(fn(row))
    names = {"G": "G: GPS", "R": "R: GLONASS", "E": "E: GALILEO", "C": "C: BEIDOU",
             "J": "J: QZSS", "S": "S: SBAS", "I": "I: IRNSS"}
    sys_field = names[next(iter(systems))] if len(systems) == 1 else "M: MIXED"
    lines = [_hline(f"{3.05:9.2f}{'':11}{'N: GNSS NAV DATA':<20}{sys_field:<20}",
                    "RINEX VERSION / TYPE"), _creation_line(program, run_by)]
    lines += _comment_lines(comments)
    for key, kind in _IONO_TYPES:
        if iono and key in iono:
            v = [float(x) for x in iono[key]][:4]
            v += [0.0] * (4 - len(v))
            lines.append(_hline(f"{kind:<4} " + "".join(f"{x:12.4E}" for x in v),
                                "IONOSPHERIC CORR"))
    for kind, c in (time_system_corr or {}).items():
        utc = c.get("utc_id")
        utc_s = f"{int(utc):2d}" if utc is not None and int(utc) >= 0 else "  "
        lines.append(_hline(f"{kind:<4} {float(c['a0_s']):17.10E}{float(c['a1_sps']):16.9E} "
                            f"{int(c['t_ref_s']):6d} {int(c['week']):4d} "
                            f"{str(c.get('source', ''))[:5]:<5} {utc_s}", "TIME SYSTEM CORR"))
    if leap_seconds is not None:
        lines.append(_hline(f"{int(leap_seconds):6d}", "LEAP SECONDS"))
    lines.append(_hline("", "END OF HEADER"))
    p = Path(path)
    with atomic_output(p) as tmp:
        tmp.write_text("".join(lines + recs), encoding="ascii", newline="\n")
    return p
