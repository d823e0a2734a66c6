"""RTKLIB solution files (``.pos``): the output of rnx2rtkp, RTKPOST and RTKNAVI.

Written by hand because no maintained Python library reads them; the format is
RTKLIB's plain text: ``%`` header lines, the last of which names the columns, then
one line per epoch.  Read here:

* time: ``YYYY/MM/DD HH:MM:SS.sss`` on the GPST or UTC scale (the column header
  says which) or ``WWWW SSSSSS.sss`` (GPS week and time of week);
* position: ``latitude(deg) longitude(deg) height(m)`` with ``sdn sde sdu sdne sdeu
  sdun``, or ``x-ecef(m) y-ecef(m) z-ecef(m)`` with ``sdx sdy sdz sdxy sdyz sdzx``
  (RTKLIB writes an off-diagonal as sign(c)·√|c|);
* ``Q`` (1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP) and ``ns``;
* velocity when present: ``vn(m/s) ve(m/s) vu(m/s)`` or ``vx vy vz(m/s)`` (ECEF).

A last line cut off (no line end, or fewer fields than the header names: a power loss or
a stopped copy) is left out with a warning (``config["warnings"]``); a short line
elsewhere is an error.  Other layouts (degrees-minutes-seconds, east/north/up baselines)
are refused with a
:class:`~mavpost.errors.FormatError` that says which output option to choose.
The result is a :class:`~mavpost.log.NavSolution` of the antenna
(``config["point"] == "antenna"``) with extra columns ``rtklib_q`` and ``n_sat``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mavpost.errors import FormatError
from mavpost.formats.notes import cut_line_warning
from mavpost.geo.frames import C_en, lla_from_ecef
from mavpost.geo.time import from_week_tow, gps_from_utc, gps_seconds
from mavpost.log import NAV_SOLUTION, FlightLog, Metadata, NavSolution

Q_NAMES = {1: "fix", 2: "float", 3: "sbas", 4: "dgps", 5: "single", 6: "ppp"}


def sniff(path: Path, head: bytes) -> bool:
    """True for an RTKLIB solution file: ``%`` header lines naming RTKLIB's columns."""
    text = head.decode("ascii", errors="replace")
    if not text.startswith("%"):
        return False
    return "RTKLIB" in text or any(
        line.startswith("%") and ("GPST" in line or "UTC" in line)
        and ("latitude(" in line or "x-ecef(" in line)
        for line in text.splitlines())


def _column_line(path: Path, lines: list[str]) -> tuple[int, list[str]]:
    """(line number, names) of the header line naming the columns."""
    for i, line in enumerate(lines):
        if not line.startswith("%"):
            break
        names = line[1:].split()
        if names and names[0] in ("GPST", "UTC") and len(names) >= 6:
            return i + 1, names
    raise FormatError(path, "header", "no '%  GPST ...' or '%  UTC ...' column line: "
                      "is this an RTKLIB solution file (output with header on)?")


def _times(path: Path, scale: str, a: pd.Series, b: pd.Series, first_line: int
           ) -> np.ndarray:
    if a.str.contains("/").all():
        when = pd.to_datetime(a + " " + b, format="%Y/%m/%d %H:%M:%S.%f", errors="coerce")
        bad = np.flatnonzero(when.isna().to_numpy())
        if bad.size:
            raise FormatError(path, f"line {first_line + int(bad[0])}",
                              f"time '{a.iloc[bad[0]]} {b.iloc[bad[0]]}' is not "
                              "YYYY/MM/DD HH:MM:SS.sss")
        t = gps_seconds(when.dt.year.to_numpy(), when.dt.month.to_numpy(),
                        when.dt.day.to_numpy(), when.dt.hour.to_numpy(),
                        when.dt.minute.to_numpy(),
                        when.dt.second.to_numpy() + when.dt.microsecond.to_numpy() * 1e-6)
        return np.asarray(gps_from_utc(t) if scale == "UTC" else t, dtype=np.float64)
    try:
        week = a.astype(np.int64).to_numpy()
        tow = b.astype(np.float64).to_numpy()
    except ValueError as err:
        raise FormatError(path, f"line {first_line}", "time is neither YYYY/MM/DD "
                          "HH:MM:SS.sss nor GPS week and seconds of week") from err
    t = from_week_tow(week, tow)
    return np.asarray(gps_from_utc(t) if scale == "UTC" else t, dtype=np.float64)


def _cov_from_sd(sd: np.ndarray) -> np.ndarray:
    """(N, 3, 3) covariance from RTKLIB's six columns s1 s2 s3 s12 s23 s31."""
    v = np.sign(sd) * sd**2
    c = np.empty((len(sd), 3, 3))
    c[:, 0, 0], c[:, 1, 1], c[:, 2, 2] = v[:, 0], v[:, 1], v[:, 2]
    c[:, 0, 1] = c[:, 1, 0] = v[:, 3]
    c[:, 1, 2] = c[:, 2, 1] = v[:, 4]
    c[:, 2, 0] = c[:, 0, 2] = v[:, 5]
    return c


def read_pos(path: str | Path) -> NavSolution:
    """The solution in an RTKLIB ``.pos`` file (see the module docstring).

    Raises:
        FormatError: not an RTKLIB solution, an unsupported layout, or a bad line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="ascii", errors="replace")
    except OSError as err:
        raise FormatError(p, "", f"cannot read the file ({err.strerror})") from err
    lines = text.splitlines()
    hdr_no, names = _column_line(p, lines)
    scale = names[0]
    first = hdr_no
    while first < len(lines) and lines[first].startswith("%"):
        first += 1
    ncol = len(names) + 1  # the time takes two tokens
    warnings: list[str] = []
    last = len(lines)
    while last > first and not lines[last - 1].strip():
        last -= 1
    if last > first and (not text.endswith(("\n", "\r"))
                         or len(lines[last - 1].split()) < ncol):
        warnings.append(cut_line_warning(p, last, "solution line"))
        lines = lines[:last - 1]
    body = [ln.split() for ln in lines[first:] if ln.strip()]
    for k, toks in enumerate(body):
        if len(toks) < ncol:
            raise FormatError(p, f"line {first + k + 1}",
                              f"{len(toks)} fields, the header names {ncol}: the file is "
                              "truncated or not one RTKLIB solution")
    cols = [f"{scale}_date", f"{scale}_time", *names[1:]]
    d = pd.DataFrame([t[:ncol] for t in body], columns=cols)
    where = {n: i for i, n in enumerate(cols)}

    def num(name: str) -> np.ndarray:
        if name not in d.columns:
            raise FormatError(p, f"line {hdr_no}", f"the column line lacks {name}; the header "
                              "is damaged or not one RTKLIB writes")
        try:
            return d[name].astype(np.float64).to_numpy()
        except ValueError as err:
            raise FormatError(p, f"line {first + 1}..", f"column {name} is not numeric") from err

    t = _times(p, scale, d[cols[0]], d[cols[1]], first + 1) if len(d) else np.zeros(0)
    if "latitude(deg)" in where:
        lat = np.radians(num("latitude(deg)"))
        lon = np.radians(num("longitude(deg)"))
        h = num("height(m)")
        sd = np.column_stack([num(c) for c in ("sdn(m)", "sde(m)", "sdu(m)", "sdne(m)",
                                               "sdeu(m)", "sdun(m)")])
        cov_neu = _cov_from_sd(sd)
        sig_n = np.sqrt(np.abs(np.stack([cov_neu[:, i, i] for i in range(3)], axis=1)))
    elif "x-ecef(m)" in where:
        r = np.column_stack([num("x-ecef(m)"), num("y-ecef(m)"), num("z-ecef(m)")])
        lat, lon, h = (np.atleast_1d(x) for x in lla_from_ecef(r))
        sd = np.column_stack([num(c) for c in ("sdx(m)", "sdy(m)", "sdz(m)", "sdxy(m)",
                                               "sdyz(m)", "sdzx(m)")])
        c_en = C_en(lat, lon)
        cov_ned = np.einsum("nji,njk,nkl->nil", c_en, _cov_from_sd(sd), c_en)
        sig_n = np.sqrt(np.abs(np.stack([cov_ned[:, i, i] for i in range(3)], axis=1)))
    else:
        raise FormatError(p, f"line {hdr_no}", "position columns are neither "
                          "latitude/longitude/height in degrees nor x/y/z-ecef: output the "
                          "solution as 'lat/lon/height' (deg) or 'x/y/z-ecef' in RTKLIB")
    v_ned = np.full((len(d), 3), np.nan)
    if "vn(m/s)" in where:
        v_ned = np.column_stack([num("vn(m/s)"), num("ve(m/s)"), -num("vu(m/s)")])
    elif "vx(m/s)" in where:
        v_e = np.column_stack([num("vx(m/s)"), num("vy(m/s)"), num("vz(m/s)")])
        v_ned = np.einsum("nji,nj->ni", C_en(lat, lon), v_e)
    nan = np.full(len(d), np.nan)
    table = NAV_SOLUTION.make({
        "t_gps_s": t, "lat_rad": lat, "lon_rad": lon, "h_m": h,
        "vn_mps": v_ned[:, 0], "ve_mps": v_ned[:, 1], "vd_mps": v_ned[:, 2],
        "roll_rad": nan, "pitch_rad": nan, "yaw_rad": nan,
        "pn_sigma_m": sig_n[:, 0], "pe_sigma_m": sig_n[:, 1], "pd_sigma_m": sig_n[:, 2],
        "rtklib_q": num("Q").astype(np.int64), "n_sat": num("ns").astype(np.int64),
    })
    program = next((ln.split(":", 1)[1].strip() for ln in lines[:hdr_no]
                    if ln.startswith("% program")), "RTKLIB")
    config: dict[str, Any] = {"point": "antenna", "source": program, "time_scale": scale,
                              "file": p.name}
    if warnings:
        config["warnings"] = warnings
    return NavSolution(table, name=p.stem, config=config)


def _meta(path: str | Path, sol: NavSolution) -> Metadata:
    return Metadata(sources=(str(path),),
                    extra={"warnings": list(sol.config.get("warnings", []))})


def read(path: str | Path) -> FlightLog:
    """An RTKLIB solution opened as a log: the solution becomes the log's reference."""
    sol = read_pos(path)
    return FlightLog(reference=sol, meta=_meta(path, sol))


def read_all(path: str | Path) -> tuple[FlightLog, dict[str, NavSolution]]:
    """The file as what it is, a solution: an empty log (sources only) and ``{name: sol}``."""
    sol = read_pos(path)
    return FlightLog(meta=_meta(path, sol)), {sol.name: sol}

