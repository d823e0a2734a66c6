"""What a log holds, at a glance: the library side of ``mavpost inspect``.

:func:`summarise` turns a :class:`~mavpost.log.FlightLog` (and any solutions and header
facts that came with it) into a plain, JSON-serialisable dict; :func:`format_summary`
renders that dict for people.  Both are pure.

For every time-tagged channel: rows, first and last time (``t_gps_s`` and ISO strings on
the GPS and the UTC scale), duration, nominal interval (the median of the positive
intervals) and rate, and gaps (intervals longer than :data:`GAP_FACTOR` × nominal:
count, longest, total missing time and the first :data:`MAX_GAPS_LISTED`).  GNSS
observations add epochs, systems, satellites, signals and the RINEX 3 observation types
present (``C`` pseudorange, ``L`` phase, ``D`` Doppler, ``S`` C/N0 + band + attribute, as
counted: a type is listed when at least one value is not NaN) and the mean number of
satellites per epoch; ephemerides their records per system.  Solutions (and a reference)
add their position outages: runs of rows without a position (count, rows, longest and
where, the first :data:`MAX_GAPS_LISTED`), which the time gaps of the rows do not show.

:func:`find_inputs` and :func:`summarise_input` are the library side of ``inspect`` on
many paths: folders searched (recursively by default), files no reader claims skipped,
files that cannot be read reported with the reason instead of stopping the others.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import FormatError, MavpostError
from mavpost.fileio import jsonable, sidecar_path
from mavpost.geo.frames import lla_from_ecef
from mavpost.geo.time import datetime_from_gps
from mavpost.log import NAV_SOLUTION, FlightLog, LaserScans, NavSolution

GAP_FACTOR = 1.5
"""An interval longer than this many nominal intervals is a gap."""
MAX_GAPS_LISTED = 5
_OBS_KINDS = (("C", "pr_m"), ("L", "cp_cyc"), ("D", "dop_hz"), ("S", "cn0_dbhz"))


def _iso(t_gps_s: float, scale: str) -> str:
    d = datetime_from_gps(t_gps_s, scale)
    return d.isoformat(timespec="milliseconds") + ("Z" if scale == "utc" else "")


def time_stats(t_gps_s: Any) -> dict[str, Any]:
    """Span, rate and gaps of time tags ``t_gps_s`` (s, any order; NaN ignored)."""
    t = np.sort(np.asarray(t_gps_s, dtype=np.float64))
    t = t[np.isfinite(t)]
    out: dict[str, Any] = {"rows": int(t.size)}
    if t.size == 0:
        return out
    t0, t1 = float(t[0]), float(t[-1])
    out.update({
        "start_gps_s": t0, "end_gps_s": t1,
        "start_gpst": _iso(t0, "gps"), "end_gpst": _iso(t1, "gps"),
        "start_utc": _iso(t0, "utc"), "end_utc": _iso(t1, "utc"),
        "duration_s": t1 - t0,
    })
    dt = np.diff(t)
    pos = dt[dt > 0]
    if pos.size == 0:
        return out
    nominal = float(np.median(pos))
    out["interval_s"] = nominal
    out["rate_hz"] = 1.0 / nominal
    idx = np.flatnonzero(dt > GAP_FACTOR * nominal)
    gaps: dict[str, Any] = {"count": int(idx.size)}
    if idx.size:
        gaps["longest_s"] = float(dt[idx].max())
        gaps["missing_s"] = float(np.sum(dt[idx] - nominal))
        gaps["first"] = [
            {"after_gps_s": float(t[i]), "after_utc": _iso(float(t[i]), "utc"),
             "length_s": float(dt[i])}
            for i in idx[:MAX_GAPS_LISTED]
        ]
    out["gaps"] = gaps
    return out


def _sat_sort_key(sat: str) -> tuple[str, int, str]:
    digits = sat[1:]
    return (sat[:1], int(digits) if digits.isdigit() else 0, sat)


def _gnss_obs(obs: pd.DataFrame) -> dict[str, Any]:
    t = obs["t_gps_s"].to_numpy(np.float64)
    epochs = np.unique(t)
    out = time_stats(epochs)
    out["epochs"] = out.pop("rows")
    out["rows"] = len(obs)
    sats = obs["sat"].astype(str).to_numpy()
    sig = obs["signal"].astype(str).to_numpy()
    system = np.array([s[:1] for s in sats]) if len(sats) else np.array([], dtype=str)
    systems = sorted(set(system.tolist()), key="GRECJIS".find)
    out["systems"] = systems
    out["satellites"] = {}
    out["signals"] = {}
    out["obs_types"] = {}
    present = [(letter, np.isfinite(obs[col].to_numpy(np.float64)))
               for letter, col in _OBS_KINDS if col in obs.columns]
    for s in systems:
        m = system == s
        ids = sorted(set(sats[m].tolist()), key=_sat_sort_key)
        out["satellites"][s] = {"count": len(ids), "ids": ids}
        signals = sorted(set(sig[m].tolist()))
        out["signals"][s] = signals
        types = []
        for code in signals:
            rows = m & (sig == code)
            types += [letter + code for letter, finite in present if finite[rows].any()]
        out["obs_types"][s] = types
    if len(epochs):
        per_epoch = pd.DataFrame({"t": t, "sat": sats}).drop_duplicates()
        out["mean_satellites_per_epoch"] = len(per_epoch) / len(epochs)
        out["max_satellites_per_epoch"] = int(per_epoch.groupby("t").size().max())
    if "lli" in obs.columns:
        out["loss_of_lock_flags"] = int((obs["lli"].to_numpy().astype(np.int64) & 1).sum())
    return out


def _ephemeris(eph: pd.DataFrame) -> dict[str, Any]:
    out: dict[str, Any] = {"records": len(eph)}
    if "t_toc_s" in eph.columns and len(eph):
        toc = eph["t_toc_s"].to_numpy(np.float64)
        out["first_toc_gpst"] = _iso(float(np.nanmin(toc)), "gps")
        out["last_toc_gpst"] = _iso(float(np.nanmax(toc)), "gps")
    per: dict[str, Any] = {}
    sats = eph["sat"].astype(str)
    for s, grp in sats.groupby(sats.str[:1]):
        per[str(s)] = {"records": len(grp), "satellites": int(grp.nunique())}
    out["per_system"] = dict(sorted(per.items(), key=lambda kv: "GRECJIS".find(kv[0])))
    return out


def _imu(imu: pd.DataFrame) -> dict[str, Any]:
    out = time_stats(imu["t_gps_s"])
    out["columns"] = [str(c) for c in imu.columns]
    if "sat_flags" in imu.columns:
        out["saturated_samples"] = int((imu["sat_flags"].to_numpy() != 0).sum())
    if "temp_degc" in imu.columns:
        temp = imu["temp_degc"].to_numpy(np.float64)
        if np.isfinite(temp).any():
            out["temp_degc"] = {"min": float(np.nanmin(temp)), "max": float(np.nanmax(temp))}
    return out


def _laser(laser: LaserScans) -> dict[str, Any]:
    out = time_stats(laser.t_gps_s)
    ang = np.degrees(np.asarray(laser.angles_rad, dtype=np.float64))
    out["beams"] = int(ang.size)
    if ang.size:
        out["angles_deg"] = [float(ang.min()), float(ang.max())]
    out["max_range_m"] = jsonable(laser.max_range_m)
    r = np.asarray(laser.ranges_m, dtype=np.float64)
    out["no_return_fraction"] = float(np.isnan(r).mean()) if r.size else None
    out["poses"] = laser.poses is not None
    return out


def position_outages(t_gps_s: Any, has_position: Any) -> dict[str, Any]:
    """Runs of rows without a position.

    Args:
        t_gps_s: (N,) row times, s (any order).
        has_position: (N,) True where the row has a position.
    Returns:
        ``{"count", "rows", "longest_s", "longest_start_gps_s", "longest_start_utc",
        "first": [{"start_gps_s", "start_utc", "rows", "length_s"}, ...]}``; an outage's
        length is the time from the last position before it to the first after it, less
        one nominal interval (= rows × interval for regular rows); at either end of the
        solution, its rows' span plus one interval.
    """
    t = np.asarray(t_gps_s, dtype=np.float64)
    ok = np.asarray(has_position, dtype=bool)
    order = np.argsort(t, kind="stable")
    t, ok = t[order], ok[order]
    dt = np.diff(t)
    nominal = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
    edges = np.diff(np.concatenate(([0], (~ok).astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    runs: list[dict[str, Any]] = []
    for i0, i1 in zip(starts.tolist(), ends.tolist(), strict=True):
        if i0 > 0 and i1 < len(t) - 1:
            length = float(t[i1 + 1] - t[i0 - 1]) - nominal
        else:
            length = float(t[i1] - t[i0]) + nominal
        runs.append({"start_gps_s": float(t[i0]), "start_utc": _iso(float(t[i0]), "utc"),
                     "rows": i1 - i0 + 1, "length_s": length})
    out: dict[str, Any] = {"count": len(runs), "rows": int((~ok).sum())}
    if runs:
        longest = max(runs, key=lambda r: r["length_s"])
        out.update({"longest_s": longest["length_s"],
                    "longest_start_gps_s": longest["start_gps_s"],
                    "longest_start_utc": longest["start_utc"],
                    "first": runs[:MAX_GAPS_LISTED]})
    return out


def _solution(sol: NavSolution) -> dict[str, Any]:
    out = time_stats(sol.table["t_gps_s"])
    out["name"] = sol.name
    tab = sol.table
    has = np.isfinite(tab[["lat_rad", "lon_rad", "h_m"]].to_numpy(np.float64)).all(axis=1)
    out["positions"] = int(has.sum())
    out["position_outages"] = position_outages(tab["t_gps_s"], has)
    out["extra_columns"] = [str(c) for c in sol.table.columns if c not in NAV_SOLUTION.names]
    return out


def _meta(log: FlightLog) -> dict[str, Any]:
    m = log.meta
    out: dict[str, Any] = {"sources": list(m.sources)}
    if m.marker:
        out["marker"] = m.marker
    if m.receiver:
        out["receiver"] = m.receiver
    if m.approx_r_e_m is not None:
        out["approx_r_e_m"] = [float(v) for v in m.approx_r_e_m]
        lat, lon, h = lla_from_ecef(np.asarray(m.approx_r_e_m, dtype=np.float64))
        out["approx_lat_lon_h"] = [math.degrees(float(lat)), math.degrees(float(lon)), float(h)]
    for name in ("lever_arm_ba_b_m", "lever_arm_bl_b_m"):
        v = getattr(m, name)
        if v is not None:
            out[name] = [float(x) for x in v]
    for name in ("C_br", "C_bl"):
        if getattr(m, name) is not None:
            out[name] = [[float(x) for x in row] for row in getattr(m, name)]
    if m.sensor_specs:
        out["sensor_specs"] = jsonable(m.sensor_specs, "sensor_specs")
    if "skipped_files" in m.extra:
        out["skipped_files"] = [str(s) for s in m.extra["skipped_files"]]
    if m.extra.get("warnings"):
        out["warnings"] = [str(w) for w in m.extra["warnings"]]
    if isinstance(m.extra.get("contents"), Mapping):
        out["contents"] = jsonable(m.extra["contents"], "contents", default=str)
    if m.extra.get("time_base") in ("boot", "sensor"):
        out["time_base"] = str(m.extra["time_base"])
    return out


def summarise(log: FlightLog, solutions: Mapping[str, NavSolution] | None = None,
              header: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """A JSON-serialisable summary of ``log``.

    Args:
        log: the log.
        solutions: further solutions that came with it (e.g. from an MCAP file), by key.
        header: header facts as the file states them (e.g. a RINEX observation header),
            copied under ``"header"``.
    Returns:
        ``{"channels": {name: {...}}, "solutions": {key: {...}}, "iono": [...],
        "meta": {...}, "header": {...}}`` (module docstring for the per-channel entries).
    """
    ch: dict[str, Any] = {}
    if log.imu is not None:
        ch["imu"] = _imu(log.imu)
    if log.gnss_obs is not None:
        ch["gnss_obs"] = _gnss_obs(log.gnss_obs)
    if log.gnss_epochs is not None:
        ep = time_stats(log.gnss_epochs["t_gps_s"])
        if "flag" in log.gnss_epochs.columns:
            flags = log.gnss_epochs["flag"].astype(int).value_counts().sort_index()
            ep["flags"] = {str(k): int(v) for k, v in flags.items()}
        ch["gnss_epochs"] = ep
    if log.ephemeris is not None:
        ch["ephemeris"] = _ephemeris(log.ephemeris)
    if log.glonass_ephemeris is not None:
        ch["glonass_ephemeris"] = _ephemeris(log.glonass_ephemeris)
    for name in ("receiver_pvt", "baro", "airspeed", "odometry"):
        df = getattr(log, name)
        if df is not None:
            ch[name] = time_stats(df["t_gps_s"])
    if log.laser is not None:
        ch["laser"] = _laser(log.laser)
    if log.reference is not None:
        ch["reference"] = _solution(log.reference)
    out: dict[str, Any] = {
        "channels": ch,
        "solutions": {str(k): _solution(s) for k, s in (solutions or {}).items()},
        "iono": sorted(log.iono),
        "meta": _meta(log),
    }
    if header is not None:
        out["header"] = jsonable(header, "header", default=str)
    return out


# --- text ------------------------------------------------------------------------------------


def _dur(s: float) -> str:
    if s >= 3600:
        return f"{s / 3600:.2f} h"
    if s >= 60:
        return f"{s / 60:.1f} min"
    return f"{s:.3g} s"


def _interval(s: float) -> str:
    return f"{s:g} s" if s >= 1 else f"{s * 1e3:.4g} ms"


def _span(st: Mapping[str, Any]) -> list[str]:
    if not st.get("start_gpst"):
        return ["no data"]
    lines = [f"{st['start_gpst'].replace('T', ' ')} – {st['end_gpst'].replace('T', ' ')} GPST "
             f"({_dur(st['duration_s'])}); UTC {st['start_utc']} – {st['end_utc']}"]
    if "interval_s" in st:
        g = st.get("gaps", {})
        gap = "no gaps"
        if g.get("count"):
            first = ", ".join(f"{x['length_s']:g} s after {x['after_utc']}" for x in g["first"])
            gap = (f"{g['count']} gap{'s' if g['count'] > 1 else ''} (> {GAP_FACTOR:g}× "
                   f"interval), longest "
                   f"{g['longest_s']:g} s, {g['missing_s']:g} s missing; first: {first}")
        lines.append(f"interval {_interval(st['interval_s'])} ({st['rate_hz']:.4g} Hz), {gap}")
    return lines


def _block(title: str, st: Mapping[str, Any], count: str) -> list[str]:
    head = f"{title}: {count}"
    return [head, *("  " + s for s in _span(st))]


def _outage_lines(st: Mapping[str, Any]) -> list[str]:
    o = st.get("position_outages")
    if o is None or not st.get("rows"):
        return []
    if not o["count"]:
        return ["  positions: every row"]
    first = ", ".join(f"{g['length_s']:g} s from {g['start_utc']}" for g in o["first"])
    return [f"  positions: {st['positions']} of {st['rows']} rows; {o['count']} outage"
            f"{'s' if o['count'] > 1 else ''} ({o['rows']} rows without a position), longest "
            f"{o['longest_s']:g} s from {o['longest_start_utc']}; first: {first}"]


def _types_lines(label: str, types: Mapping[str, Any]) -> list[str]:
    return [f"  {label} {s}: {' '.join(v)}" for s, v in types.items()]


def format_summary(summary: Mapping[str, Any]) -> str:
    """Human-readable text of a :func:`summarise` result (one line per fact)."""
    out: list[str] = []
    ch = summary.get("channels", {})
    if "imu" in ch:
        st = ch["imu"]
        out += _block("imu", st, f"{st['rows']} samples")
        extras = []
        if "saturated_samples" in st:
            extras.append(f"{st['saturated_samples']} saturated")
        if "temp_degc" in st:
            lo, hi = st["temp_degc"]["min"], st["temp_degc"]["max"]
            extras.append(f"temperature {lo:.1f}–{hi:.1f} °C")
        if extras:
            out.append("  " + ", ".join(extras))
    if "gnss_obs" in ch:
        st = ch["gnss_obs"]
        out += _block("gnss_obs", st, f"{st['epochs']} epochs, {st['rows']} observations")
        out.append(f"  systems {' '.join(st['systems'])}; satellites "
                   + ", ".join(f"{s} {v['count']}" for s, v in st["satellites"].items()))
        for s, v in st["satellites"].items():
            out.append(f"    {s}: {' '.join(v['ids'])}")
        if "mean_satellites_per_epoch" in st:
            out.append(f"  satellites per epoch: mean {st['mean_satellites_per_epoch']:.1f}, "
                       f"max {st['max_satellites_per_epoch']}")
        out += _types_lines("obs types (counted)", st["obs_types"])
    if "gnss_epochs" in ch:
        st = ch["gnss_epochs"]
        flags = st.get("flags", {})
        out.append(f"gnss_epochs: {st['rows']} records"
                   + (f", flags {flags}" if set(flags) - {"0"} else ""))
    for name in ("ephemeris", "glonass_ephemeris"):
        if name in ch:
            st = ch[name]
            per = ", ".join(f"{s} {v['records']} ({v['satellites']} sat"
                            f"{'s' if v['satellites'] != 1 else ''})"
                            for s, v in st["per_system"].items())
            span = (f"; toc {st['first_toc_gpst']} – {st['last_toc_gpst']} GPST"
                    if "first_toc_gpst" in st else "")
            out.append(f"{name}: {st['records']} records: {per}{span}")
    for name in ("receiver_pvt", "baro", "airspeed", "odometry"):
        if name in ch:
            out += _block(name, ch[name], f"{ch[name]['rows']} samples")
    if "laser" in ch:
        st = ch["laser"]
        out += _block("laser", st, f"{st['rows']} scans of {st['beams']} beams")
        ang = st.get("angles_deg")
        nr = st.get("no_return_fraction")
        out.append("  " + ", ".join(x for x in (
            f"angles {ang[0]:g}° … {ang[1]:g}°" if ang else "",
            f"max range {st['max_range_m']:g} m" if st.get("max_range_m") is not None else "",
            f"{100 * nr:.1f} % no return" if nr is not None else "",
            "with poses" if st.get("poses") else "") if x))
    if "reference" in ch:
        st = ch["reference"]
        out += _block(f"reference '{st['name']}'", st, f"{st['rows']} rows")
        out += _outage_lines(st)
    for key, st in summary.get("solutions", {}).items():
        out += _block(f"solution {key} ('{st['name']}')", st, f"{st['rows']} rows")
        out += _outage_lines(st)
    if summary.get("iono"):
        out.append(f"iono: {' '.join(summary['iono'])}")
    meta = summary.get("meta", {})
    facts = []
    if meta.get("marker"):
        facts.append(f"marker {meta['marker']}")
    if meta.get("receiver"):
        facts.append(f"receiver {meta['receiver']}")
    if "approx_lat_lon_h" in meta:
        la, lo, h = meta["approx_lat_lon_h"]
        x, y, z = meta["approx_r_e_m"]
        facts.append(f"approx position {x:.4f} {y:.4f} {z:.4f} m ECEF "
                     f"({la:.6f}° {lo:.6f}° {h:.3f} m)")
    for name in ("lever_arm_ba_b_m", "lever_arm_bl_b_m"):
        if name in meta:
            facts.append(f"{name} {' '.join(f'{v:g}' for v in meta[name])}")
    for name in ("C_br", "C_bl"):
        if name in meta:
            facts.append(f"{name} given")
    if facts:
        out.append("meta: " + "; ".join(facts))
    if meta.get("skipped_files"):
        out.append(f"skipped (not a known format): {', '.join(meta['skipped_files'])}")
    if meta.get("time_base"):
        out.append(f"times: seconds of the {meta['time_base']} clock, shown as if GPS time "
                   "from 1980-01-06 (the file holds no GPS time)")
    out += _contents_lines(meta.get("contents"))
    out += [f"warning: {w}" for w in meta.get("warnings", ())]
    if "header" in summary:
        out += _header_lines(summary["header"])
    if not ch and not summary.get("solutions"):
        out.insert(0, "no data channels")
    return "\n".join(out)


def _contents_lines(contents: Mapping[str, Any] | None) -> list[str]:
    """What the reader found in the file and what it uses (``meta.extra["contents"]``)."""
    if not contents:
        return []
    found = contents.get("found") or {}
    out = ["found: " + (", ".join(f"{k} {v}" for k, v in found.items()) or "nothing")]
    used = contents.get("used") or {}
    if used:
        out.append("uses: " + "; ".join(f"{ch} ← {src}" for ch, src in used.items()))
    not_used = contents.get("not_used") or {}
    if isinstance(not_used, Mapping):
        out += [f"not used: {k} ({why})" for k, why in not_used.items()]
    elif not_used:
        out.append("not used: " + ", ".join(str(k) for k in not_used))
    return out


_HEADER_TEXT_SKIP = frozenset({"comments", "n_lines"})


def _header_lines(header: Mapping[str, Any]) -> list[str]:
    """Header facts, one per line (empty ones, comments and line counts left out; the JSON
    has everything); observation types per system exactly as the header lists them."""
    out = ["header (as the file states it):"]
    for k, v in header.items():
        if k in _HEADER_TEXT_SKIP or v in (None, "", [], {}):
            continue
        if k == "obs_types" and isinstance(v, Mapping):
            out.append(f"  systems (header): {' '.join(v)}")
            out += _types_lines("obs types (header)", v)
        elif isinstance(v, Mapping):
            out.append(f"  {k}: " + ", ".join(f"{a}={b}" for a, b in v.items()))
        elif isinstance(v, list):
            out.append(f"  {k}: {' '.join(str(x) for x in v)}")
        elif k.endswith("_gps_s") and isinstance(v, int | float):
            out.append(f"  {k}: {v:.3f} ({_iso(float(v), 'gps')} GPST)")
        else:
            out.append(f"  {k}: {v}")
    return out


def summarise_file(path: str | Path, format: str | None = None,
                   options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Read one file with the registry (``options``: reader options by format name) and
    summarise it.

    Returns:
        :func:`summarise` of its log, solutions and header, plus ``"path"`` and
        ``"format"`` (the reader's name).
    Raises:
        FormatError: unknown format or a broken file.
    """
    from mavpost.formats.registry import open_file

    opened = open_file(path, format, options)
    return {"path": str(opened.path), "format": opened.format,
            **summarise(opened.log, opened.solutions, opened.header)}


# --- many paths ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Inputs:
    """What :func:`find_inputs` found.

    Attributes:
        files: ``(path, format name or None)`` to read, in order; None for a file named
            directly (its reader is told when it is read, or the error says why not).
        skipped: files inside folders that no reader claims.
        folders: the folders searched.
        unsearched: sub-folders left out (not recursive).
    """

    files: tuple[tuple[Path, str | None], ...]
    skipped: tuple[Path, ...] = ()
    folders: tuple[Path, ...] = ()
    unsearched: tuple[Path, ...] = ()


def find_inputs(paths: Sequence[str | Path], *, recursive: bool = True,
                options: Mapping[str, Mapping[str, Any]] | None = None) -> Inputs:
    """The files to summarise: files as named, folders searched for the files a reader
    claims (sorted by name; hidden entries and links to folders left out; into
    sub-folders when ``recursive``)."""
    from mavpost.formats.registry import sniff

    files: list[tuple[Path, str | None]] = []
    skipped: list[Path] = []
    folders: list[Path] = []
    unsearched: list[Path] = []

    def walk(folder: Path) -> None:
        folders.append(folder)
        try:
            children = sorted(folder.iterdir())
        except OSError as err:
            raise FormatError(folder, "", f"cannot list this folder ({err.strerror})") from err
        for child in children:
            if child.name.startswith("."):
                continue
            if child.is_dir():
                if child.is_symlink():
                    continue
                if recursive:
                    walk(child)
                else:
                    unsearched.append(child)
            elif child.is_file():
                try:
                    name = sniff(child, options)
                except (MavpostError, OSError):  # e.g. a multi-file zip (.npz) beside logs
                    name = None
                if name is None:
                    skipped.append(child)
                else:
                    files.append((child, name))

    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            walk(p)
        else:
            files.append((p, None))
    sidecars = {sidecar_path(f) for f, fmt in files if fmt == "solution_csv"}
    skipped = [s for s in skipped if s not in sidecars]  # read with their solution CSV
    return Inputs(tuple(files), tuple(skipped), tuple(folders), tuple(unsearched))


def summarise_input(path: Path, format: str | None = None,
                    options: Mapping[str, Mapping[str, Any]] | None = None
                    ) -> tuple[dict[str, Any] | None, MavpostError | None]:
    """:func:`summarise_file`, with the error returned instead of raised: ``(summary,
    None)`` or ``(None, error)`` (a file system error becomes a :class:`FormatError`)."""
    try:
        return summarise_file(path, format, options), None
    except MavpostError as err:
        return None, err
    except OSError as err:
        return None, FormatError(path, "", f"cannot read it ({err.strerror or err})")


def nothing_read_reason(found: Inputs, errors: Sequence[MavpostError]) -> str:
    """One clause saying why nothing could be read from what :func:`find_inputs` found."""
    parts = []
    if errors:
        parts.append("; ".join(str(e) for e in errors))
    if found.skipped:
        names = ", ".join(p.name for p in found.skipped[:8])
        more = f" and {len(found.skipped) - 8} more" if len(found.skipped) > 8 else ""
        parts.append(f"{len(found.skipped)} file{'s' if len(found.skipped) > 1 else ''} no "
                     f"reader claims ({names}{more})")
    if found.unsearched:
        n = len(found.unsearched)
        parts.append(f"{n} sub-folder{'s' if n > 1 else ''} not searched (run without "
                     "--no-recursive to search them)")
    if not parts:
        where = ", ".join(str(f) for f in found.folders) or "the paths given"
        parts.append(f"{where} holds no files")
    return "; ".join(parts)
