"""CARMEN robot logs (plain text, often gzipped): laser scans with poses.

Written by hand because no maintained Python library reads CARMEN logs; the format is one
message per line, the message name first.  Read here:

* ``FLASER n r_1 … r_n x y θ odom_x odom_y odom_θ timestamp host logger_timestamp`` — a
  front laser scan with the laser's pose (x, y, θ: CARMEN's ``laser_pose``) and the
  robot's odometry pose;
* ``ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r_1 …
  r_n m e_1 … e_m laser_x laser_y laser_θ robot_x robot_y robot_θ tv rv forward_safety
  side_safety turn_axis timestamp host logger_timestamp`` — a scan with its own geometry;
* ``PARAM name value …`` — ``robot_front_laser_max`` (maximum range) is used.

Every other line type (ODOM, NEFF, SYNC, TRUEPOS, RAWLASER*, RLASER, …) and ``#`` comments
are skipped.  FLASER lines carry no beam geometry; CARMEN's own rules
(``carmen_laser_guess_fov`` and ``…_angle_increment``) give it from the beam count:
181 beams → 180° at 1°, 180 → 179° at 1°, 361 → 180° at 0.5°, 360 → 179.5° at 0.5°, 401 →
100° at 0.25°, 400 → 99.75° at 0.25°, otherwise 180° evenly spread; the first beam is at
−fov/2 (to the right) and the angles grow counter-clockwise.  ``read_carmen`` takes
``fov_rad`` / ``start_rad`` / ``increment_rad`` to override them.

Ranges at or beyond the maximum range (the PARAM, else the largest range in the file — the
"no return" code) become NaN, as do non-positive ones.  Timestamps are C ``%g`` numbers:
epoch-sized ones are Unix times (converted to GPS time); when they do not increase strictly
(coarse or all-zero stamps) the scans are timed by line order at the median positive step
(1 s if there is none) and ``meta.extra["carmen_times"]`` says so.  All scans of a file
must have the same beam layout.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mavpost.errors import FormatError
from mavpost.formats._io import open_bytes
from mavpost.geo.time import gps_from_unix
from mavpost.log import FlightLog, LaserScans, Metadata

MESSAGES = ("FLASER", "ROBOTLASER1", "ODOM", "PARAM", "SYNC", "TRUEPOS", "RLASER", "RAWLASER1",
            "RAWLASER2", "RAWLASER3", "RAWLASER4", "NEFF", "ROBOTLASER2", "GPSNMEA", "SONAR",
            "BUMPER", "SCANMARK", "POSITIONLASER", "IMU", "VECTORMOVE", "ROBOTVELOCITY")

UNIX_TIME_MIN_S = 1e8
"""Timestamps above this are Unix times (1973 onward); smaller ones are the logger's own."""


def guess_geometry(n: int) -> tuple[float, float]:
    """(fov_rad, increment_rad) of an n-beam FLASER scan by CARMEN's rules."""
    deg = math.pi / 180.0
    table = {181: (180.0, 1.0), 180: (179.0, 1.0), 361: (180.0, 0.5), 360: (179.5, 0.5),
             401: (100.0, 0.25), 400: (99.75, 0.25)}
    if n in table:
        f, i = table[n]
        return f * deg, i * deg
    return math.pi, math.pi / max(n - 1, 1)


def sniff(path: Path, head: bytes) -> bool:
    """True for text whose first message lines are CARMEN messages (FLASER, ODOM, PARAM…)."""
    try:
        text = head.decode("ascii")
    except UnicodeDecodeError:
        return False
    lines = text.splitlines()
    if not text.endswith("\n"):
        lines = lines[:-1]          # the head may end inside a line
    lines = [ln for ln in lines if ln.strip()]
    msgs = [ln.split()[0] for ln in lines if not ln.startswith("#")]
    if not msgs:
        return "# message formats defined" in text
    return all(m in MESSAGES or m.isupper() for m in msgs[:5]) and any(
        m in ("FLASER", "ROBOTLASER1", "ODOM", "PARAM") for m in msgs)


def _floats(path: Path, lineno: int, tok: list[str], what: str) -> list[float]:
    try:
        return [float(x) for x in tok]
    except ValueError as err:
        raise FormatError(path, f"line {lineno}", f"{what}: {err}; the line is not a "
                          "well-formed CARMEN message (fix or delete it)") from err


def read_carmen(path: str | Path, fov_rad: float | None = None, start_rad: float | None = None,
                increment_rad: float | None = None) -> FlightLog:
    """Read a CARMEN log's laser scans and poses (see module docstring).

    Args:
        path: the log (plain or compressed).
        fov_rad, start_rad, increment_rad: beam geometry overrides (FLASER lines).
    Raises:
        FormatError: a malformed FLASER/ROBOTLASER1 line (named by its number), scans of
            different beam counts, or no scan at all.
    """
    p = Path(path)
    try:
        text = open_bytes(p).decode("ascii", errors="replace")
    except OSError as err:
        raise FormatError(p, "", f"cannot read: {err}") from err
    ranges: list[list[float]] = []
    poses: list[tuple[float, float, float]] = []
    stamps: list[float] = []
    angles: np.ndarray | None = None
    layout_line = 0
    max_param: float | None = None
    skipped: dict[str, int] = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        tok = line.split()
        if not tok or tok[0].startswith("#"):
            continue
        kind = tok[0]
        if kind == "PARAM":
            if len(tok) >= 3 and tok[1] == "robot_front_laser_max":
                try:
                    max_param = float(tok[2])
                except ValueError as err:
                    raise FormatError(p, f"line {lineno}", "PARAM robot_front_laser_max is "
                                      f"not a number ({tok[2]!r})") from err
            continue
        if kind == "FLASER":
            if len(tok) < 2:
                raise FormatError(p, f"line {lineno}", "FLASER line without a beam count")
            n = int(_floats(p, lineno, tok[1:2], "beam count")[0])
            if n < 1 or len(tok) < 2 + n + 7:
                raise FormatError(p, f"line {lineno}", f"FLASER line with {n} beams has "
                                  f"{len(tok)} fields, needs at least {n + 9} (cut short?)")
            vals = _floats(p, lineno, tok[2:2 + n + 7], "FLASER fields")
            r, pose, ts = vals[:n], vals[n:n + 3], vals[n + 6]
            fov, inc = guess_geometry(n)
            fov = fov if fov_rad is None else fov_rad
            inc = inc if increment_rad is None else increment_rad
            if fov_rad is not None and increment_rad is None:
                inc = fov / max(n - 1, 1)
            start = -fov / 2 if start_rad is None else start_rad
            a = start + inc * np.arange(n)
        elif kind == "ROBOTLASER1":
            head = _floats(p, lineno, tok[1:9], "ROBOTLASER1 header") if len(tok) >= 9 else []
            if len(head) < 8:
                raise FormatError(p, f"line {lineno}", "ROBOTLASER1 line cut short")
            start, _fov, inc = head[1], head[2], head[3]
            n = int(head[7])
            k = 9 + n
            if len(tok) < k + 1:
                raise FormatError(p, f"line {lineno}", "ROBOTLASER1 ranges cut short")
            m = int(_floats(p, lineno, tok[k:k + 1], "remission count")[0])
            k += 1 + m
            if len(tok) < k + 12:
                raise FormatError(p, f"line {lineno}", "ROBOTLASER1 poses cut short")
            r = _floats(p, lineno, tok[9:9 + n], "ROBOTLASER1 ranges")
            tail = _floats(p, lineno, tok[k:k + 12], "ROBOTLASER1 poses")
            pose, ts = tail[:3], tail[11]
            if max_param is None and head[4] > 0:
                max_param = head[4]
            a = start + inc * np.arange(n)
        else:
            skipped[kind] = skipped.get(kind, 0) + 1
            continue
        if angles is None:
            angles, layout_line = a, lineno
        elif len(a) != len(angles) or not np.allclose(a, angles, atol=1e-9):
            raise FormatError(p, f"line {lineno}", f"{kind} scan of {len(a)} beams differs "
                              f"from the layout of line {layout_line} ({len(angles)} beams); "
                              "mavpost reads one beam layout per file: split the log")
        ranges.append(r)
        poses.append((pose[0], pose[1], pose[2]))
        stamps.append(ts)
    if angles is None:
        raise FormatError(p, "", "no FLASER or ROBOTLASER1 line: no laser scans in this "
                          "CARMEN log")
    rr = np.asarray(ranges, dtype=np.float64)
    max_range = float(max_param) if max_param is not None else float(np.nanmax(rr))
    rr[(rr >= max_range - 1e-6) | (rr <= 0)] = np.nan
    t = np.asarray(stamps, dtype=np.float64)
    how = "log timestamps"
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        d = np.diff(t)
        step = float(np.median(d[d > 0])) if np.any(d > 0) else 1.0
        t = t[0] + step * np.arange(len(t))
        how = f"line order at {step:g} s (the log's timestamps do not increase strictly)"
    if len(t) and t[0] > UNIX_TIME_MIN_S:
        t = np.asarray(gps_from_unix(t), dtype=np.float64)
        how += ", Unix time converted to GPS time"
    scans = LaserScans(t_gps_s=t, angles_rad=np.asarray(angles), ranges_m=rr,
                       max_range_m=max_range, poses=np.asarray(poses, dtype=np.float64))
    meta = Metadata(sources=(str(p),), extra={"carmen_times": how,
                                              "carmen_skipped_lines": skipped,
                                              "laser_poses": "CARMEN laser pose (x, y, θ)"})
    return FlightLog(laser=scans, meta=meta)


def read(path: Path, fov_rad: float | None = None, start_rad: float | None = None,
         increment_rad: float | None = None) -> FlightLog:
    """Registry entry: :func:`read_carmen`; the overrides come as reader options
    (``{"carmen": {"fov_rad": …}}``), CARMEN's rules otherwise."""
    return read_carmen(path, fov_rad, start_rad, increment_rad)
